"""Scene footprints: the ground outline of the image as RFC 7946 GeoJSON or shapely.

The outline follows the *outer* edges of the border pixels (rows −0.5 and
n_rows − 0.5, columns −0.5 and n_cols − 0.5).  Segments are bisected (in image space)
until the polygon (straight segments in lon/lat, as GeoJSON is drawn, longitudes
unwrapped across ±180°) departs from the true curved border by at most ``tol_px``
pixels, checked by projecting points at 1/4, 1/2 and 3/4 of every segment, at their own height, back
into the image and measuring its distance from the border piece between the two
vertices (so a projection on another branch counts as a deviation).  The height is
constant (the scene's reference height, or an RPC's HEIGHT_OFF — not 0) or taken from
a DEM, iterated per vertex (and the tolerance is checked at the DEM's heights).  When
the tolerance cannot be met within the vertex cap, :class:`ProjectionError` is raised
instead of returning a polygon.

Before drawing, the model must be one-to-one on the image: image points on a grid and
every border vertex must project back to themselves, and the ground image of the pixel
grid must keep its orientation.  A scene that folds over itself (e.g. a scan that
crosses a pole and comes back) has no outline and is a clear error.

Footprints crossing the antimeridian are cut into a MultiPolygon; a footprint around a
pole is closed along the antimeridian through the pole (a correct polygon in lon/lat).
Works with any model that has ``localize``/``project`` (physical models and RPCs).
shapely, pyproj and rasterio are imported lazily.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import warnings
from typing import Optional, Tuple

import numpy as np

from .errors import InputError, PbsensorError, ProjectionError
from .rpc import RPC, image_size, reference_height

__all__ = ["footprint", "footprint_feature", "footprint_geojson", "border_samples",
           "view_angles", "dem_height_range", "grid_sampler"]


def _wrap(x):
    with np.errstate(invalid="ignore"):
        return (np.asarray(x, dtype=float) + 180.0) % 360.0 - 180.0


def _model_of(source):
    return getattr(source, "model", source)


def border_samples(n_rows: int, n_cols: int, k):
    """(row, col) of ``k = (k_top, k_right, k_bottom, k_left)`` segments per side,
    clockwise in image space from the top-left outer corner (closing point excluded)."""
    r0, r1, c0, c1 = -0.5, n_rows - 0.5, -0.5, n_cols - 0.5
    kt, kr, kb, kl = k
    t = [np.arange(kt) / kt, np.arange(kr) / kr, np.arange(kb) / kb, np.arange(kl) / kl]
    rows = np.concatenate([np.full(kt, r0), r0 + (r1 - r0) * t[1],
                           np.full(kb, r1), r1 - (r1 - r0) * t[3]])
    cols = np.concatenate([c0 + (c1 - c0) * t[0], np.full(kr, c1),
                           c1 - (c1 - c0) * t[2], np.full(kl, c0)])
    side = np.concatenate([np.full(kt, 0), np.full(kr, 1), np.full(kb, 2), np.full(kl, 3)])
    return rows, cols, side


def _localize(model, rows, cols, h):
    lon, lat, st = model.localize(rows, cols, h, return_status=True)
    st = np.asarray(st)
    if st.any():
        from .earth import Status
        bad = int(np.flatnonzero(st)[0])
        raise ProjectionError(
            f"footprint: {int((st != 0).sum())} border points cannot be localized; first "
            f"at row {rows[bad]:g}, col {cols[bad]:g}: {Status.describe(st[bad])}")
    return np.asarray(lon, float), np.asarray(lat, float)


def grid_sampler(values, geotransform, crs_wkt: Optional[str] = None):
    """A vectorized bilinear height sampler ``f(lon_deg, lat_deg) -> (h, inside)`` of a
    DEM grid held in memory (e.g. read from a QGIS raster layer or with GDAL).

    Pixel (i, j) (row i, column j) has its centre at fractional pixel coordinates
    (j + 0.5, i + 0.5) of the geotransform (GDAL's pixel-corner convention); heights
    are interpolated bilinearly between the four nearest pixel centres, held constant
    (clamped) in the outer half pixel.  A point is ``inside`` when it falls on the grid
    (its outer pixel edges included) and the interpolated height is finite, so any NaN
    (nodata) pixel among the four makes it outside.

    Parameters
    ----------
    values : array_like, shape (n_y, n_x)
        Heights (m), NaN for nodata; row 0 is the first line of the raster.
    geotransform : sequence of 6 floats
        GDAL's ``(x0, pixel_w, rot1, y0, rot2, pixel_h)``: the map coordinates of pixel
        (column p, line l), corner convention, are ``x = x0 + p * pixel_w + l * rot1``,
        ``y = y0 + p * rot2 + l * pixel_h``.
    crs_wkt : str, optional
        The grid's CRS.  None or a geographic CRS: x, y are longitude, latitude
        (degrees); otherwise lon/lat are transformed from EPSG:4326 with pyproj
        (``always_xy=True``).

    Returns
    -------
    callable
        ``sample(lon_deg, lat_deg) -> (h, inside)``, arrays of the broadcast shape, for
        the ``dem=`` option of :func:`footprint` / :func:`footprint_feature`.

    Raises
    ------
    InputError
        When ``values`` is not a non-empty 2-D array or the geotransform is not six
        finite numbers with a non-singular linear part.

    Examples
    --------
    >>> import numpy as np
    >>> z = np.array([[0.0, 10.0], [20.0, 30.0]])
    >>> f = grid_sampler(z, (10.0, 1.0, 0.0, 5.0, 0.0, -1.0))   # lon 10..12, lat 3..5
    >>> h, inside = f(np.array([11.0, 10.75, 13.0]), np.array([4.0, 4.25, 4.0]))
    >>> h[:2].tolist(), inside.tolist()
    ([15.0, 7.5], [True, True, False])
    """
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"DEM grid must be a non-empty 2-D array, got shape {arr.shape}",
                         field="values")
    try:
        c, a, b, f, d, e = (float(v) for v in geotransform)
    except (TypeError, ValueError):
        raise InputError(f"geotransform must be 6 numbers, got {geotransform!r}",
                         field="geotransform") from None
    # pixel coordinates from the geotransform, written out
    det = a * e - b * d
    if not (all(math.isfinite(v) for v in (a, b, c, d, e, f)) and det != 0):
        raise InputError(f"geotransform must be 6 finite numbers with a non-singular "
                         f"pixel size, got {tuple(geotransform)!r}", field="geotransform")
    proj = None
    if crs_wkt:
        from pyproj import CRS, Transformer
        crs = CRS.from_user_input(crs_wkt)
        if not crs.is_geographic:
            proj = Transformer.from_crs("EPSG:4326", crs_wkt, always_xy=True)

    def sample(lon, lat):
        x, y = (lon, lat) if proj is None else proj.transform(lon, lat)
        dx = np.asarray(x, float) - c
        dy = np.asarray(y, float) - f
        fx = (e * dx - b * dy) / det - 0.5
        fy = (-d * dx + a * dy) / det - 0.5
        ny, nx = arr.shape
        inside = (fx >= -0.5) & (fy >= -0.5) & (fx <= nx - 0.5) & (fy <= ny - 0.5)
        fxc = np.clip(fx, 0, nx - 1)
        fyc = np.clip(fy, 0, ny - 1)
        i0 = np.clip(np.floor(fyc).astype(int), 0, max(ny - 2, 0))
        j0 = np.clip(np.floor(fxc).astype(int), 0, max(nx - 2, 0))
        i1 = np.minimum(i0 + 1, ny - 1)
        j1 = np.minimum(j0 + 1, nx - 1)
        wy = fyc - i0
        wx = fxc - j0
        val = ((1 - wy) * ((1 - wx) * arr[i0, j0] + wx * arr[i0, j1])
               + wy * ((1 - wx) * arr[i1, j0] + wx * arr[i1, j1]))
        return val, inside & np.isfinite(val)

    return sample


def _dem_sampler(dem):
    """A vectorized bilinear sampler ``f(lon, lat) -> (h, inside)`` of a DEM file
    (read with rasterio, sampled by :func:`grid_sampler`)."""
    import rasterio
    from rasterio.errors import RasterioIOError
    try:
        ds = rasterio.open(str(dem))
    except (RasterioIOError, OSError) as exc:
        raise InputError(f"cannot open DEM: {str(exc).splitlines()[0]}", path=dem) from None
    with ds:
        band = ds.read(1, masked=True)
        tr = ds.transform
        crs = ds.crs
    arr = np.ma.filled(band.astype(float), np.nan)
    # rasterio's affine (a, b, c, d, e, f) -> GDAL's (c, a, b, f, d, e)
    gt = (tr.c, tr.a, tr.b, tr.f, tr.d, tr.e)
    return grid_sampler(arr, gt, None if crs is None else crs.to_wkt())


def dem_height_range(source, dem, *, search_range: Tuple[float, float] = (-500.0, 9000.0),
                     margin_m: Optional[float] = None) -> Tuple[float, float]:
    """The DEM's height range over the ground the scene can see, nodata ignored.

    The ground area is the convex hull of an image grid (outer pixel edges included)
    localized at both ends of a height range (rays move with the height); every valid
    DEM pixel whose centre falls in it counts.  Done twice: with ``search_range``, then
    with the range found (a smaller area that still contains every visible point, as
    the visible terrain lies within that range).  The result is widened by
    ``margin_m`` (default: 10 % of the range, at least 50 m).  Heights are taken as
    heights above the scene's Earth model (as the footprint's DEM option does).

    Parameters
    ----------
    source : Scene, PushbroomModel or RPC
    dem : path
        DEM raster with a CRS (rasterio/pyproj).
    search_range : (float, float)
        Heights (m) bounding the first search.
    margin_m : float, optional

    Returns
    -------
    (float, float)
        ``(low, high)`` in metres.

    Raises
    ------
    InputError
        DEM unreadable, without CRS, not covering the area, or without valid heights
        there.

    Examples
    --------
    >>> import os, tempfile, numpy as np, rasterio, pbsensor
    >>> from rasterio.transform import from_bounds
    >>> s = pbsensor.load_scene("demo")
    >>> p = os.path.join(tempfile.mkdtemp(), "dem.tif")
    >>> with rasterio.open(p, "w", driver="GTiff", width=100, height=100, count=1,
    ...                    dtype="float32", crs="EPSG:4326",
    ...                    transform=from_bounds(-150, -1, -149, 0, 100, 100)) as ds:
    ...     ds.write(np.full((100, 100), 1200, "float32"), 1)
    >>> dem_height_range(s, p)
    (1150.0, 1250.0)
    """
    lo, hi = (float(v) for v in search_range)
    for _ in range(2):
        zmin, zmax = _dem_min_max(source, dem, lo, hi)
        m = max(50.0, 0.1 * (zmax - zmin)) if margin_m is None else float(margin_m)
        lo, hi = zmin - m, zmax + m
    return lo, hi


def _dem_min_max(source, dem, h_lo, h_hi, n=21, max_chunk=1 << 22):
    import rasterio
    from rasterio.errors import RasterioIOError
    from rasterio.windows import Window, from_bounds
    from shapely import contains_xy
    from shapely.geometry import MultiPoint

    model = _model_of(source)
    n_rows, n_cols = image_size(source)
    R, C = (a.ravel() for a in np.meshgrid(np.linspace(-0.5, n_rows - 0.5, n),
                                           np.linspace(-0.5, n_cols - 0.5, n),
                                           indexing="ij"))
    lon1, lat1 = _localize(model, R, C, h_lo)
    lon2, lat2 = _localize(model, R, C, h_hi)
    lons, lats = np.concatenate([lon1, lon2]), np.concatenate([lat1, lat2])
    ref = float(lon1[R.size // 2])
    ulon = ref + _wrap(lons - ref)
    hull = MultiPoint(np.c_[ulon, lats]).convex_hull
    try:
        ds = rasterio.open(str(dem))
    except (RasterioIOError, OSError) as exc:
        raise InputError(f"cannot open DEM: {str(exc).splitlines()[0]}", path=dem) from None
    with ds:
        if ds.crs is None:
            raise InputError("DEM has no CRS", path=dem)
        to_dem = from_dem = None
        if not ds.crs.is_geographic:
            from pyproj import Transformer
            to_dem = Transformer.from_crs("EPSG:4326", ds.crs.to_wkt(), always_xy=True)
            from_dem = Transformer.from_crs(ds.crs.to_wkt(), "EPSG:4326", always_xy=True)
        ring = np.asarray(hull.exterior.coords) if hull.geom_type == "Polygon" \
            else np.asarray(hull.coords)
        bx, by = ring[:, 0], ring[:, 1]
        if to_dem is not None:
            bx, by = to_dem.transform(_wrap(bx), by)
        x0, x1 = float(np.min(bx)), float(np.max(bx))
        y0, y1 = float(np.min(by)), float(np.max(by))
        b = ds.bounds
        if not (x0 >= b.left and x1 <= b.right and y0 >= min(b.bottom, b.top)
                and y1 <= max(b.bottom, b.top)):
            raise InputError("DEM does not cover the scene (its ground area spans "
                             f"x {x0:.6f} .. {x1:.6f}, y {y0:.6f} .. {y1:.6f} in the DEM's "
                             f"CRS; the DEM {b.left:.6f} .. {b.right:.6f}, {b.bottom:.6f} "
                             f".. {b.top:.6f})", path=dem)
        win = from_bounds(x0, y0, x1, y1, ds.transform).round_offsets(
            op="floor").round_lengths(op="ceil")
        c0, r0 = max(int(win.col_off) - 1, 0), max(int(win.row_off) - 1, 0)
        c1 = min(int(win.col_off + win.width) + 1, ds.width)
        r1 = min(int(win.row_off + win.height) + 1, ds.height)
        tr = ds.transform
        zmin, zmax = np.inf, -np.inf
        step = max(1, max_chunk // max(c1 - c0, 1))
        cols = np.arange(c0, c1) + 0.5
        for rs in range(r0, r1, step):
            re_ = min(rs + step, r1)
            z = ds.read(1, window=Window(c0, rs, c1 - c0, re_ - rs), masked=True)
            rr = np.arange(rs, re_)[:, None] + 0.5
            x = tr.c + tr.a * cols[None, :] + tr.b * rr
            y = tr.f + tr.d * cols[None, :] + tr.e * rr
            if from_dem is not None:
                x, y = from_dem.transform(x, y)
            x = ref + _wrap(np.asarray(x) - ref)
            zz = np.ma.filled(z.astype(float), np.nan)
            keep = contains_xy(hull, x, np.asarray(y)) & np.isfinite(zz)
            if keep.any():
                zmin = min(zmin, float(zz[keep].min()))
                zmax = max(zmax, float(zz[keep].max()))
    if not np.isfinite(zmin):
        raise InputError("DEM has no valid height (all nodata) over the scene", path=dem)
    return zmin, zmax


def _heights_from_dem(model, rows, cols, h0, sample, dem, tol_m=0.01, max_iter=50):
    h = np.full(rows.shape, float(h0))
    for _ in range(max_iter):
        lon, lat = _localize(model, rows, cols, h)
        hn, inside = sample(lon, lat)
        if not inside.all():
            bad = int(np.flatnonzero(~inside)[0])
            raise InputError(
                f"DEM does not cover the scene: no height at lon {lon[bad]:.6f}, lat "
                f"{lat[bad]:.6f} (border row {rows[bad]:g}, col {cols[bad]:g})", path=dem)
        done = np.abs(hn - h) <= tol_m
        h = hn
        if done.all():
            lon, lat = _localize(model, rows, cols, h)
            return lon, lat, h
    raise PbsensorError(f"{dem}: heights did not converge at {int((~done).sum())} border "
                        "points (terrain too steep for the view angle?)")


def _edge_distance(side, r, c, ra, ca, rb, cb, n_rows, n_cols):
    """Image-space distance (px) of (r, c) from the border piece between vertices a and b
    of ``side`` (0 top, 1 right, 2 bottom, 3 left): across the side, plus how far the
    point falls beyond the piece's ends along it (a wrong-branch projection far along
    the side is a deviation too)."""
    horiz = side % 2 == 0
    edge = np.where(horiz, np.where(side == 0, -0.5, n_rows - 0.5),
                    np.where(side == 1, n_cols - 0.5, -0.5))
    across = np.where(horiz, r - edge, c - edge)
    along = np.where(horiz, c, r)
    lo = np.minimum(np.where(horiz, ca, ra), np.where(horiz, cb, rb))
    hi = np.maximum(np.where(horiz, ca, ra), np.where(horiz, cb, rb))
    beyond = np.maximum(lo - along, 0.0) + np.maximum(along - hi, 0.0)
    with np.errstate(invalid="ignore"):
        d = np.hypot(across, beyond)
    return np.where(np.isfinite(d), d, np.inf)


class _Border:
    """The sampled image border and the ground point of every vertex (constant height
    or iterated to a DEM), refined segment by segment until every segment meets the
    tolerance."""

    def __init__(self, model, n_rows, n_cols, h0, sample=None, dem=None):
        self.model, self.n_rows, self.n_cols = model, n_rows, n_cols
        self.h0, self.sample, self.dem = float(h0), sample, dem

    def locate(self, rows, cols):
        if self.sample is None:
            lon, lat = _localize(self.model, rows, cols, self.h0)
            return lon, lat, np.full(rows.shape, self.h0)
        return _heights_from_dem(self.model, rows, cols, self.h0, self.sample, self.dem)

    def height_at(self, lon, lat):
        if self.sample is None:
            return np.full(np.shape(lon), self.h0)
        hh, inside = self.sample(lon, lat)
        if not inside.all():
            bad = int(np.flatnonzero(~inside)[0])
            raise InputError(f"DEM does not cover the scene: no height at lon "
                             f"{lon[bad]:.6f}, lat {lat[bad]:.6f} (footprint border)",
                             path=self.dem)
        return hh

    def deviation(self, idx, rows, cols, side, lon, lat):
        """Deviation (px) of segments ``idx`` (from vertex i to i + 1, cyclic): points
        at 1/4, 1/2 and 3/4 of the straight lon/lat segment (as GeoJSON draws it;
        longitudes unwrapped across ±180°), at their own height (constant, or the
        DEM's there), projected into the image, against the border piece between the
        two vertices; the largest of the three."""
        n = rows.size
        j = (idx + 1) % n
        t = np.array([0.25, 0.5, 0.75])[:, None]
        mlon = _wrap(lon[idx] + t * _wrap(lon[j] - lon[idx])).ravel()
        mlat = (lat[idx] + t * (lat[j] - lat[idx])).ravel()
        with np.errstate(invalid="ignore"):
            r, c = self.model.project(mlon, mlat, self.height_at(mlon, mlat))
        d = _edge_distance(np.tile(side[idx], 3), np.asarray(r, float),
                           np.asarray(c, float), np.tile(rows[idx], 3),
                           np.tile(cols[idx], 3), np.tile(rows[j], 3),
                           np.tile(cols[j], 3), self.n_rows, self.n_cols)
        return d.reshape(3, -1).max(axis=0)


def _initial_counts(n_rows, n_cols):
    kc = max(4, int(math.ceil(n_cols / 4096)))
    kr = max(4, int(math.ceil(n_rows / 4096)))
    return np.array([kc, kr, kc, kr])


def _densify(border, tol_px, max_vertices):
    """Bisect (in image space) every segment whose deviation exceeds ``tol_px`` until
    none does.  Raises :class:`ProjectionError` when ``max_vertices`` would be
    exceeded: a polygon that misses the tolerance is never returned."""
    rows, cols, side = border_samples(border.n_rows, border.n_cols,
                                      _initial_counts(border.n_rows, border.n_cols))
    lon, lat, hh = border.locate(rows, cols)
    dev = border.deviation(np.arange(rows.size), rows, cols, side, lon, lat)
    while True:
        bad = np.flatnonzero(dev > tol_px)
        if bad.size == 0:
            return rows, cols, side, lon, lat, hh, float(dev.max())
        if rows.size + bad.size > max_vertices:
            k = bad[np.argmax(dev[bad])]
            raise ProjectionError(
                f"footprint: the border cannot be drawn within {tol_px:g} px with "
                f"{max_vertices} vertices (worst segment {dev[k]:.3g} px near row "
                f"{rows[k]:.1f}, col {cols[k]:.1f}); the image is too close to a pole "
                "or folds over itself, or the tolerance is too small")
        nxt = (bad + 1) % rows.size
        nr = 0.5 * (rows[bad] + rows[nxt])
        nc = 0.5 * (cols[bad] + cols[nxt])
        nlon, nlat, nh = border.locate(nr, nc)
        ins = bad + 1
        rows = np.insert(rows, ins, nr)
        cols = np.insert(cols, ins, nc)
        side = np.insert(side, ins, side[bad])
        lon = np.insert(lon, ins, nlon)
        lat = np.insert(lat, ins, nlat)
        hh = np.insert(hh, ins, nh)
        dev = np.insert(dev, ins, 0.0)
        pos = bad + np.arange(bad.size)          # old segment starts, after insertion
        redo = np.concatenate([pos, pos + 1])
        dev[redo] = border.deviation(redo, rows, cols, side, lon, lat)


def _earth_of(model):
    earth = getattr(model, "earth", None)
    if earth is None or not hasattr(earth, "enu_basis"):
        earth = _wgs84()
    return earth


def _round_trip(model, rows, cols, lon, lat, h, where, n_rows, n_cols, tol_px=0.02):
    """Every (row, col) -> ground -> image must come back: otherwise another pixel sees
    the same ground point (the image folds over itself, e.g. a scan that crosses a
    pole and comes back) or the projection is not reliable there; either way no
    outline in lon/lat would be right."""
    with np.errstate(invalid="ignore"):
        r2, c2, st = model.project(lon, lat, h, return_status=True)
    r2, c2, st = np.asarray(r2, float), np.asarray(c2, float), np.asarray(st)
    err = np.hypot(r2 - rows, c2 - cols)
    bad = ~(err <= tol_px)
    if not bad.any():
        return
    k = int(np.flatnonzero(bad)[0])
    hk = h if np.ndim(h) == 0 else h[k]
    here = (f"the ground point of {where} row {rows[k]:.1f}, col {cols[k]:.1f} (lon "
            f"{lon[k]:.6f}, lat {lat[k]:.6f})")
    if st[k] == 0:
        lon2, lat2 = model.localize(r2[k], c2[k], hk)
        same = _earth_of(model).distance_m(lon[k], lat[k], lon2, lat2, hk) < 0.01
        inside = -0.5 <= r2[k] <= n_rows - 0.5 and -0.5 <= c2[k] <= n_cols - 0.5
        if same and inside:
            raise ProjectionError(
                f"footprint: the image folds over itself: {here} is also seen at row "
                f"{r2[k]:.1f}, col {c2[k]:.1f} (a scan across a pole?); its outline is "
                "not a polygon")
        if same:
            raise ProjectionError(
                f"footprint: {here} is also seen by the sensor line extended beyond the "
                f"image (row {r2[k]:.1f}, col {c2[k]:.1f}) and the projection finds that "
                "one (a scan near a pole with a fast yaw?); the outline cannot be "
                "checked")
        what = f"row {r2[k]:.1f}, col {c2[k]:.1f}"
    else:
        from .earth import Status
        what = Status.describe(st[k])
    raise ProjectionError(
        f"footprint: {int(bad.sum())} {where} points do not project back to where they "
        f"were localized (first: row {rows[k]:.1f}, col {cols[k]:.1f} -> {what}); the "
        "model is not one-to-one there, no outline can be drawn")


def _check_one_to_one(model, n_rows, n_cols, h, n=17):
    """Refuse a border through a pole, and a fold: image points of an n x n grid that
    do not project back, or a change of orientation of the grid's ground image."""
    r = np.linspace(-0.5, n_rows - 0.5, n)
    c = np.linspace(-0.5, n_cols - 0.5, n)
    R, C = (a.ravel() for a in np.meshgrid(r, c, indexing="ij"))
    lon, lat = _localize(model, R, C, h)
    _check_pole_on_border(model, n_rows, n_cols, h, lat)
    earth = _earth_of(model)
    X = earth.to_cartesian(lon, lat, np.full(R.shape, float(h))).reshape(3, n, n)
    dr = X[:, 1:, :-1] - X[:, :-1, :-1]
    dc = X[:, :-1, 1:] - X[:, :-1, :-1]
    up = earth.up(X[:, :-1, :-1].reshape(3, -1)).reshape(3, n - 1, n - 1)
    orient = np.einsum("i...,i...->...", np.cross(dr, dc, axis=0), up)
    if (orient > 0).any() and (orient < 0).any():
        raise ProjectionError("footprint: the image folds over itself (its ground grid "
                              "changes orientation, e.g. a scan across a pole); its "
                              "outline is not a polygon")
    _round_trip(model, R, C, lon, lat, h, "grid", n_rows, n_cols)


def _polygon_from_ring(lon, lat):
    """shapely geometry of a closed ring given in lon/lat, cut at the antimeridian and
    closed through a pole when the ring winds around one."""
    from shapely.geometry import MultiPolygon, Polygon, box
    from shapely.geometry.polygon import orient
    from shapely.ops import unary_union

    lon_u = lon[0] + np.concatenate([[0.0], np.cumsum(_wrap(np.diff(lon)))])
    closing = _wrap(lon[0] - lon[-1])
    winding = lon_u[-1] + closing - lon_u[0]
    xs, ys = list(lon_u), list(lat)
    polar = abs(winding) > 180.0
    if polar:
        pole = 90.0 if np.mean(lat) > 0 else -90.0
        end = lon_u[-1] + closing
        xs += [end, end, lon_u[0]]
        ys += [lat[0], pole, pole]
    if polar:
        seam = _polar_polygon_at_antimeridian(lon, lat, pole)
        if seam is not None:
            bbox = ([-180.0, float(lat.min()), 180.0, 90.0] if pole > 0
                    else [-180.0, -90.0, 180.0, float(lat.max())])
            return orient(seam, 1.0), bbox, polar
    poly = Polygon(list(zip(xs, ys)))
    if not poly.is_valid:
        from shapely.validation import explain_validity
        raise ProjectionError(f"footprint: the image border crosses itself in lon/lat "
                              f"({explain_validity(poly)}); no valid outline")
    x0, _, x1, _ = poly.bounds
    pieces = []
    for kk in range(int(math.floor((x0 + 180.0) / 360.0)),
                    int(math.floor((x1 + 180.0) / 360.0)) + 1):
        part = poly.intersection(box(-180.0 + 360.0 * kk, -90.0, 180.0 + 360.0 * kk, 90.0))
        if part.is_empty:
            continue
        from shapely import affinity
        part = affinity.translate(part, xoff=-360.0 * kk)
        pieces.extend(getattr(part, "geoms", [part]))
    pieces = [p for p in pieces if isinstance(p, Polygon) and p.area > 0]
    geom = unary_union(pieces) if polar else (pieces[0] if len(pieces) == 1
                                              else MultiPolygon(pieces))
    if geom.is_empty or not geom.is_valid:
        raise ProjectionError("footprint: the image border passes through (or too close "
                              "to) a pole; its outline cannot be drawn in lon/lat")
    if isinstance(geom, Polygon):
        geom = orient(geom, 1.0)
    else:
        geom = MultiPolygon([orient(p, 1.0) for p in geom.geoms])
    lon_min, lon_max = float(lon_u.min()), float(lon_u.max())
    if polar:
        bbox = ([-180.0, float(lat.min()), 180.0, 90.0] if pole > 0
                else [-180.0, -90.0, 180.0, float(lat.max())])
    else:
        w, e = float(_wrap(lon_min)), float(_wrap(lon_max))
        if lon_max - lon_min >= 360.0:
            w, e = -180.0, 180.0
        if e == -180.0 and lon_max > lon_min:
            e = 180.0
        bbox = [w, float(lat.min()), e, float(lat.max())]
    return geom, bbox, polar


def _polar_polygon_at_antimeridian(lon, lat, pole):
    """The polygon of a ring that winds once around a pole, built with its seam on the
    antimeridian: open the ring where it crosses ±180°, add the two crossing points and
    close through the pole.  No cutting or union, so the result does not depend on
    GEOS's handling of touching pieces.  None if the ring crosses the antimeridian more
    than once (the caller then cuts and merges)."""
    from shapely.geometry import Polygon

    lon_w = _wrap(np.asarray(lon, dtype=float))
    jumps = np.flatnonzero(np.abs(np.diff(np.append(lon_w, lon_w[0]))) > 180.0)
    if jumps.size != 1:
        return None
    j = int(jumps[0])
    order = np.roll(np.arange(lon_w.size), -(j + 1))  # start just after the crossing
    x, y = lon_w[order], np.asarray(lat, dtype=float)[order]
    # the crossing between the last point and the first, in unwrapped longitude
    x_last = x[-1]
    x_first = x_last + _wrap(x[0] - x_last)
    edge = 180.0 if x_first > x_last else -180.0
    if x_last < 0 and edge == -180.0 or x_last > 0 and edge == 180.0:
        f = (edge - x_last) / (x_first - x_last)
    else:
        return None
    y_cross = float(y[-1] + f * (y[0] - y[-1]))
    start = -edge  # the first point sits just past the antimeridian, on the other side
    ring = ([(start, y_cross)] + list(zip(x.tolist(), y.tolist()))
            + [(edge, y_cross), (edge, pole), (start, pole)])
    poly = Polygon(ring)
    return poly if poly.is_valid and poly.area > 0 else None


def _check_pole_on_border(model, n_rows, n_cols, h, lat):
    """A border through (or within a pixel of) a pole has no lon/lat outline."""
    if np.abs(lat).max() < 80.0:
        return
    r, c = model.project(np.array([0.0, 0.0]), np.array([90.0, -90.0]), h)
    d = np.min(np.abs(np.stack([r + 0.5, r - (n_rows - 0.5), c + 0.5,
                                c - (n_cols - 0.5)])), axis=0)
    inside = (r > -1.5) & (r < n_rows + 0.5) & (c > -1.5) & (c < n_cols + 0.5)
    if np.any(inside & (d < 1.0)):
        raise ProjectionError("footprint: the image border passes through (or within a "
                              "pixel of) a pole; its outline cannot be drawn in lon/lat")


def view_angles(model, row, col, h, *, dh: float = 100.0):
    """Incidence angle (deg from the local vertical) and azimuth (deg clockwise from
    north, ground -> satellite) of the line of sight of (row, col) at height ``h``,
    from two localizations of the same image point at ``h`` and ``h + dh`` (exact for
    a straight ray), plus the ground sampling distances (m) along rows and columns.

    Examples
    --------
    >>> import pbsensor
    >>> s = pbsensor.load_scene("demo")
    >>> inc, az, gsd_row, gsd_col = view_angles(s.model, 17856.5, 15000.0, 0.0)
    >>> 0 < inc < 10 and 0.6 < gsd_col < 0.8
    True
    """
    earth = getattr(model, "earth", None)
    if earth is None or not hasattr(earth, "enu_basis"):
        earth = _wgs84()
    lon1, lat1 = _localize(model, np.array([row, row, row + 1.0, row]),
                           np.array([col, col, col, col + 1.0]),
                           np.array([h, h + dh, h, h]))
    X = earth.to_cartesian(lon1, lat1, np.array([h, h + dh, h, h]))
    v = X[:, 1] - X[:, 0]
    v /= np.linalg.norm(v)
    E, N, U = earth.enu_basis(lon1[0], lat1[0])
    inc = math.degrees(math.acos(max(-1.0, min(1.0, float(v @ U)))))
    az = math.degrees(math.atan2(float(v @ E), float(v @ N))) % 360.0
    gsd_row = float(np.linalg.norm(X[:, 2] - X[:, 0]))
    gsd_col = float(np.linalg.norm(X[:, 3] - X[:, 0]))
    return inc, az, gsd_row, gsd_col


def _wgs84():
    try:
        from .wgs84 import WGS84Earth
        return WGS84Earth()
    except Exception:  # pragma: no cover - the WGS84 module is optional here
        from .earth import SphericalEarth
        return SphericalEarth(radius_m=6378137.0)


def _round_coords(obj, nd=7):
    if isinstance(obj, (list, tuple)):
        if obj and isinstance(obj[0], (int, float)):
            return [round(float(v), nd) for v in obj]
        return [_round_coords(o, nd) for o in obj]
    return obj


def footprint_feature(source, *, h: Optional[float] = None, dem=None,
                      tol_px: float = 0.05, max_vertices: int = 1 << 16,
                      size: Optional[Tuple[int, int]] = None) -> dict:
    """The footprint of a scene, model or RPC as an RFC 7946 GeoJSON Feature (dict).

    Parameters
    ----------
    source : Scene, PushbroomModel or RPC
    h : float, optional
        Constant height (m); default: the scene's reference height (its guidance
        ``h0``, else 0) or the RPC's HEIGHT_OFF.
    dem : path or callable, optional
        A DEM raster (any CRS rasterio/pyproj understand), or a vectorized sampler
        ``f(lon_deg, lat_deg) -> (h, inside)`` (arrays; ``inside`` False where it has no
        height), e.g. a :func:`grid_sampler` of a grid read from a QGIS raster layer
        (no rasterio needed); each border vertex is iterated
        to the DEM height, and the tolerance is checked at the DEM's heights.
    tol_px : float
        Largest allowed distance (px) between the true border and the midpoint of any
        polygon segment (a straight lon/lat segment, as GeoJSON draws it, at the
        height there); segments are bisected until every one satisfies it.
    max_vertices : int
        Cap on the vertices; :class:`ProjectionError` when the tolerance cannot be met
        within it (a polygon that misses the tolerance is never returned).
    size : (int, int), optional
        (rows, cols) of the image; needed for an RPC that does not carry its size
        (otherwise guessed as ``2 * LINE_OFF + 1`` x ``2 * SAMP_OFF + 1``, with a
        warning and ``"size_guessed": true`` in the properties).

    Returns
    -------
    dict
        ``{"type": "Feature", "bbox": [...], "geometry": {...}, "properties": {...}}``
        with coordinates rounded to 7 decimals and counter-clockwise exteriors.

    Raises
    ------
    ProjectionError
        When border points cannot be localized, the image folds over itself (two
        pixels see the same ground point), the border passes through a pole, or the
        tolerance cannot be met.

    Examples
    --------
    >>> import pbsensor
    >>> f = footprint_feature(pbsensor.load_scene("demo"))
    >>> f["geometry"]["type"], f["properties"]["rows"]
    ('Polygon', 35714)
    >>> f["properties"]["border_max_deviation_px"] <= 0.05
    True
    """
    from shapely.geometry import mapping

    model = _model_of(source)
    if size is not None:
        n_rows, n_cols = _check_size(size)
        guessed = False
    else:
        n_rows, n_cols = image_size(source)
        guessed = isinstance(source, RPC) and (source.n_rows is None
                                               or source.n_cols is None)
        if guessed:
            warnings.warn(f"the RPC does not give the image size: assuming {n_rows} rows "
                          f"x {n_cols} cols (2 * LINE_OFF + 1, 2 * SAMP_OFF + 1); give "
                          "the size (--size ROWSxCOLS) if it differs", UserWarning,
                          stacklevel=2)
    h_used = reference_height(source) if h is None else float(h)
    if not math.isfinite(h_used):
        raise InputError(f"height must be a finite number, got {h!r}", field="height")
    if not tol_px > 0:
        raise InputError(f"tolerance must be positive, got {tol_px!r}", field="tol_px")
    if dem is None:
        sample = None
    elif callable(dem):  # the caller's own height source (e.g. a QGIS raster layer)
        def sample(lon, lat, _f=dem):
            hh, inside = _f(np.asarray(lon, float), np.asarray(lat, float))
            hh = np.asarray(hh, float)
            return hh, np.asarray(inside, bool) & np.isfinite(hh)
        dem = getattr(dem, "__name__", "DEM sampler")
    else:
        sample = _dem_sampler(dem)
    _check_one_to_one(model, n_rows, n_cols, h_used)
    border = _Border(model, n_rows, n_cols, h_used, sample, dem)
    rows, cols, side, lon, lat, heights, worst = _densify(border, tol_px, max_vertices)
    _round_trip(model, rows, cols, lon, lat, heights, "border", n_rows, n_cols)
    _check_pole_on_border(model, n_rows, n_cols, h_used, lat)
    geom, bbox, polar = _polygon_from_ring(lon, lat)
    if polar:
        _check_pole_inside(model, n_rows, n_cols, h_used, lat)
    gj = mapping(geom)
    gj = {"type": gj["type"], "coordinates": _round_coords(
        json.loads(json.dumps(gj["coordinates"])))}

    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    hc = h_used
    if sample is not None:
        _, _, hcs = _heights_from_dem(model, np.array([rc]), np.array([cc]), h_used,
                                      sample, dem)
        hc = float(hcs[0])
    inc, az, gsd_r, gsd_c = view_angles(model, rc, cc, hc)
    props = {
        "sensor": _sensor(source),
        "start_time": getattr(source, "start_time", None),
        "end_time": _end_time(source),
        "rows": n_rows,
        "cols": n_cols,
        "size_guessed": bool(guessed),
        "height_m": None if sample is not None else h_used,
        "dem": None if dem is None else str(dem),
        "dem_height_range_m": (None if sample is None else
                               [round(float(heights.min()), 3),
                                round(float(heights.max()), 3)]),
        "centre_height_m": round(hc, 3),
        "gsd_m": round(math.sqrt(gsd_r * gsd_c), 4),
        "gsd_row_m": round(gsd_r, 4),
        "gsd_col_m": round(gsd_c, 4),
        "incidence_deg": round(inc, 6),
        "azimuth_deg": round(az, 6),
        "vertices": int(rows.size),
        "border_tolerance_px": tol_px,
        "border_max_deviation_px": float(f"{worst:.3g}"),
        "crosses_antimeridian": gj["type"] == "MultiPolygon",
        "contains_pole": bool(polar),
    }
    return {"type": "Feature", "bbox": [round(v, 7) for v in bbox], "geometry": gj,
            "properties": props}


def _check_size(size):
    try:
        n_rows, n_cols = (int(v) for v in size)
        ok = all(int(v) == float(v) for v in size) and n_rows >= 1 and n_cols >= 1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"image size must be two positive integers (rows, cols), got "
                         f"{size!r}", field="size")
    return n_rows, n_cols


def _check_pole_inside(model, n_rows, n_cols, h, lat):
    """A ring that winds around a pole must enclose it in the image too."""
    pole = 90.0 if np.mean(lat) > 0 else -90.0
    r, c, st = model.project(0.0, pole, h, return_status=True)
    inside = st == 0 and -0.5 < r < n_rows - 0.5 and -0.5 < c < n_cols - 0.5
    if not inside:
        raise ProjectionError("footprint: the border winds around the pole but the pole "
                              "does not project inside the image; no consistent outline")


def _sensor(source) -> str:
    if isinstance(source, RPC):
        return source.sensor or "RPC"
    model = _model_of(source)
    ins = getattr(model, "instrument", None)
    return getattr(ins, "name", "") or getattr(source, "name", "") or ""


def _end_time(source):
    start = getattr(source, "start_time", None)
    dur = getattr(source, "duration_s", None)
    if not start or dur is None:
        return None
    try:
        t = _dt.datetime.fromisoformat(str(start).replace("Z", "+00:00"))
    except ValueError:
        return None
    end = t + _dt.timedelta(seconds=float(dur))
    txt = end.isoformat()
    return txt.replace("+00:00", "Z")


def footprint_geojson(source, *, h=None, dem=None, tol_px: float = 0.05,
                      size: Optional[Tuple[int, int]] = None) -> str:
    """The footprint as RFC 7946 GeoJSON text (a FeatureCollection of one Feature);
    options as for :func:`footprint_feature`.

    Examples
    --------
    >>> import json, pbsensor
    >>> fc = json.loads(footprint_geojson(pbsensor.load_scene("demo")))
    >>> fc["features"][0]["properties"]["cols"]
    30000
    """
    feat = footprint_feature(source, h=h, dem=dem, tol_px=tol_px, size=size)
    fc = {"type": "FeatureCollection", "bbox": feat["bbox"], "features": [feat]}
    return json.dumps(fc, indent=None, separators=(",", ":")) + "\n"


def footprint(scene, *, h: Optional[float] = None, dem=None, tol_px: float = 0.05,
              size: Optional[Tuple[int, int]] = None):
    """The footprint of a scene (or model, or RPC) as a shapely geometry.

    Parameters
    ----------
    scene : Scene, PushbroomModel or RPC
    h : float, optional
        Constant height (m); default the scene's reference height / RPC HEIGHT_OFF.
    dem : path or callable, optional
        DEM raster, or a sampler ``f(lon_deg, lat_deg) -> (h, inside)``; border vertices
        are iterated to its heights.
    tol_px : float
        Border tolerance in pixels.
    size : (int, int), optional
        (rows, cols) of the image, for an RPC that does not carry its size.

    Returns
    -------
    shapely.geometry.Polygon or MultiPolygon
        Lon/lat (degrees), counter-clockwise; a MultiPolygon when cut at the
        antimeridian.

    Examples
    --------
    >>> import pbsensor
    >>> g = pbsensor.footprint(pbsensor.load_scene("demo"))
    >>> g.geom_type, g.exterior.is_ccw
    ('Polygon', True)
    """
    from shapely.geometry import shape
    feat = footprint_feature(scene, h=h, dem=dem, tol_px=tol_px, size=size)
    return shape(feat["geometry"])
