"""DEM sampling.

Bilinear samplers of in-memory grids and DEM files, the height range a scene sees,
heights of image points on the DEM.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from ..errors import InputError, PbsensorError
from ..geodesy.lon import wrap_lon_deg
from ..sensor.terrain import crs_of_dem, grid_sampler, ground_only, read_dem
from ._common import _localize, _model_of, image_size

__all__ = ["grid_sampler", "dem_sampler", "dem_height_range"]


def _dem_sampler(dem, dem_crs=None):
    """A vectorized bilinear sampler ``f(lon, lat) -> (h, inside)`` of a DEM file (the
    whole band, read with rasterio; a :class:`~pbsensor.sensor.terrain.DemGrid`)."""
    return read_dem(dem, dem_crs=dem_crs)


def dem_sampler(dem, *, dem_crs=None):
    """The height sampler ``f(lon_deg, lat_deg) -> (h, inside)`` of a DEM file, for the
    ``dem=`` option of :func:`pbsensor.gis.footprint.footprint_feature` (which also
    takes the file itself).

    Parameters
    ----------
    dem : path
        DEM raster (rasterio).
    dem_crs : str, optional
        The DEM's CRS (``"EPSG:4326"``, ``"EPSG:32611"``, WKT …) when the file has none:
        a DEM without CRS is never guessed as lon/lat.  When the file has a CRS, a
        different ``dem_crs`` is refused.

    Raises
    ------
    InputError
        DEM unreadable, without CRS and no ``dem_crs``, or ``dem_crs`` unknown or
        contradicting the file's CRS.

    Examples
    --------
    >>> import os, tempfile, numpy as np, rasterio
    >>> from rasterio.transform import from_bounds
    >>> p = os.path.join(tempfile.mkdtemp(), "nocrs.tif")
    >>> with rasterio.open(p, "w", driver="GTiff", width=10, height=10, count=1,
    ...                    dtype="float32",
    ...                    transform=from_bounds(-150, -1, -149, 0, 10, 10)) as ds:
    ...     ds.write(np.full((10, 10), 1200, "float32"), 1)
    >>> h, inside = dem_sampler(p, dem_crs="EPSG:4326")(np.array([-149.5]), np.array([-0.5]))
    >>> float(h[0]), bool(inside[0])
    (1200.0, True)
    """
    return read_dem(dem, dem_crs=dem_crs)


def dem_height_range(
    source,
    dem,
    *,
    search_range: Tuple[float, float] = (-500.0, 9000.0),
    margin_m: Optional[float] = None,
    dem_crs: Optional[str] = None,
) -> Tuple[float, float]:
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
        Margin added at both ends (default 10 % of the range, at least 50 m).
    dem_crs : str, optional
        The DEM's CRS when the file has none (see :func:`dem_sampler`).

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
        zmin, zmax = _dem_min_max(source, dem, lo, hi, dem_crs=dem_crs)
        m = max(50.0, 0.1 * (zmax - zmin)) if margin_m is None else float(margin_m)
        lo, hi = zmin - m, zmax + m
    return lo, hi


def _dem_min_max(source, dem, h_lo, h_hi, n=21, max_chunk=1 << 22, dem_crs=None):
    # rasterio: optional extra [gis], only raster files need it
    import rasterio
    from rasterio.errors import RasterioIOError
    from rasterio.windows import Window, from_bounds
    from shapely import contains_xy
    from shapely.geometry import MultiPoint

    model = _model_of(source)
    n_rows, n_cols = image_size(source)
    R, C = (
        a.ravel()
        for a in np.meshgrid(
            np.linspace(-0.5, n_rows - 0.5, n), np.linspace(-0.5, n_cols - 0.5, n), indexing="ij"
        )
    )
    lon1, lat1 = _localize(model, R, C, h_lo)
    lon2, lat2 = _localize(model, R, C, h_hi)
    lons, lats = np.concatenate([lon1, lon2]), np.concatenate([lat1, lat2])
    ref = float(lon1[R.size // 2])
    ulon = ref + wrap_lon_deg(lons - ref)
    hull = MultiPoint(np.c_[ulon, lats]).convex_hull
    try:
        ds = rasterio.open(str(dem))
    except (RasterioIOError, OSError) as exc:
        raise InputError(f"cannot open DEM: {str(exc).splitlines()[0]}", path=dem) from None
    with ds:
        crs_wkt = crs_of_dem(ds, dem, dem_crs)
        to_dem = from_dem = None
        # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
        from pyproj import CRS, Transformer

        if not CRS.from_user_input(crs_wkt).is_geographic:
            to_dem = Transformer.from_crs("EPSG:4326", crs_wkt, always_xy=True)
            from_dem = Transformer.from_crs(crs_wkt, "EPSG:4326", always_xy=True)
        ring = (
            np.asarray(hull.exterior.coords)
            if hull.geom_type == "Polygon"
            else np.asarray(hull.coords)
        )
        bx, by = ring[:, 0], ring[:, 1]
        if to_dem is not None:
            bx, by = to_dem.transform(wrap_lon_deg(bx), by)
        x0, x1 = float(np.min(bx)), float(np.max(bx))
        y0, y1 = float(np.min(by)), float(np.max(by))
        b = ds.bounds
        if not (
            x0 >= b.left
            and x1 <= b.right
            and y0 >= min(b.bottom, b.top)
            and y1 <= max(b.bottom, b.top)
        ):
            raise InputError(
                "DEM does not cover the scene (its ground area spans "
                f"x {x0:.6f} .. {x1:.6f}, y {y0:.6f} .. {y1:.6f} in the DEM's "
                f"CRS; the DEM {b.left:.6f} .. {b.right:.6f}, {b.bottom:.6f} "
                f".. {b.top:.6f})",
                path=dem,
            )
        win = (
            from_bounds(x0, y0, x1, y1, ds.transform)
            .round_offsets(op="floor")
            .round_lengths(op="ceil")
        )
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
            x = ref + wrap_lon_deg(np.asarray(x) - ref)
            zz = ground_only(np.ma.filled(z.astype(float), np.nan))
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
                f"{lat[bad]:.6f} (border row {rows[bad]:g}, col {cols[bad]:g})",
                path=dem,
            )
        done = np.abs(hn - h) <= tol_m
        h = hn
        if done.all():
            lon, lat = _localize(model, rows, cols, h)
            return lon, lat, h
    raise PbsensorError(
        f"{dem}: heights did not converge at {int((~done).sum())} border "
        "points (terrain too steep for the view angle?)"
    )
