"""Scene footprints: the ground outline of the image as RFC 7946 GeoJSON or shapely.

The outline follows the *outer* edges of the border pixels (rows −0.5 and
n_rows − 0.5, columns −0.5 and n_cols − 0.5).  Each side is sampled densely enough that
the polygon (straight segments in lon/lat, as GeoJSON is drawn) departs from the true
curved border by at most ``tol_px`` pixels, checked by projecting the midpoint of every
segment back into the image.  The height is constant (the scene's reference height, or
an RPC's HEIGHT_OFF — not 0) or taken from a DEM, iterated per vertex.

Footprints crossing the antimeridian are cut into a MultiPolygon; a footprint around a
pole is closed along the antimeridian through the pole (a correct polygon in lon/lat).
Works with any model that has ``localize``/``project`` (physical models and RPCs).
shapely, pyproj and rasterio are imported lazily.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from typing import Optional

import numpy as np

from .errors import InputError, PbsensorError, ProjectionError
from .rpc import RPC, image_size, reference_height

__all__ = ["footprint", "footprint_feature", "footprint_geojson", "border_samples",
           "view_angles"]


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


def _segment_deviation(model, rows, cols, side, lon, lat, h, n_rows, n_cols):
    """Pixel distance of each chord's midpoint from its image side (per segment)."""
    lon_n = np.roll(lon, -1)
    lat_n = np.roll(lat, -1)
    mlon = _wrap(lon + 0.5 * _wrap(lon_n - lon))
    mlat = 0.5 * (lat + lat_n)
    hh = h if np.ndim(h) == 0 else 0.5 * (h + np.roll(h, -1))
    r, c = model.project(mlon, mlat, hh)
    edge = np.where(side % 2 == 0, np.where(side == 0, -0.5, n_rows - 0.5),
                    np.where(side == 1, n_cols - 0.5, -0.5))
    dev = np.where(side % 2 == 0, np.abs(r - edge), np.abs(c - edge))
    return np.where(np.isfinite(dev), dev, np.inf)


def _dem_sampler(dem):
    """A vectorized bilinear sampler ``f(lon, lat) -> (h, inside)`` of a DEM (rasterio)."""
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
    # pixel coordinates from the affine geotransform, written out (works with affine 2
    # and 3, whose operators differ)
    det = tr.a * tr.e - tr.b * tr.d
    proj = None
    if crs is not None and not crs.is_geographic:
        from pyproj import Transformer
        proj = Transformer.from_crs("EPSG:4326", crs.to_wkt(), always_xy=True)

    def sample(lon, lat):
        x, y = (lon, lat) if proj is None else proj.transform(lon, lat)
        dx = np.asarray(x, float) - tr.c
        dy = np.asarray(y, float) - tr.f
        fx = (tr.e * dx - tr.b * dy) / det - 0.5
        fy = (-tr.d * dx + tr.a * dy) / det - 0.5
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


def _densify(model, n_rows, n_cols, h, tol_px, max_per_side):
    k = np.array([max(4, int(math.ceil(n_cols / 4096))), max(4, int(math.ceil(n_rows / 4096))),
                  max(4, int(math.ceil(n_cols / 4096))), max(4, int(math.ceil(n_rows / 4096)))])
    while True:
        rows, cols, side = border_samples(n_rows, n_cols, k)
        lon, lat = _localize(model, rows, cols, h)
        dev = _segment_deviation(model, rows, cols, side, lon, lat, h, n_rows, n_cols)
        worst = np.array([dev[side == s].max() for s in range(4)])
        bad = (worst > tol_px) & (k < max_per_side)
        if not bad.any():
            return rows, cols, side, lon, lat, float(worst.max())
        k = np.where(bad, np.minimum(2 * k, max_per_side), k)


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
        poly = poly.buffer(0)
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
                      tol_px: float = 0.05, max_per_side: int = 1 << 14) -> dict:
    """The footprint of a scene, model or RPC as an RFC 7946 GeoJSON Feature (dict).

    Parameters
    ----------
    source : Scene, PushbroomModel or RPC
    h : float, optional
        Constant height (m); default: the scene's reference height (its guidance
        ``h0``, else 0) or the RPC's HEIGHT_OFF.
    dem : path, optional
        A DEM raster (any CRS rasterio/pyproj understand); each border vertex is
        iterated to the DEM height.
    tol_px : float
        Largest allowed distance (px) between a polygon segment's midpoint and the true
        border (the densification stops when every side satisfies it).
    max_per_side : int
        Cap on the vertices of one side.

    Returns
    -------
    dict
        ``{"type": "Feature", "bbox": [...], "geometry": {...}, "properties": {...}}``
        with coordinates rounded to 7 decimals and counter-clockwise exteriors.

    Examples
    --------
    >>> import pbsensor
    >>> f = footprint_feature(pbsensor.load_scene("demo"))
    >>> f["geometry"]["type"], f["properties"]["rows"]
    ('Polygon', 35714)
    """
    from shapely.geometry import mapping

    model = _model_of(source)
    n_rows, n_cols = image_size(source)
    h_used = reference_height(source) if h is None else float(h)
    if not math.isfinite(h_used):
        raise InputError(f"height must be a finite number, got {h!r}", field="height")
    rows, cols, side, lon, lat, worst = _densify(model, n_rows, n_cols, h_used, tol_px,
                                                 max_per_side)
    _check_pole_on_border(model, n_rows, n_cols, h_used, lat)
    heights = None
    if dem is not None:
        sample = _dem_sampler(dem)
        lon, lat, heights = _heights_from_dem(model, rows, cols, h_used, sample, dem)
    geom, bbox, polar = _polygon_from_ring(lon, lat)
    gj = mapping(geom)
    gj = {"type": gj["type"], "coordinates": _round_coords(
        json.loads(json.dumps(gj["coordinates"])))}

    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    hc = h_used
    if heights is not None:
        sample_c = _dem_sampler(dem)
        _, _, hcs = _heights_from_dem(model, np.array([rc]), np.array([cc]), h_used,
                                      sample_c, dem)
        hc = float(hcs[0])
    inc, az, gsd_r, gsd_c = view_angles(model, rc, cc, hc)
    props = {
        "sensor": _sensor(source),
        "start_time": getattr(source, "start_time", None),
        "end_time": _end_time(source),
        "rows": n_rows,
        "cols": n_cols,
        "height_m": None if heights is not None else h_used,
        "dem": None if dem is None else str(dem),
        "dem_height_range_m": (None if heights is None else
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


def footprint_geojson(source, *, h=None, dem=None, tol_px: float = 0.05) -> str:
    """The footprint as RFC 7946 GeoJSON text (a FeatureCollection of one Feature)."""
    feat = footprint_feature(source, h=h, dem=dem, tol_px=tol_px)
    fc = {"type": "FeatureCollection", "bbox": feat["bbox"], "features": [feat]}
    return json.dumps(fc, indent=None, separators=(",", ":")) + "\n"


def footprint(scene, *, h: Optional[float] = None, dem=None, tol_px: float = 0.05):
    """The footprint of a scene (or model, or RPC) as a shapely geometry.

    Parameters
    ----------
    scene : Scene, PushbroomModel or RPC
    h : float, optional
        Constant height (m); default the scene's reference height / RPC HEIGHT_OFF.
    dem : path, optional
        DEM raster; border vertices are iterated to its heights.
    tol_px : float
        Border tolerance in pixels.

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
    feat = footprint_feature(scene, h=h, dem=dem, tol_px=tol_px)
    return shape(feat["geometry"])
