"""Scene footprints: the ground outline of the image as RFC 7946 GeoJSON or shapely.

The outline follows the *outer* edges of the border pixels (rows −0.5 and
n_rows − 0.5, columns −0.5 and n_cols − 0.5).  Segments are bisected (in image space)
until the polygon (straight segments in lon/lat, as GeoJSON is drawn, longitudes
unwrapped across ±180°) departs from the true curved border by at most ``tol_px``
pixels, checked by projecting points at 1/4, 1/2 and 3/4 of every segment, at their own height, back
into the image and measuring its distance from the border piece between the two
vertices (so a projection on another branch counts as a deviation).  The height is
constant (the scene's reference height, or an RPC's HEIGHT_OFF — not 0) or taken from
a DEM: the first intersection of each vertex's line of sight with the terrain
(:func:`~pbsensor.sensor.terrain.localize_on_dem`, only the DEM window the image can
see is read), and the tolerance is checked at the DEM's heights.  When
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
from typing import Callable, NamedTuple, Optional, Tuple

import numpy as np

from .._parallel import accepts_workers
from ..enums import Status
from ..errors import InputError, PbsensorError, ProjectionError
from ..geodesy.lon import wrap_lon_deg
from ..sensor.rpc import RPC
from ..sensor.terrain import SEARCH_RANGE, localize_on_dem, read_dem
from ._common import _earth_of, _localize, _model_of, image_size, reference_height
from .angles import view_angles
from .dem import _dem_sampler
from .options import FootprintOptions, finite_height
from .polygons import _polygon_from_ring, _round_coords

__all__ = [
    "border_samples",
    "FootprintOptions",
    "footprint_feature",
    "footprint_geojson",
    "footprint",
]


def border_samples(n_rows: int, n_cols: int, k):
    """(row, col) of ``k = (k_top, k_right, k_bottom, k_left)`` segments per side,
    clockwise in image space from the top-left outer corner (closing point excluded)."""
    r0, r1, c0, c1 = -0.5, n_rows - 0.5, -0.5, n_cols - 0.5
    kt, kr, kb, kl = k
    t = [np.arange(kt) / kt, np.arange(kr) / kr, np.arange(kb) / kb, np.arange(kl) / kl]
    rows = np.concatenate(
        [np.full(kt, r0), r0 + (r1 - r0) * t[1], np.full(kb, r1), r1 - (r1 - r0) * t[3]]
    )
    cols = np.concatenate(
        [c0 + (c1 - c0) * t[0], np.full(kr, c1), c1 - (c1 - c0) * t[2], np.full(kl, c0)]
    )
    side = np.concatenate([np.full(kt, 0), np.full(kr, 1), np.full(kb, 2), np.full(kl, 3)])
    return rows, cols, side


def _edge_distance(side, r, c, ra, ca, rb, cb, n_rows, n_cols):
    """Image-space distance (px) of (r, c) from the border piece between vertices a and b
    of ``side`` (0 top, 1 right, 2 bottom, 3 left): across the side, plus how far the
    point falls beyond the piece's ends along it (a wrong-branch projection far along
    the side is a deviation too)."""
    horiz = side % 2 == 0
    edge = np.where(
        horiz, np.where(side == 0, -0.5, n_rows - 0.5), np.where(side == 1, n_cols - 0.5, -0.5)
    )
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
        return _on_dem(self.model, rows, cols, self.sample, self.dem)

    def height_at(self, lon, lat):
        if self.sample is None:
            return np.full(np.shape(lon), self.h0)
        hh, inside = self.sample(lon, lat)
        if not inside.all():
            bad = int(np.flatnonzero(~inside)[0])
            raise InputError(
                f"DEM does not cover the scene: no height at lon "
                f"{lon[bad]:.6f}, lat {lat[bad]:.6f} (footprint border)",
                path=self.dem,
            )
        return hh

    def deviation(self, idx, rows, cols, side, lon, lat):
        """Deviation (px) of segments ``idx`` (from vertex i to i + 1, cyclic): points
        at 1/4, 1/2 and 3/4 of the straight lon/lat segment (as GeoJSON draws it;
        longitudes unwrapped across ±180°), at their own height (constant, or the
        DEM's there), projected into the image, against the border piece between the
        two vertices; the largest of the three."""
        n = rows.size
        j = (idx + 1) % n
        # the polygon is written with 7 decimals: measure the segments it draws
        lon, lat = np.round(lon, 7), np.round(lat, 7)
        t = np.array([0.25, 0.5, 0.75])[:, None]
        mlon = wrap_lon_deg(lon[idx] + t * wrap_lon_deg(lon[j] - lon[idx])).ravel()
        mlat = (lat[idx] + t * (lat[j] - lat[idx])).ravel()
        with np.errstate(invalid="ignore"):
            r, c = self.model.project(mlon, mlat, self.height_at(mlon, mlat))
        d = _edge_distance(
            np.tile(side[idx], 3),
            np.asarray(r, float),
            np.asarray(c, float),
            np.tile(rows[idx], 3),
            np.tile(cols[idx], 3),
            np.tile(rows[j], 3),
            np.tile(cols[j], 3),
            self.n_rows,
            self.n_cols,
        )
        return d.reshape(3, -1).max(axis=0)


def _initial_counts(n_rows, n_cols):
    kc = max(4, int(math.ceil(n_cols / 4096)))
    kr = max(4, int(math.ceil(n_rows / 4096)))
    return np.array([kc, kr, kc, kr])


def _densify(border, tol_px, max_vertices):
    """Bisect (in image space) every segment whose deviation exceeds ``tol_px`` until
    none does.  Raises :class:`ProjectionError` when ``max_vertices`` would be
    exceeded: a polygon that misses the tolerance is never returned."""
    rows, cols, side = border_samples(
        border.n_rows, border.n_cols, _initial_counts(border.n_rows, border.n_cols)
    )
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
                "or folds over itself, or the tolerance is too small (the 7-decimal "
                "coordinates alone move a vertex by up to 0.8 cm)"
            )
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
        pos = bad + np.arange(bad.size)  # old segment starts, after insertion
        redo = np.concatenate([pos, pos + 1])
        dev[redo] = border.deviation(redo, rows, cols, side, lon, lat)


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
    here = (
        f"the ground point of {where} row {rows[k]:.1f}, col {cols[k]:.1f} (lon "
        f"{lon[k]:.6f}, lat {lat[k]:.6f})"
    )
    if st[k] == 0:
        lon2, lat2 = model.localize(r2[k], c2[k], hk)
        same = _earth_of(model).distance_m(lon[k], lat[k], lon2, lat2, hk) < 0.01
        inside = -0.5 <= r2[k] <= n_rows - 0.5 and -0.5 <= c2[k] <= n_cols - 0.5
        if same and inside:
            raise ProjectionError(
                f"footprint: the image folds over itself: {here} is also seen at row "
                f"{r2[k]:.1f}, col {c2[k]:.1f} (a scan across a pole?); its outline is "
                "not a polygon"
            )
        if same:
            raise ProjectionError(
                f"footprint: {here} is also seen by the sensor line extended beyond the "
                f"image (row {r2[k]:.1f}, col {c2[k]:.1f}) and the projection finds that "
                "one (a scan near a pole with a fast yaw?); the outline cannot be "
                "checked"
            )
        what = f"row {r2[k]:.1f}, col {c2[k]:.1f}"
    else:
        what = Status.describe(st[k])
    raise ProjectionError(
        f"footprint: {int(bad.sum())} {where} points do not project back to where they "
        f"were localized (first: row {rows[k]:.1f}, col {cols[k]:.1f} -> {what}); the "
        "model is not one-to-one there, no outline can be drawn"
    )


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
        raise ProjectionError(
            "footprint: the image folds over itself (its ground grid "
            "changes orientation, e.g. a scan across a pole); its "
            "outline is not a polygon"
        )
    _round_trip(model, R, C, lon, lat, h, "grid", n_rows, n_cols)


def _check_pole_on_border(model, n_rows, n_cols, h, lat):
    """A border through (or within a pixel of) a pole has no lon/lat outline."""
    if np.abs(lat).max() < 80.0:
        return
    r, c = model.project(np.array([0.0, 0.0]), np.array([90.0, -90.0]), h)
    d = np.min(np.abs(np.stack([r + 0.5, r - (n_rows - 0.5), c + 0.5, c - (n_cols - 0.5)])), axis=0)
    inside = (r > -1.5) & (r < n_rows + 0.5) & (c > -1.5) & (c < n_cols + 0.5)
    if np.any(inside & (d < 1.0)):
        raise ProjectionError(
            "footprint: the image border passes through (or within a "
            "pixel of) a pole; its outline cannot be drawn in lon/lat"
        )


@accepts_workers
def footprint_feature(
    source,
    *,
    h: Optional[float] = None,
    dem=None,
    tol_px: float = 0.05,
    max_vertices: int = 1 << 16,
    size: Optional[Tuple[int, int]] = None,
) -> dict:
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
    InputError
        A bad option, naming it (checked once by
        :class:`~pbsensor.gis.options.FootprintOptions`), or a DEM that cannot be read
        or does not cover the scene.

    Examples
    --------
    >>> import pbsensor
    >>> f = footprint_feature(pbsensor.load_scene("demo"))
    >>> f["geometry"]["type"], f["properties"]["rows"]
    ('Polygon', 35714)
    >>> f["properties"]["border_max_deviation_px"] <= 0.05
    True
    """
    # shapely >= 2: loaded on first use (only polygons need it; QGIS 3.22's Python lacks it)
    from shapely.geometry import mapping

    opts = FootprintOptions(h=h, dem=dem, tol_px=tol_px, max_vertices=max_vertices, size=size)
    model = _model_of(source)
    n_rows, n_cols, guessed = _image_size(source, opts)
    h_used = finite_height(reference_height(source), None) if opts.h is None else opts.h
    sample, dem_label = _height_source(opts.dem, model, n_rows, n_cols)
    _check_one_to_one(model, n_rows, n_cols, h_used)
    border = _Border(model, n_rows, n_cols, h_used, sample, dem_label)
    ring = _border_ring(border, opts)
    geom, bbox, polar = _polygon_from_ring(ring.lon, ring.lat)
    if polar:
        _check_pole_inside(model, n_rows, n_cols, h_used, ring.lat)
    gj = mapping(geom)
    gj = {
        "type": gj["type"],
        "coordinates": _round_coords(json.loads(json.dumps(gj["coordinates"]))),
    }
    props = _properties(source, border, ring, opts, guessed, gj["type"], polar)
    return {
        "type": "Feature",
        "bbox": [round(v, 7) for v in bbox],
        "geometry": gj,
        "properties": props,
    }


# -- the stages of footprint_feature --------------------------------------------------


def _image_size(source, opts: FootprintOptions) -> Tuple[int, int, bool]:
    """``(n_rows, n_cols, guessed)``: ``size``, else the source's; an RPC that does not
    carry its size gets ``2 * LINE_OFF + 1`` x ``2 * SAMP_OFF + 1`` with a warning."""
    if opts.size is not None:
        return opts.size[0], opts.size[1], False
    n_rows, n_cols = image_size(source)
    guessed = isinstance(source, RPC) and (source.n_rows is None or source.n_cols is None)
    if guessed:
        warnings.warn(
            f"the RPC does not give the image size: assuming {n_rows} rows "
            f"x {n_cols} cols (2 * LINE_OFF + 1, 2 * SAMP_OFF + 1); give "
            "size=(rows, cols) if it differs",
            UserWarning,
            stacklevel=4,  # the caller of footprint_feature (past its workers= wrapper)
        )
    if guessed and (n_rows < 2 or n_cols < 2):
        raise InputError(
            f"the RPC does not give the image size, and the size guessed from it "
            f"(2 * LINE_OFF + 1, 2 * SAMP_OFF + 1) is {n_rows} x {n_cols} px, below "
            "2 x 2: give size=(rows, cols)"
        )
    return n_rows, n_cols, guessed


def _height_source(dem, model=None, n_rows=None, n_cols=None) -> Tuple[Optional[Callable], object]:
    """``(sampler, label)`` of the DEM option: no sampler for a constant height, the
    caller's own sampler (labelled by its name), or a grid of a DEM file (with the
    model and image size: only the window the image's lines of sight can reach between
    the heights of :data:`~pbsensor.sensor.terrain.SEARCH_RANGE`)."""
    if dem is None:
        return None, None
    if callable(dem):  # the caller's own height source (e.g. a QGIS raster layer)

        def sample(lon, lat, _f=dem):
            hh, inside = _f(np.asarray(lon, float), np.asarray(lat, float))
            hh = np.asarray(hh, float)
            return hh, np.asarray(inside, bool) & np.isfinite(hh)

        sample.__name__ = getattr(dem, "__name__", "DEM sampler")
        if model is not None:
            sample.h_range = _sampler_range(sample, model, n_rows, n_cols)  # type: ignore[attr-defined]
        return sample, sample.__name__
    if model is None:
        return _dem_sampler(dem), dem
    bounds = _ground_box(model, n_rows, n_cols, SEARCH_RANGE)
    if bounds is None:
        return _dem_sampler(dem), dem
    grid = read_dem(dem, bounds)
    if not np.isfinite(grid.values).any():
        raise InputError("DEM does not cover the scene: it is nodata everywhere under it", path=dem)
    return grid, dem


def _ground_box(model, n_rows, n_cols, heights, k=64):
    """lon/lat box of the ground the image border reaches between ``heights`` (the
    ground of the image is bounded by that of its border); None when no border point
    can be localized."""
    t = np.linspace(-0.5, 1.0, k + 1)[:-1]
    t = np.clip(t + 0.5 / k, 0.0, 1.0)
    r1, c1 = n_rows - 0.5, n_cols - 0.5
    rows = np.r_[np.full(k, -0.5), -0.5 + t * n_rows, np.full(k, r1), r1 - t * n_rows]
    cols = np.r_[-0.5 + t * n_cols, np.full(k, c1), c1 - t * n_cols, np.full(k, -0.5)]
    lons, lats = [], []
    for h in heights:
        lon, lat, st = model.localize(rows, cols, float(h), return_status=True)
        lon, lat = np.asarray(lon, float), np.asarray(lat, float)
        ok = (np.asarray(st) == 0) & np.isfinite(lon) & np.isfinite(lat)
        lons.append(lon[ok])
        lats.append(lat[ok])
    lon, lat = np.concatenate(lons), np.concatenate(lats)
    if lon.size == 0:
        return None
    ref = float(lon[0])
    ulon = ref + wrap_lon_deg(lon - ref)
    return float(ulon.min()), float(lat.min()), float(ulon.max()), float(lat.max())


def _sampler_range(sample, model, n_rows, n_cols, k=129):
    """Heights bracketing a sampler's terrain over the ground the image can see: its
    range on a k x k lon/lat grid over that ground, widened by 10 % and 50 m (None:
    nothing there, the default search range applies)."""
    box = _ground_box(model, n_rows, n_cols, SEARCH_RANGE)
    if box is None:
        return None
    lon, lat = np.meshgrid(np.linspace(box[0], box[2], k), np.linspace(box[1], box[3], k))
    hh, inside = sample(wrap_lon_deg(lon.ravel()), lat.ravel())
    hh = np.asarray(hh, float)[np.asarray(inside, bool)]
    hh = hh[np.isfinite(hh)]
    if hh.size == 0:
        return None
    lo, hi = float(hh.min()), float(hh.max())
    m = 50.0 + 0.1 * (hi - lo)
    return lo - m, hi + m


def _on_dem(model, rows, cols, sample, label):
    """Ground points of image points on the DEM: the first intersection of their lines
    of sight with the terrain (:func:`~pbsensor.sensor.terrain.localize_on_dem`)."""
    h_range = getattr(sample, "h_range", None)
    lon, lat, h, st = localize_on_dem(
        model, rows, cols, sample, h_range=h_range, return_status=True
    )
    st = np.asarray(st)
    if st.any():
        bad = int(np.flatnonzero(st)[0])
        where = f"border row {rows[bad]:g}, col {cols[bad]:g}"
        if st[bad] in (Status.NO_DEM_DATA, Status.NO_INTERSECTION):
            raise InputError(
                f"DEM does not cover the scene: {Status.describe(int(st[bad]))} ({where})",
                path=label,
            )
        raise PbsensorError(
            f"{label}: no point on the DEM at {int(np.count_nonzero(st))} border points "
            f"({Status.describe(int(st[bad]))} at {where})"
        )
    return np.asarray(lon, float), np.asarray(lat, float), np.asarray(h, float)


class _Ring(NamedTuple):
    """The densified border: image vertices, their side, ground points and heights,
    and the largest deviation of a segment (px)."""

    rows: np.ndarray
    cols: np.ndarray
    side: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    heights: np.ndarray
    worst: float


def _border_ring(border: _Border, opts: FootprintOptions) -> _Ring:
    """The border densified to the tolerance, every vertex checked to project back to
    itself, and no pole on it."""
    ring = _Ring(*_densify(border, opts.tol_px, opts.max_vertices))
    n_rows, n_cols = border.n_rows, border.n_cols
    model = border.model
    _round_trip(
        model, ring.rows, ring.cols, ring.lon, ring.lat, ring.heights, "border", n_rows, n_cols
    )
    _check_pole_on_border(model, n_rows, n_cols, border.h0, ring.lat)
    return ring


def _properties(
    source,
    border: _Border,
    ring: _Ring,
    opts: FootprintOptions,
    guessed: bool,
    geom_type: str,
    polar: bool,
) -> dict:
    """The Feature's properties: sensor and times, size, heights, view angles and GSD at
    the image centre, the border's accuracy, and what the polygon crosses."""
    model, sample, h_used = border.model, border.sample, border.h0
    n_rows, n_cols = border.n_rows, border.n_cols
    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    hc = h_used
    if sample is not None:
        _, _, hcs = _on_dem(model, np.array([rc]), np.array([cc]), sample, border.dem)
        hc = float(hcs[0])
    inc, az, gsd_r, gsd_c = view_angles(model, rc, cc, hc)
    heights = ring.heights
    return {
        "sensor": _sensor(source),
        "start_time": getattr(source, "start_time", None),
        "end_time": _end_time(source),
        "rows": n_rows,
        "cols": n_cols,
        "size_guessed": bool(guessed),
        "height_m": None if sample is not None else h_used,
        "dem": None if border.dem is None else str(border.dem),
        "dem_height_range_m": (
            None
            if sample is None
            else [round(float(heights.min()), 3), round(float(heights.max()), 3)]
        ),
        "centre_height_m": round(hc, 3),
        "gsd_m": round(math.sqrt(gsd_r * gsd_c), 4),
        "gsd_row_m": round(gsd_r, 4),
        "gsd_col_m": round(gsd_c, 4),
        "incidence_deg": round(inc, 6),
        "azimuth_deg": round(az, 6),
        "vertices": int(ring.rows.size),
        "border_tolerance_px": opts.tol_px,
        "border_max_deviation_px": float(f"{ring.worst:.3g}"),
        "crosses_antimeridian": geom_type == "MultiPolygon",
        "contains_pole": bool(polar),
    }


def _check_pole_inside(model, n_rows, n_cols, h, lat):
    """A ring that winds around a pole must enclose it in the image too."""
    pole = 90.0 if np.mean(lat) > 0 else -90.0
    r, c, st = model.project(0.0, pole, h, return_status=True)
    inside = st == 0 and -0.5 < r < n_rows - 0.5 and -0.5 < c < n_cols - 0.5
    if not inside:
        raise ProjectionError(
            "footprint: the border winds around the pole but the pole "
            "does not project inside the image; no consistent outline"
        )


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


@accepts_workers
def footprint_geojson(
    source, *, h=None, dem=None, tol_px: float = 0.05, size: Optional[Tuple[int, int]] = None
) -> str:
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


@accepts_workers
def footprint(
    scene,
    *,
    h: Optional[float] = None,
    dem=None,
    tol_px: float = 0.05,
    size: Optional[Tuple[int, int]] = None,
):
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
    # shapely >= 2: loaded on first use (only polygons need it; QGIS 3.22's Python lacks it)
    from shapely.geometry import shape

    feat = footprint_feature(scene, h=h, dem=dem, tol_px=tol_px, size=size)
    return shape(feat["geometry"])
