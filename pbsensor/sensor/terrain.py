"""Image points on a DEM: the first intersection of the line of sight with the terrain.

Generic over any image model through its ``localize(row, col, h)`` (the physical model,
an RPC, a vendor product model): the line of sight of an image point is the curve
``h -> localize(row, col, h)``, and the point on the terrain is the highest root of

    f(h) = h - z(localize(row, col, h)),

``z`` the DEM's height (bilinear between pixel centres).  ``f`` is positive above the
terrain.  The ray's trace on the DEM's pixel grid is a quadratic through its points at
three heights bracketing the terrain (a model with straight rays, ``ray(row, col)``,
gives them by one ray per point met by the Earth at those heights; others by three
localizations).  For a DEM grid the search walks that trace down from the DEM's
highest height under it (the min/max of 8 x 8 pixel tiles narrow the height range)
through every DEM cell it crosses, and solves the quadratic ``f`` of each cell
exactly: the first cell where ``f`` reaches zero, or dips below it between the cell's
edges, holds the **first** root, the one a grazing ray meets on a ridge before the
valley behind it.  One Newton step on the quadratic trace, then secant steps on the
exact model (bisecting the bracket the exact evaluations give when a step does not
halve ``|f|``) end when ``|f| <= tol_m``; the result is the model's own
localization at that height.  The rare rays the exact stage does not settle, and a
sampler callable (no grid to walk), are searched by marching down in steps of at most
``step_px`` DEM pixels and regula falsi (Illinois) on the quadratic ray.

A DEM is a :class:`DemGrid` (a grid in memory: heights, GDAL geotransform, CRS), a
raster path (only the window the points need is read, with rasterio), or any
vectorized sampler ``f(lon_deg, lat_deg) -> (h, inside)``.  Heights are above the
ellipsoid; a DEM whose heights refer to a geoid (a vertical CRS in the file, or the
``geoid=`` option) is converted with pyproj's vertical grids, and a missing grid is an
error naming it.
"""

from __future__ import annotations

import inspect
import math
import os
import warnings
from typing import Any, Callable, Optional, Tuple, Union

import numpy as np

from .._batch import finish, flatten
from .._limits import H_MAX_M, H_MIN_M
from .._parallel import run_chunks
from ..enums import Status
from ..errors import InputError
from ..geodesy.lon import wrap_lon_deg
from ..geodesy.sphere import SphericalEarth

__all__ = ["DemGrid", "grid_sampler", "read_dem", "localize_on_dem", "GEOIDS"]

#: geoid names accepted by ``geoid=`` -> vertical CRS
GEOIDS = {"egm96": "EPSG:5773", "egm2008": "EPSG:3855", "egm08": "EPSG:3855"}

#: heights (m) bounding the search for the DEM window when nothing else is known
SEARCH_RANGE = (-500.0, 9000.0)

_ILLINOIS_ITER = 60
_EXACT_ITER = 12
_CHUNK = 1 << 15
# points per task of the thread pool (each runs the whole search on its points)
_DEM_CHUNK = 1 << 16
_WARM_ITER = 6
_MARCH_BLOCK = 2
#: largest padded grid (cells) given per-cell coefficient rows (16 bytes a cell)
_CELLS_MAX = 1 << 24


class DemGrid:
    """A DEM grid held in memory and its vectorized bilinear sampler.

    Pixel (i, j) (row i, column j) has its centre at fractional pixel coordinates
    (j + 0.5, i + 0.5) of the geotransform (GDAL's pixel-corner convention); heights
    are interpolated bilinearly between the four nearest pixel centres, held constant
    (clamped) in the outer half pixel.  A point is ``inside`` when it falls on the grid
    (its outer pixel edges included) and the interpolated height is finite, so any NaN
    (nodata) pixel among the four makes it outside.

    Parameters
    ----------
    values : array_like, shape (n_y, n_x)
        Heights (m above the ellipsoid), NaN for nodata; row 0 is the first line.
    geotransform : sequence of 6 floats
        GDAL's ``(x0, pixel_w, rot1, y0, rot2, pixel_h)``.
    crs_wkt : str, optional
        The grid's horizontal CRS.  None or a geographic CRS: x, y are longitude,
        latitude (degrees); otherwise lon/lat are transformed from EPSG:4326 with
        pyproj (``always_xy=True``).
    name : str, optional
        Where the grid came from (named in errors).

    Examples
    --------
    >>> import numpy as np
    >>> z = np.array([[0.0, 10.0], [20.0, 30.0]])
    >>> g = DemGrid(z, (10.0, 1.0, 0.0, 5.0, 0.0, -1.0))   # lon 10..12, lat 3..5
    >>> h, inside = g(np.array([11.0, 10.75, 13.0]), np.array([4.0, 4.25, 4.0]))
    >>> h[:2].tolist(), inside.tolist()
    ([15.0, 7.5], [True, True, False])
    >>> g.height_range()
    (0.0, 30.0)
    """

    def __init__(
        self, values: Any, geotransform: Any, crs_wkt: Optional[str] = None, name: Any = None
    ) -> None:
        arr = np.asarray(values, dtype=float)
        if arr.ndim != 2 or arr.size == 0:
            raise InputError(
                f"DEM grid must be a non-empty 2-D array, got shape {arr.shape}",
                path=name,
                field="values",
            )
        try:
            c, a, b, f, d, e = (float(v) for v in geotransform)
        except (TypeError, ValueError):
            raise InputError(
                f"geotransform must be 6 numbers, got {geotransform!r}",
                path=name,
                field="geotransform",
            ) from None
        det = a * e - b * d
        if not (all(math.isfinite(v) for v in (a, b, c, d, e, f)) and det != 0):
            raise InputError(
                f"geotransform must be 6 finite numbers with a non-singular "
                f"pixel size, got {tuple(geotransform)!r}",
                path=name,
                field="geotransform",
            )
        self.values = arr
        self.geotransform = (c, a, b, f, d, e)
        self.crs_wkt = crs_wkt or None
        self.name = None if name is None else str(name)
        self._det = det
        self._proj = None
        self._lon_ref = None
        if self.crs_wkt:
            # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
            from pyproj import CRS, Transformer

            crs = CRS.from_user_input(self.crs_wkt)
            if not crs.is_geographic:
                self._proj = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        if self._proj is None:
            # longitudes are wrapped to the grid's own range (a grid in 0..360 works)
            ny, nx = arr.shape
            self._lon_ref = c + a * nx / 2 + b * ny / 2
        self._range: Optional[Tuple[float, float]] = None

    # -- coordinates -------------------------------------------------------------
    def pixel(self, lon_deg, lat_deg):
        """Fractional pixel indices ``(fx, fy)`` of ground points (integers = pixel
        centres: ``values[round(fy), round(fx)]``)."""
        lon = np.asarray(lon_deg, float)
        lat = np.asarray(lat_deg, float)
        if self._proj is None:
            x = lon
            if lon.size and not (
                -180.0 <= np.min(lon) - self._lon_ref <= np.max(lon) - self._lon_ref < 180.0
            ):
                x = self._lon_ref + wrap_lon_deg(lon - self._lon_ref)
            y = lat
        else:
            x, y = self._proj.transform(lon, lat)
        c, a, b, f, d, e = self.geotransform
        if b == 0.0 and d == 0.0:  # north-up: the common case, fewer operations
            return (np.asarray(x, float) - (c + 0.5 * a)) / a, (
                np.asarray(y, float) - (f + 0.5 * e)
            ) / e
        dx = np.asarray(x, float) - c
        dy = np.asarray(y, float) - f
        fx = (e * dx - b * dy) / self._det - 0.5
        fy = (-d * dx + a * dy) / self._det - 0.5
        return fx, fy

    def sample_pixel(self, fx, fy):
        """Bilinear heights at fractional pixel indices: ``(h, inside)`` (h NaN where
        not inside)."""
        ny, nx = self.values.shape
        padded = self._padded
        fx, fy = np.broadcast_arrays(np.asarray(fx, float), np.asarray(fy, float))
        if fx.ndim == 0:
            h, ok = self.sample_pixel(fx.reshape(1), fy.reshape(1))
            return h[0], ok[0]
        inside = fx >= -0.5
        inside &= fx <= nx - 0.5
        inside &= fy >= -0.5
        inside &= fy <= ny - 0.5
        # the grid padded with its edge values: the outer half pixel is clamped
        x = np.clip(fx + 1.0, 0.0, nx)
        y = np.clip(fy + 1.0, 0.0, ny)
        j = x.astype(np.intp)
        i = y.astype(np.intp)
        x -= j
        y -= i
        k = i
        k *= nx + 2
        k += j
        v00 = padded.take(k)
        v01 = padded.take(k + 1)
        k += nx + 2
        v10 = padded.take(k)
        val = padded.take(k + 1)
        v01 -= v00
        v01 *= x
        v01 += v00
        val -= v10
        val *= x
        val += v10
        val -= v01
        val *= y
        val += v01
        val[~inside] = np.nan
        return val, np.isfinite(val)

    @property
    def _padded(self):
        p = self.__dict__.get("_pad")
        if p is None:
            p = np.pad(self.values, 1, mode="edge").ravel()
            self.__dict__["_pad"] = p
        return p

    @property
    def _cells(self):
        """Per bilinear cell of the padded grid (index ``i * (n_x + 2) + j``, corners
        ``(i, j)`` .. ``(i + 1, j + 1)``): ``z00, A, B, C`` of ``z00 + A u + B v + C u
        v``, float32 rows (one gather per cell); None for a grid too large to copy."""
        if "_cell_rows" not in self.__dict__:
            ny, nx = self.values.shape
            rows = None
            if (ny + 2) * (nx + 2) <= _CELLS_MAX:
                p = self._padded.reshape(ny + 2, nx + 2)
                rows = np.zeros((ny + 2, nx + 2, 4), dtype=np.float32)
                z00, z01, z10, z11 = p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]
                rows[:-1, :-1, 0] = z00
                rows[:-1, :-1, 1] = z01 - z00
                rows[:-1, :-1, 2] = z10 - z00
                rows[:-1, :-1, 3] = z11 - z01 - z10 + z00
                rows = rows.reshape(-1, 4)
            self.__dict__["_cell_rows"] = rows
        return self.__dict__["_cell_rows"]

    def __call__(self, lon_deg, lat_deg):
        """``(h, inside)`` at ground points (the sampler protocol)."""
        return self.sample_pixel(*self.pixel(lon_deg, lat_deg))

    def trace_height_bounds(self, px: Any, py: Any, tile: int = 8) -> Tuple[Any, Any]:
        """(low, high) heights of the DEM under traces spanning the pixel coordinates
        ``px, py`` (arrays (k, n): k points of each trace), from the min/max of
        ``tile`` x ``tile`` blocks (the traces widened by one pixel: the bilinear
        neighbours); NaN
        where the trace spans more than 2 x 2 blocks or a block holds nodata only."""
        tb = self.__dict__.get("_tiles")
        if tb is None:
            tb = self.__dict__["_tiles"] = _tile_min_max(self.values, tile)
        zmin_t, zmax_t, t_ = tb
        ny_t, nx_t = zmin_t.shape
        inv = 1.0 / t_
        if len(px) == 3:  # a trace's ends and middle: the middle lies between the ends
            px, py = px[::2], py[::2]
        # tile indices, clamped to the grid (fmax: NaN -> 0, truncation = floor there)
        xa = np.minimum(np.fmax((np.min(px, axis=0) - 1.0) * inv, 0.0), nx_t - 1).astype(np.intp)
        xb = np.minimum(np.fmax((np.max(px, axis=0) + 1.0) * inv, 0.0), nx_t - 1).astype(np.intp)
        ya = np.minimum(np.fmax((np.min(py, axis=0) - 1.0) * inv, 0.0), ny_t - 1).astype(np.intp)
        yb = np.minimum(np.fmax((np.max(py, axis=0) + 1.0) * inv, 0.0), ny_t - 1).astype(np.intp)
        small = (xb - xa <= 1) & (yb - ya <= 1)
        small &= np.isfinite(px[0]) & np.isfinite(py[0])
        ka = ya * nx_t
        kb = yb * nx_t
        zmin_f, zmax_f = zmin_t.ravel(), zmax_t.ravel()
        with np.errstate(invalid="ignore"):
            lo = np.fmin(
                np.fmin(zmin_f.take(ka + xa), zmin_f.take(ka + xb)),
                np.fmin(zmin_f.take(kb + xa), zmin_f.take(kb + xb)),
            )
            hi = np.fmax(
                np.fmax(zmax_f.take(ka + xa), zmax_f.take(ka + xb)),
                np.fmax(zmax_f.take(kb + xa), zmax_f.take(kb + xb)),
            )
        lo[~small] = np.nan
        hi[~small] = np.nan
        return lo, hi

    def height_range(self) -> Tuple[float, float]:
        """(min, max) of the valid heights of the grid."""
        if self._range is None:
            ok = np.isfinite(self.values)
            if not ok.any():
                raise InputError("DEM has no valid height (all nodata)", path=self.name)
            v = self.values[ok]
            self._range = (float(v.min()), float(v.max()))
        return self._range


def _tile_min_max(values, tile):
    """Per-block min/max of ``tile`` x ``tile`` blocks (NaN ignored; NaN for an
    all-nodata block)."""
    ny, nx = values.shape
    nty, ntx = -(-ny // tile), -(-nx // tile)
    big = np.full((nty * tile, ntx * tile), np.nan)
    big[:ny, :nx] = values
    blocks = big.reshape(nty, tile, ntx, tile)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN blocks: NaN
        return np.nanmin(blocks, axis=(1, 3)), np.nanmax(blocks, axis=(1, 3)), tile


def grid_sampler(values: Any, geotransform: Any, crs_wkt: Optional[str] = None) -> DemGrid:
    """A vectorized bilinear height sampler ``f(lon_deg, lat_deg) -> (h, inside)`` of a
    DEM grid held in memory (a :class:`DemGrid`; see there for the conventions).

    Examples
    --------
    >>> import numpy as np
    >>> z = np.array([[0.0, 10.0], [20.0, 30.0]])
    >>> f = grid_sampler(z, (10.0, 1.0, 0.0, 5.0, 0.0, -1.0))   # lon 10..12, lat 3..5
    >>> h, inside = f(np.array([11.0, 10.75, 13.0]), np.array([4.0, 4.25, 4.0]))
    >>> h[:2].tolist(), inside.tolist()
    ([15.0, 7.5], [True, True, False])
    """
    return DemGrid(values, geotransform, crs_wkt)


# -- reading a window of a DEM file -----------------------------------------------------


def _vertical_shift(crs, geoid, path):
    """A function ``(lon, lat) -> N`` (geoid undulation, m) for a DEM in ``crs`` (a
    pyproj CRS, possibly compound) or with ``geoid`` named; None for ellipsoidal
    heights."""
    # pyproj: the vertical grids and CRS database
    from pyproj import CRS
    from pyproj.crs import CompoundCRS
    from pyproj.transformer import Transformer, TransformerGroup

    if geoid is not None and os.path.isfile(str(geoid)):
        grid = os.path.abspath(str(geoid))
        pipe = (
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            f"+step +proj=vgridshift +grids={grid} +multiplier=1 "
            "+step +proj=unitconvert +xy_in=rad +xy_out=deg"
        )
        try:
            tr = Transformer.from_pipeline(pipe)
        except Exception as exc:  # pyproj raises ProjError (a RuntimeError) or others
            raise InputError(
                f"cannot use the geoid grid: {str(exc).splitlines()[0]}", path=grid
            ) from None

        def shift_file(lon, lat):
            _, _, z = tr.transform(lon, lat, np.zeros_like(lon))
            return np.asarray(z, float)

        return shift_file
    if geoid is not None:
        vname = GEOIDS.get(str(geoid).lower(), str(geoid))
        try:
            vert = CRS.from_user_input(vname)
        except Exception:  # pyproj's CRSError
            raise InputError(
                f"unknown geoid {geoid!r} (expected egm96, egm2008, a vertical CRS such "
                "as EPSG:5773, or a geoid grid file)",
                path=path,
            ) from None
        if not vert.is_vertical:
            raise InputError(f"{geoid!r} is not a vertical CRS", path=path)
        horiz = crs.sub_crs_list[0] if crs.is_compound else crs
        crs = CompoundCRS(f"{horiz.name} + {vert.name}", [horiz, vert])
    if not crs.is_compound:
        return None
    horiz, vert = crs.sub_crs_list[0], crs.sub_crs_list[1]
    if vert.is_geographic:  # a 3-D geographic part: ellipsoidal already
        return None
    geog = horiz.geodetic_crs
    src = CompoundCRS(f"{geog.name} + {vert.name}", [geog, vert])
    dst = geog.to_3d()
    group = TransformerGroup(src, dst, always_xy=True)
    if not group.best_available or not group.transformers:
        missing = sorted(
            {
                g.short_name or g.full_name or g.package_name
                for op in group.unavailable_operations
                for g in op.grids
                if not g.available
            }
        )
        raise InputError(
            f"heights refer to {vert.name}, and the vertical grid "
            f"{' or '.join(missing) or '(unknown)'} that converts them to heights above "
            "the ellipsoid is not installed (install it in PROJ's data directory, e.g. "
            "with projsync, or pass the grid file as the geoid)",
            path=path,
        )
    tr = group.transformers[0]
    to_geog = Transformer.from_crs(horiz, geog, always_xy=True) if horiz != geog else None

    def shift(x, y):
        lon, lat = (x, y) if to_geog is None else to_geog.transform(x, y)
        _, _, z = tr.transform(lon, lat, np.zeros_like(np.asarray(lon, float)))
        z = np.asarray(z, float)
        if not np.isfinite(z).all():
            raise InputError(
                f"the vertical grid of {vert.name} does not cover the DEM window", path=path
            )
        return z

    shift.takes_grid_xy = True  # type: ignore[attr-defined]
    return shift


def ground_only(z: Any) -> np.ndarray:
    """DEM values outside the ground heights of :mod:`pbsensor._limits` (an unflagged
    nodata such as 3.4e38 or -32768) become NaN: no height there."""
    z = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where((z >= H_MIN_M) & (z <= H_MAX_M), z, np.nan)


def crs_of_dem(ds: Any, dem: Any, dem_crs: Any = None) -> str:
    """The CRS (WKT) of the open DEM ``ds``: its own, or ``dem_crs`` for a DEM that has
    none.  A DEM without CRS and no ``dem_crs`` is refused, never guessed as lon/lat;
    a ``dem_crs`` that contradicts the DEM's own CRS is refused too."""
    given = None
    if dem_crs is not None:
        # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        try:
            given = CRS.from_user_input(str(dem_crs))
        except CRSError:
            raise InputError(
                f"unknown CRS {str(dem_crs)[:60]!r} given for the DEM", path=dem, field="crs"
            ) from None
    if ds.crs is None:
        if given is None:  # never guessed as lon/lat
            raise InputError(
                "DEM has no CRS (give its CRS, or assign one, e.g. gdal_edit.py -a_srs)",
                path=dem,
            )
        return given.to_wkt()
    own = ds.crs.to_wkt()
    if given is not None:
        from pyproj import CRS  # pyproj: as above, only CRS work needs it

        if not CRS.from_user_input(own).equals(given, ignore_axis_order=True):
            raise InputError(
                f"DEM has its own CRS ({CRS.from_user_input(own).name}), not the one given "
                f"({given.name}); a CRS is given only for a DEM without one",
                path=dem,
                field="crs",
            )
    return own


def read_dem(
    path: Any,
    bounds_lonlat: Optional[Tuple[float, float, float, float]] = None,
    *,
    margin_px: int = 2,
    geoid: Any = None,
    dem_crs: Any = None,
) -> DemGrid:
    """Read a DEM raster (band 1) as a :class:`DemGrid`, only the window around
    ``bounds_lonlat = (lon_min, lat_min, lon_max, lat_max)`` (widened by ``margin_px``
    pixels) when given, with heights converted to heights above the ellipsoid when the
    file's CRS (or ``geoid``) says they refer to a geoid.  ``dem_crs`` is the DEM's CRS
    when the file has none (a DEM without CRS is never guessed as lon/lat).

    Raises
    ------
    InputError
        Unreadable file, no CRS, window off the DEM, missing vertical grid.
    """
    # rasterio (optional extra [gis], only raster files need it) and pyproj (CRS)
    import rasterio
    from pyproj import CRS, Transformer
    from rasterio.errors import RasterioIOError
    from rasterio.windows import Window
    from rasterio.windows import transform as window_transform

    try:
        ds = rasterio.open(str(path))
    except (RasterioIOError, OSError) as exc:
        raise InputError(f"cannot open DEM: {str(exc).splitlines()[0]}", path=path) from None
    with ds:
        crs = CRS.from_user_input(crs_of_dem(ds, path, dem_crs))
        horiz = crs.sub_crs_list[0] if crs.is_compound else crs
        tr = ds.transform
        if bounds_lonlat is None:
            win = Window(0, 0, ds.width, ds.height)
        else:
            lo0, la0, lo1, la1 = (float(v) for v in bounds_lonlat)
            t = np.linspace(0.0, 1.0, 33)
            bx = np.r_[
                lo0 + (lo1 - lo0) * t, np.full(33, lo1), lo1 - (lo1 - lo0) * t, np.full(33, lo0)
            ]
            by = np.r_[
                np.full(33, la0), la0 + (la1 - la0) * t, np.full(33, la1), la1 - (la1 - la0) * t
            ]
            if horiz.is_geographic:
                ref = tr.c + tr.a * ds.width / 2 + tr.b * ds.height / 2
                x, y = ref + wrap_lon_deg(bx - ref), by
            else:
                x, y = Transformer.from_crs("EPSG:4326", horiz, always_xy=True).transform(bx, by)
                x, y = np.asarray(x), np.asarray(y)
            inv = ~tr  # written out: affine's `*` on tuples is deprecated in affine 3
            cols = inv.a * x + inv.b * y + inv.c
            rows = inv.d * x + inv.e * y + inv.f
            c0 = int(math.floor(np.min(cols))) - margin_px
            c1 = int(math.ceil(np.max(cols))) + margin_px
            r0 = int(math.floor(np.min(rows))) - margin_px
            r1 = int(math.ceil(np.max(rows))) + margin_px
            c0, r0 = max(c0, 0), max(r0, 0)
            c1, r1 = min(c1, ds.width), min(r1, ds.height)
            if c1 <= c0 or r1 <= r0:
                raise InputError(
                    "DEM does not cover the points (they span lon "
                    f"{lo0:.6f} .. {lo1:.6f}, lat {la0:.6f} .. {la1:.6f})",
                    path=path,
                )
            win = Window(c0, r0, c1 - c0, r1 - r0)
        band = ds.read(1, window=win, masked=True)
        wt = window_transform(win, tr)
    values = ground_only(np.ma.filled(band.astype(float), np.nan))
    gt = (wt.c, wt.a, wt.b, wt.f, wt.d, wt.e)
    shift = _vertical_shift(crs, geoid, path)
    if shift is not None:
        ny, nx = values.shape
        jj, ii = np.meshgrid(np.arange(nx) + 0.5, np.arange(ny) + 0.5)
        x = gt[0] + gt[1] * jj + gt[2] * ii
        y = gt[3] + gt[4] * jj + gt[5] * ii
        if getattr(shift, "takes_grid_xy", False):
            n_ = shift(x, y)
        else:
            if not horiz.is_geographic:
                x, y = Transformer.from_crs(horiz, "EPSG:4326", always_xy=True).transform(x, y)
            n_ = shift(np.asarray(x), np.asarray(y))
        values = values + n_
    return DemGrid(values, gt, horiz.to_wkt(), name=path)


# -- the intersection -------------------------------------------------------------------

Sampler = Callable[[Any, Any], Tuple[np.ndarray, np.ndarray]]
DemLike = Union[str, "os.PathLike[str]", DemGrid, Sampler]


def _localize3(model, r, c, h):
    lon, lat, st = model.localize(r, c, h, return_status=True)
    return np.asarray(lon, float), np.asarray(lat, float), np.asarray(st)


def _warm_localize(model, r, c, h, lon0, lat0):
    """``_localize3`` started from a nearby solution ``(lon0, lat0)``: for a model whose
    ``project`` is a closed form (``closed_form_project``, an RPC), Newton steps on
    ``project`` are much cheaper than its ``localize`` from scratch.  The Jacobian
    (by differences) is taken at the start and kept (the chord method, linear
    convergence at the rate of its change: fast for a smooth model); points that do
    not reach 1e-8 px go to ``localize``."""
    if not getattr(model, "closed_form_project", False):
        return _localize3(model, r, c, h)
    n = r.size
    lon = np.array(lon0, float)
    lat = np.array(lat0, float)
    d = 1e-7  # deg (~1 cm): derivatives of a smooth rational function
    rows, cols, st = model.project(
        np.concatenate([lon, lon + d, lon]),
        np.concatenate([lat, lat, lat + d]),
        np.concatenate([h, h, h]),
        return_status=True,
    )
    r0, c0, s0 = rows[:n], cols[:n], st[:n]
    a, b = (rows[n : 2 * n] - r0) / d, (rows[2 * n :] - r0) / d
    e, f = (cols[n : 2 * n] - c0) / d, (cols[2 * n :] - c0) / d
    with np.errstate(divide="ignore", invalid="ignore"):
        det = a * f - b * e
    idx = np.arange(n)
    done = np.zeros(n, dtype=bool)
    for _ in range(_WARM_ITER):
        er, ec = r0 - r[idx], c0 - c[idx]
        ok = (np.hypot(er, ec) <= 1e-8) & (s0 == 0)
        done[idx[ok]] = True
        keep = ~ok & np.isfinite(er) & np.isfinite(ec)
        idx, er, ec = idx[keep], er[keep], ec[keep]
        if idx.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            lon[idx] -= (f[idx] * er - b[idx] * ec) / det[idx]
            lat[idx] -= (-e[idx] * er + a[idx] * ec) / det[idx]
        r0, c0, s0 = model.project(lon[idx], lat[idx], h[idx], return_status=True)
    st = np.zeros(n, dtype=np.int8)
    rest = np.flatnonzero(~done)
    if rest.size:
        lo_, la_, st_ = _localize3(model, r[rest], c[rest], h[rest])
        lon[rest], lat[rest], st[rest] = lo_, la_, st_
    return wrap_lon_deg(lon), lat, st


def _has_rays(model):
    """Whether the model's lines of sight are straight rays, ``ray(row, col)`` ->
    ``S, u`` on an Earth with ``intersect``: one ray per point is then met at the
    three heights of the search by the Earth alone (not three localizations).  A
    model whose ray takes a height (a vendor product's refraction bends its line of
    sight) is localized at the three heights instead."""
    ray = getattr(model, "ray", None)
    earth = getattr(model, "earth", None)
    if not (
        callable(ray)
        and callable(getattr(earth, "intersect", None))
        and callable(getattr(earth, "surface_lonlat_deg", None))
    ):
        return False
    try:
        return "h" not in inspect.signature(ray).parameters
    except (TypeError, ValueError):
        return False


def _on_ray(model, r, c, hs):
    """lon, lat, status (3, n) of the points of each image point's ray at the heights
    ``hs`` (only the search uses them; the result is the model's own ``localize``)."""
    n = r.size
    lon3 = np.empty((3, n))
    lat3 = np.empty((3, n))
    st3 = np.zeros((3, n), dtype=np.int8)
    earth = model.earth
    for lo in range(0, n, _CHUNK):
        sl = slice(lo, min(n, lo + _CHUNK))
        S, u = model.ray(r[sl], c[sl])
        S = np.ascontiguousarray(np.asarray(S, float).T)
        u = np.ascontiguousarray(np.asarray(u, float).T)
        m = S.shape[1]
        Xm, st3[1, sl] = earth.intersect(S, u, np.full(m, hs[1]))
        lon3[1, sl], lat3[1, sl] = earth.surface_lonlat_deg(Xm, hs[1])
        for k in (0, 2):
            X, st3[k, sl] = earth.intersect(S, u, np.full(m, hs[k]))
            if isinstance(earth, SphericalEarth):
                lon3[k, sl], lat3[k, sl] = _near_lonlat(Xm, lon3[1, sl], lat3[1, sl], X)
            else:
                lon3[k, sl], lat3[k, sl] = earth.surface_lonlat_deg(X, hs[k])
    fin = np.isfinite(lon3) & np.isfinite(lat3)
    st3[~fin & (st3 == 0)] = Status.MISSED_EARTH
    return lon3, lat3, st3


def _near_lonlat(Xm, lon_m, lat_m, X):
    """Geocentric lon/lat (degrees) of points X near points Xm whose lon/lat are known
    (a few km apart on a ray): the angles between them by their tangents, arctan as
    its series (|t| <= 1e-2: exact to 1e-16 rad), no trigonometric call."""
    rm = np.sqrt(Xm[0] * Xm[0] + Xm[1] * Xm[1])
    r = np.sqrt(X[0] * X[0] + X[1] * X[1])
    out = []
    for num, den, base in (
        (Xm[0] * X[1] - Xm[1] * X[0], Xm[0] * X[0] + Xm[1] * X[1], lon_m),
        (X[2] * rm - Xm[2] * r, r * rm + X[2] * Xm[2], lat_m),
    ):
        t = num / den
        t2 = t * t
        d = t * (1.0 - t2 * (1.0 / 3.0 - t2 * (0.2 - t2 / 7.0)))
        far = ~(np.abs(t) <= 1e-2)
        if far.any():
            d[far] = np.arctan2(num[far], den[far])
        out.append(base + np.degrees(d))
    return out[0], out[1]


def _grid_guess(model, r, c, h, k=33):
    """lon/lat of the points at height h, bilinear between exact localizations on a
    k x k grid over their image box (a start for ``_warm_localize``); None when a node
    fails."""
    ra, rb, ca, cb = float(r.min()), float(r.max()), float(c.min()), float(c.max())
    gr = np.linspace(ra, rb if rb > ra else ra + 1.0, k)
    gc = np.linspace(ca, cb if cb > ca else ca + 1.0, k)
    R, C = np.meshgrid(gr, gc, indexing="ij")
    lon, lat, st = _localize3(model, R.ravel(), C.ravel(), np.full(R.size, h))
    if st.any():
        return None
    lon = lon.reshape(k, k)
    lon = lon[0, 0] + wrap_lon_deg(lon - lon[0, 0])
    lat = lat.reshape(k, k)
    fr = np.clip((r - gr[0]) / (gr[1] - gr[0]), 0, k - 1)
    fc = np.clip((c - gc[0]) / (gc[1] - gc[0]), 0, k - 1)
    i = np.minimum(fr.astype(np.intp), k - 2)
    j = np.minimum(fc.astype(np.intp), k - 2)
    u, v = fr - i, fc - j
    out = []
    for g in (lon, lat):
        top = g[i, j] + v * (g[i, j + 1] - g[i, j])
        bot = g[i + 1, j] + v * (g[i + 1, j + 1] - g[i + 1, j])
        out.append(top + u * (bot - top))
    return out[0], out[1]


def _points_bounds(model, r, c, heights):
    """lon/lat box of the ground the points can reach between ``heights``: the points
    themselves when few, else the border of their image box (the ground of an image
    rectangle is bounded by the ground of its border)."""
    if r.size > 4 * 256:
        r0, r1, c0, c1 = r.min(), r.max(), c.min(), c.max()
        t = np.linspace(0.0, 1.0, 256)
        rr = np.r_[r0 + (r1 - r0) * t, np.full(256, r1), r1 - (r1 - r0) * t, np.full(256, r0)]
        cc = np.r_[np.full(256, c0), c0 + (c1 - c0) * t, np.full(256, c1), c1 - (c1 - c0) * t]
    else:
        rr, cc = r, c
    lons, lats = [], []
    for h in heights:
        lon, lat, st = _localize3(model, rr, cc, np.full(rr.shape, float(h)))
        ok = st == 0
        lons.append(lon[ok])
        lats.append(lat[ok])
    lon = np.concatenate(lons)
    lat = np.concatenate(lats)
    if lon.size == 0:
        return None
    ref = float(lon[0])
    ulon = ref + wrap_lon_deg(lon - ref)
    return float(ulon.min()), float(lat.min()), float(ulon.max()), float(lat.max())


class _PlainSampler:
    """A sampler callable seen as a grid of step ``step_deg`` for the march."""

    def __init__(self, fn, step_deg):
        self.fn = fn
        self.step = float(step_deg)

    def pixel(self, lon, lat):
        return np.asarray(lon, float) / self.step, np.asarray(lat, float) / self.step

    def sample_pixel(self, fx, fy):
        h, inside = self.fn(fx * self.step, fy * self.step)
        h = np.asarray(h, float)
        ok = np.asarray(inside, bool) & np.isfinite(h)
        return np.where(ok, h, np.nan), ok

    def __call__(self, lon, lat):
        h, inside = self.fn(lon, lat)
        h = np.asarray(h, float)
        ok = np.asarray(inside, bool) & np.isfinite(h)
        return np.where(ok, h, np.nan), ok


def localize_dem_option(
    model: Any,
    row: Any,
    col: Any,
    h: Any,
    dem: Any,
    *,
    geoid: Any = None,
    return_status: bool = False,
    errcheck: bool = False,
    workers: Optional[int] = None,
) -> tuple:
    """What an image model's ``localize(row, col, dem=...)`` runs: a height ``h`` may not
    be given with the DEM; then :func:`localize_on_dem`."""
    if np.any(np.asarray(h) != 0.0):
        raise ValueError("give a height h or a DEM, not both")
    return localize_on_dem(
        model,
        row,
        col,
        dem,
        geoid=geoid,
        return_status=return_status,
        errcheck=errcheck,
        workers=workers,
    )


def localize_on_dem(
    model: Any,
    row: Any,
    col: Any,
    dem: DemLike,
    *,
    geoid: Any = None,
    h_range: Optional[Tuple[float, float]] = None,
    tol_m: float = 1e-3,
    step_px: float = 0.5,
    step_deg: float = 1e-4,
    return_status: bool = False,
    errcheck: bool = False,
    workers: Optional[int] = None,
) -> tuple:
    """Localize image points on a DEM: ``(row, col) -> (lon_deg, lat_deg, h)``.

    The first intersection of each line of sight with the terrain, for any model
    with ``localize(row, col, h, return_status=True)`` (see the module's docstring for
    the method).

    Parameters
    ----------
    model : image model
        PushbroomModel, RPC, or anything with the same ``localize``.
    row, col : array_like
        Image coordinates (broadcast).
    dem : path, DemGrid or callable
        A DEM raster (only the window the points need is read), a grid in memory, or
        a vectorized sampler ``f(lon_deg, lat_deg) -> (h, inside)``.  Heights above
        the ellipsoid (the model's Earth).
    geoid : str or path, optional
        The DEM's heights refer to this geoid (``"egm96"``, ``"egm2008"``, a vertical
        CRS such as ``"EPSG:5773"``, or a geoid grid file giving N in metres); by
        default the file's vertical CRS, if any, says so.
    h_range : (float, float), optional
        Heights bracketing the terrain; default the DEM's range over the window
        (for a sampler callable: -500 .. 9000 m).
    tol_m : float
        Stop when ``|h - z(lon, lat)| <= tol_m``.
    step_px : float
        Largest march step, in DEM pixels along the ray's trace on the grid.
    step_deg : float
        The "pixel" of a sampler callable (degrees) for the march.
    return_status, errcheck : bool
        As for ``localize``: also return the int8 :class:`Status` codes
        (``NO_DEM_DATA``, ``NO_INTERSECTION``, the model's own); raise on failure.
    workers : int, optional
        Threads: the points are searched in chunks of 65536 on a thread pool
        (default ``PBSENSOR_NUM_THREADS`` or the cores available; a sampler callable
        is always called from one thread).  The result does not depend on it.

    Returns
    -------
    lon_deg, lat_deg, h : float or ndarray
        NaN where the point failed (status says why).

    Examples
    --------
    >>> import numpy as np, pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> lon, lat = m.localize(17856.5, 15000.0, 0.0)
    >>> dem = DemGrid(np.full((50, 50), 321.0), (lon - 0.05, 0.002, 0, lat + 0.05, 0, -0.002))
    >>> lon2, lat2, h = localize_on_dem(m, 17856.5, 15000.0, dem)
    >>> round(h, 6), bool(np.allclose(m.localize(17856.5, 15000.0, 321.0), (lon2, lat2)))
    (321.0, True)
    """
    (r, c), shape, scalar = flatten(row, col)
    n = r.size
    lon = np.full(n, np.nan)
    lat = np.full(n, np.nan)
    hout = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int8)
    good = np.isfinite(r) & np.isfinite(c)
    status[~good] = Status.INVALID_INPUT
    idx = np.flatnonzero(good)
    if idx.size:
        ri, ci = r[idx], c[idx]
        grid, lo_h, hi_h = _dem_for(model, ri, ci, dem, geoid, h_range, step_deg)
        m = idx.size
        res: Tuple[np.ndarray, ...] = (
            np.empty(m),
            np.empty(m),
            np.empty(m),
            np.empty(m, dtype=np.int8),
        )

        def kernel(sl, _buffers):
            out = _intersect(model, ri[sl], ci[sl], grid, lo_h, hi_h, tol_m, step_px)
            for dst, val in zip(res, out):
                dst[sl] = val

        # a user's sampler may not be thread-safe: it is called from this thread only
        nw = 1 if isinstance(grid, _PlainSampler) else workers
        # the first chunk alone builds the grid's and the model's cached tables
        run_chunks(kernel, m, _DEM_CHUNK, workers=nw, first_alone=True)
        lon[idx], lat[idx], hout[idx], status[idx] = res
    return finish(
        (lon, lat, hout), status, shape, scalar, return_status, errcheck, "localize on DEM"
    )


def _dem_for(model, r, c, dem, geoid, h_range, step_deg):
    """(grid, h_low, h_high) for the points."""
    if isinstance(dem, (str, os.PathLike)):
        heights = SEARCH_RANGE if h_range is None else h_range
        bounds = _points_bounds(model, r, c, heights)
        if bounds is None:
            raise InputError(
                "no point can be localized at the DEM search heights "
                f"{heights[0]:g} .. {heights[1]:g} m",
                path=dem,
            )
        grid = read_dem(dem, bounds, geoid=geoid)
    elif isinstance(dem, DemGrid):
        if geoid is not None:
            raise InputError("a geoid applies to a DEM file, not a grid in memory (convert it)")
        grid = dem
    elif callable(dem):
        if geoid is not None:
            raise InputError("a geoid applies to a DEM file, not a sampler (convert it)")
        plain = _PlainSampler(dem, step_deg)
        lo, hi = SEARCH_RANGE if h_range is None else h_range
        return plain, float(lo), float(hi)
    else:
        raise InputError(f"dem must be a raster path, a DemGrid or a sampler, got {dem!r}")
    if h_range is None:
        lo, hi = grid.height_range()
    else:
        lo, hi = (float(v) for v in h_range)
    return grid, lo, hi


def _intersect(model, r, c, grid, lo_h, hi_h, tol_m, step_px, walk=True):
    n = r.size
    lon = np.full(n, np.nan)
    lat = np.full(n, np.nan)
    hres = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int8)
    # a little above and below the terrain, so the ends are strictly off it
    pad = max(1.0, 1e-3 * (hi_h - lo_h))
    h_top, h_bot = hi_h + pad, lo_h - pad
    span = h_top - h_bot
    hs = (h_top, 0.5 * (h_top + h_bot), h_bot)
    if getattr(model, "closed_form_project", False):
        # the middle from scratch, the ends from it (cheap Newton steps on project)
        guess = _grid_guess(model, r, c, hs[1]) if n > 4096 else None
        if guess is None:
            lm, pm, sm = _localize3(model, r, c, np.full(n, hs[1]))
        else:
            lm, pm, sm = _warm_localize(model, r, c, np.full(n, hs[1]), *guess)
        lt, pt, st_t = _warm_localize(model, r, c, np.full(n, hs[0]), lm, pm)
        lb, pb, sb = _warm_localize(model, r, c, np.full(n, hs[2]), lm, pm)
        lon3, lat3, st3 = np.stack([lt, lm, lb]), np.stack([pt, pm, pb]), np.stack([st_t, sm, sb])
    elif _has_rays(model):
        lon3, lat3, st3 = _on_ray(model, r, c, hs)
    else:
        rr = np.concatenate([r, r, r])
        cc = np.concatenate([c, c, c])
        L = _localize3(model, rr, cc, np.repeat(np.array(hs), n))
        lon3 = L[0].reshape(3, n)
        lat3 = L[1].reshape(3, n)
        st3 = L[2].reshape(3, n)
    bad = (st3 != 0).any(axis=0)
    first_bad = np.where(st3[0] != 0, st3[0], np.where(st3[1] != 0, st3[1], st3[2]))
    status[bad] = first_bad[bad]
    px3, py3 = grid.pixel(lon3, lat3)
    px3 = np.asarray(px3, float)
    py3 = np.asarray(py3, float)
    h_est = np.full(n, np.nan)
    dfdh = np.ones(n)
    h_lo_b = np.full(n, np.nan)
    h_hi_b = np.full(n, np.nan)
    hit = np.zeros(n, dtype=bool)
    for lo in range(0, n, _CHUNK):
        sl = slice(lo, min(n, lo + _CHUNK))
        if walk and isinstance(grid, DemGrid):
            st_c, act_c, *vals = _walk(grid, px3[:, sl], py3[:, sl], bad[sl], h_top, span)
        else:
            st_c, act_c, *vals = _bracket(
                grid, px3[:, sl], py3[:, sl], bad[sl], h_top, span, tol_m, step_px
            )
        st_c[bad[sl]] = status[sl][bad[sl]]
        status[sl] = st_c
        k = act_c + lo
        hit[k] = True
        h_est[k], dfdh[k], h_lo_b[k], h_hi_b[k] = vals
    act = np.flatnonzero(hit)
    h_est, dfdh, h_lo_b, h_hi_b = h_est[act], dfdh[act], h_lo_b[act], h_hi_b[act]

    # -- exact: secant steps on the model itself ---------------------------------------
    if act.size:
        cur = np.arange(act.size)
        h_cur = h_est
        lon_f = np.full(act.size, np.nan)
        lat_f = np.full(act.size, np.nan)
        st_f = np.zeros(act.size, dtype=np.int8)
        h_prev = np.full(act.size, np.nan)
        f_prev = np.full(act.size, np.nan)
        lo_k = np.full(act.size, -np.inf)
        hi_k = np.full(act.size, np.inf)
        # the ray's quadratic in t: a starting point for a model with a cheap project
        if getattr(model, "closed_form_project", False):
            l0, l1, l2 = (wrap_lon_deg(v[act] - lon3[1, act]) for v in lon3)
            p0, p1, p2 = lat3[0, act], lat3[1, act], lat3[2, act]
        closed = getattr(model, "closed_form_project", False)
        for it in range(_EXACT_ITER):
            k = act[cur]
            if closed:
                t = (h_top - h_cur[cur]) / span
                # Lagrange weights of t = 0, 1/2, 1
                w0, w1, w2 = 2 * (t - 0.5) * (t - 1), -4 * t * (t - 1), 2 * t * (t - 0.5)
                lon_g = lon3[1, k] + w0 * l0[cur] + w1 * l1[cur] + w2 * l2[cur]
                lat_g = w0 * p0[cur] + w1 * p1[cur] + w2 * p2[cur]
                lo_, la_, st_ = _warm_localize(model, r[k], c[k], h_cur[cur], lon_g, lat_g)
            else:
                lo_, la_, st_ = _localize3(model, r[k], c[k], h_cur[cur])
            z, ok = grid(lo_, la_)
            f = h_cur[cur] - z
            lon_f[cur], lat_f[cur] = lo_, la_
            fail = st_ != 0
            st_f[cur[fail]] = st_[fail]
            nod = ~fail & ~ok
            st_f[cur[nod]] = Status.NO_DEM_DATA
            done = ~fail & ok & (np.abs(f) <= tol_m)
            st_f[cur[done]] = 0
            go = ~fail & ok & ~done
            if it == _EXACT_ITER - 1:
                st_f[cur[go]] = Status.NOT_CONVERGED
                break
            gi = cur[go]
            fg, hg = f[go], h_cur[gi]
            if it:
                # secant: the slope between the last two exact evaluations (the
                # search's slope is that of its own cell, maybe not of this one)
                with np.errstate(divide="ignore", invalid="ignore"):
                    sl = (fg - f_prev[gi]) / (hg - h_prev[gi])
                dfdh[gi] = np.where(np.isfinite(sl) & (sl > 1e-3), sl, dfdh[gi])
            # the exact evaluations bracket the root: f > 0 above it, f < 0 below
            hi_k[gi] = np.where(fg > 0, np.minimum(hi_k[gi], hg), hi_k[gi])
            lo_k[gi] = np.where(fg < 0, np.maximum(lo_k[gi], hg), lo_k[gi])
            # a step that did not halve |f| (a ray nearly along the slope): bisect next
            slow = np.abs(fg) > 0.5 * np.abs(f_prev[gi])
            h_prev[gi], f_prev[gi] = hg, fg
            hn = hg - fg / dfdh[gi]
            # keep inside the search's bracket widened by the model's own departure
            # (wider at each step: an ill-conditioned ray, nearly along the slope,
            # may have its root a few cells away)
            w = (10.0 * np.abs(fg) + tol_m) * 4.0**it
            hn = np.clip(hn, h_lo_b[gi] - w, h_hi_b[gi] + w)
            lk, hk = lo_k[gi], hi_k[gi]
            out = (slow | ~((hn > lk) & (hn < hk))) & np.isfinite(lk) & np.isfinite(hk)
            if out.any():  # outside the known bracket: bisect it
                hn[out] = 0.5 * (lk[out] + hk[out])
            h_cur[gi] = hn
            cur = gi
            if cur.size == 0:
                break
        okf = st_f == 0
        lon[act] = np.where(okf, lon_f, np.nan)
        lat[act] = np.where(okf, lat_f, np.nan)
        hres[act] = np.where(okf, h_cur, np.nan)
        status[act] = st_f
    if walk and isinstance(grid, DemGrid):
        # the few rays the exact stage could not settle from the walk's estimate (a
        # ray grazing a ridge the model's exact line of sight passes a little
        # differently): searched again by the march on the quadratic ray
        again = np.flatnonzero(status == Status.NOT_CONVERGED)
        if again.size:
            out = _intersect(
                model, r[again], c[again], grid, lo_h, hi_h, tol_m, step_px, walk=False
            )
            lon[again], lat[again], hres[again], status[again] = out
    return lon, lat, hres, status


def _walk(grid, px3, py3, bad, h_top, span):
    """The first intersection of each ray with the bilinear DEM, cell by cell.

    The ray's trace on the grid (pixel coordinates quadratic in ``t = (h_top - h) /
    span``, through the points at t = 0, 1/2, 1) is taken between the heights the DEM
    tiles under it allow (``trace_height_bounds``) and walked, as its chord, through
    the DEM cells it crosses (a 2-D DDA).  In each cell the height above the bilinear
    surface is a quadratic in the ray parameter, solved exactly: the first cell where
    it reaches zero (at its far end, or dipping below between both ends: a ray
    grazing a ridge) holds the first hit, refined by one Newton step on the quadratic
    trace itself in that cell.  Returns the missed points' status, the hit points
    (indices), their height, df/dh and the cell's height bracket."""
    n = bad.size
    status = np.zeros(n, dtype=np.int8)
    ny, nx = grid.values.shape
    padded = grid._padded
    cells = grid._cells
    W = nx + 2
    zlo, zhi = grid.trace_height_bounds(px3, py3)
    pad = max(1e-3 * span, 0.5)
    # NaN (no bound): the whole range; fmax/fmin take the number over NaN
    t0 = np.clip((h_top - pad - np.fmin(zhi, h_top - pad)) / span, 0.0, 1.0)
    t1 = np.clip((h_top + pad - np.fmax(zlo, h_top - span + pad)) / span, 0.0, 1.0)
    np.maximum(t1, t0, out=t1)
    # the chord P(tau) = P0 + tau D, H(tau) = H0 + tau dH (tau in [0, 1]) of the
    # quadratic trace, in the padded pixel frame
    bq = []
    P = []
    for p in (px3, py3):
        b = 4 * p[1] - 3 * p[0] - p[2]
        q = 2 * (p[0] + p[2]) - 4 * p[1]
        p0 = p[0] + 1.0 + t0 * (b + t0 * q)
        d = p[0] + 1.0 + t1 * (b + t1 * q) - p0
        d[np.abs(d) < 1e-12] = 1e-12  # a vertical ray: a trace too short to matter
        bq.append((b, q))
        P.append((p0, d))
    (x0, dx), (y0, dy) = P
    H0 = h_top - span * t0
    dH = -span * (t1 - t0)
    ok = ~bad
    ok &= np.isfinite(x0) & np.isfinite(y0)
    xe, ye = x0 + dx, y0 + dy
    with np.errstate(invalid="ignore"):
        lo_x, hi_x = (
            np.nanmin([np.nanmin(x0), np.nanmin(xe)]),
            np.nanmax([np.nanmax(x0), np.nanmax(xe)]),
        )
        lo_y, hi_y = (
            np.nanmin([np.nanmin(y0), np.nanmin(ye)]),
            np.nanmax([np.nanmax(y0), np.nanmax(ye)]),
        )
    if lo_x >= 0.5 and hi_x <= nx + 0.5 and lo_y >= 0.5 and hi_y <= ny + 0.5:
        # every trace on the grid (the usual case)
        ta = np.zeros(n)
        tb = np.ones(n)
        seen_nodata = np.zeros(n, dtype=bool)
    else:
        # clipped to the grid's inside (outer pixel edges: padded 0.5 .. n + 0.5)
        ta = np.zeros(n)
        tb = np.ones(n)
        with np.errstate(invalid="ignore"):
            for p0, d, hi in ((x0, dx, nx + 0.5), (y0, dy, ny + 0.5)):
                ea = (0.5 - p0) / d
                eb = (hi - p0) / d
                np.maximum(ta, np.minimum(ea, eb), out=ta)
                np.minimum(tb, np.maximum(ea, eb), out=tb)
            seen_nodata = ok & ((ta > 0) | (tb < 1))
            ok &= ta <= tb
    if ok.all():
        act = np.arange(n)
        X0, Y0, DX, DY, ts, HH, DHH, TB = x0, y0, dx, dy, ta, H0, dH, tb
    else:
        act = np.flatnonzero(ok)
        X0, Y0, DX, DY, ts = x0[act], y0[act], dx[act], dy[act], ta[act]
        HH, DHH, TB = H0[act], dH[act], tb[act]
    # DDA state of the active points: rows of one array, compressed together
    sx = (DX > 0).astype(np.intp) * 2 - 1
    sy = (DY > 0).astype(np.intp) * 2 - 1
    j = np.minimum((X0 + ts * DX + 1e-9 * sx).astype(np.intp), nx)
    i = np.minimum((Y0 + ts * DY + 1e-9 * sy).astype(np.intp), ny)
    tmx = (j + (sx > 0) - X0) / DX
    tmy = (i + (sy > 0) - Y0) / DY
    F = np.stack([X0, Y0, DX, DY, HH, DHH, TB, tmx, tmy, 1 / np.abs(DX), 1 / np.abs(DY), ts])
    Istate = np.stack([act, sx, sy, j, i])
    # per hit point: the root's tau, the cell's tau range and indices
    r_tau = np.empty(n)
    r_ts = np.empty(n)
    r_te = np.empty(n)
    r_k = np.zeros(n, dtype=np.intp)
    r_j = np.zeros(n, dtype=np.intp)
    r_i = np.zeros(n, dtype=np.intp)
    hit = np.zeros(n, dtype=bool)
    live = None
    for _ in range(4 * (nx + ny) + 8):
        if F.shape[1] == 0:
            break
        X0, Y0, DX, DY, HH0, DH, te_end, tmx, tmy, tdx, tdy, ts = F
        act, sx, sy, j, i = Istate
        te = np.minimum(np.minimum(tmx, tmy), te_end)
        L = te - ts
        k = i * W + j
        if cells is not None:
            z00, A, B, C = np.ascontiguousarray(cells.take(k, axis=0, mode="clip").T, float)
        else:
            z00 = padded.take(k, mode="clip")
            A = padded.take(k + 1, mode="clip") - z00
            B = padded.take(k + W, mode="clip") - z00
            C = padded.take(k + W + 1, mode="clip") - z00 - A - B
        us = X0 + ts * DX - j
        vs = Y0 + ts * DY - i
        c0 = z00 + A * us + B * vs + C * us * vs
        c1 = A * DX + B * DY + C * (us * DY + vs * DX)
        c2 = C * DX * DY
        g0 = HH0 + ts * DH - c0
        g1 = DH - c1
        # g(s) = g0 + g1 s - c2 s^2, s in [0, L]: down to zero at L, or a dip below
        gL = g0 + L * (g1 - c2 * L)
        disc = g1 * g1 + 4.0 * c2 * g0
        found = gL <= 0
        dip = (c2 < 0) & (disc >= 0)
        if dip.any():
            found |= dip & (g1 < 0) & (g1 > 2.0 * c2 * L)
        if live is not None:
            found &= live
        nod = np.isnan(c0)
        if nod.any():
            seen_nodata[act[nod]] = True
        if found.any():
            f = np.flatnonzero(found)
            kf = act[f]
            g0f, g1f, c2f, Lf = g0[f], g1[f], c2[f], L[f]
            with np.errstate(divide="ignore", invalid="ignore"):
                sq = np.sqrt(np.maximum(disc[f], 0.0))
                q = -0.5 * (g1f + np.copysign(sq, g1f))
                r1 = -q / c2f
                r2 = g0f / q
                r1[~((r1 >= 0) & (r1 <= Lf))] = np.nan
                r2[~((r2 >= 0) & (r2 <= Lf))] = np.nan
                sr = np.fmin(r1, r2)
                lin = Lf * g0f / (g0f - gL[f])
            bad_r = ~np.isfinite(sr)
            if bad_r.any():
                sr[bad_r] = np.clip(np.nan_to_num(lin[bad_r]), 0, Lf[bad_r])
            tsf = ts[f]
            hit[kf] = True
            r_tau[kf] = tsf + sr
            r_ts[kf] = tsf
            r_te[kf] = te[f]
            r_k[kf] = k[f]
            r_j[kf] = j[f]
            r_i[kf] = i[f]
        stepx = tmx <= tmy
        sty = ~stepx
        j += sx * stepx
        i += sy * sty
        tmx += tdx * stepx
        tmy += tdy * sty
        F[11] = te
        go = te < te_end
        go &= ~found
        # inside the padded grid (a negative index wraps to a huge unsigned one)
        go &= j.view(np.uintp) <= nx
        go &= i.view(np.uintp) <= ny
        if live is not None:
            go &= live
        if np.count_nonzero(go) < 0.7 * go.size:
            g = np.flatnonzero(go)
            F = F.take(g, axis=1)
            Istate = Istate.take(g, axis=1)
            live = None
        else:  # most still walk: keep them all, the others idle
            live = go
    missed = ~bad & ~hit
    status[missed & seen_nodata] = Status.NO_DEM_DATA
    status[missed & ~seen_nodata] = Status.NO_INTERSECTION
    idx = np.flatnonzero(hit)
    # one Newton step on the quadratic trace itself (the chord is off it by up to a
    # few mm), in t, kept in the same cell
    (bx, qx), (by, qy) = bq
    t0f = t0[idx]
    w = t1[idx] - t0f
    t = t0f + r_tau[idx] * w
    bx, qx, by, qy = bx[idx], qx[idx], by[idx], qy[idx]
    uf = px3[0, idx] + 1.0 + t * (bx + t * qx) - r_j[idx]
    vf = py3[0, idx] + 1.0 + t * (by + t * qy) - r_i[idx]
    kk = r_k[idx]
    if cells is not None:
        z00, A, B, C = np.ascontiguousarray(cells.take(kk, axis=0).T, float)
    else:
        z00 = padded.take(kk)
        A = padded.take(kk + 1) - z00
        B = padded.take(kk + W) - z00
        C = padded.take(kk + W + 1) - z00 - A - B
    gt = (h_top - span * t) - (z00 + A * uf + B * vf + C * uf * vf)
    dg = -span - (A + C * vf) * (bx + 2 * qx * t) - (B + C * uf) * (by + 2 * qy * t)
    with np.errstate(divide="ignore", invalid="ignore"):
        tn = t - gt / dg
    ta_c = t0f + r_ts[idx] * w
    tb_c = t0f + r_te[idx] * w
    tn = np.where(np.isfinite(tn) & (tn >= ta_c) & (tn <= tb_c), tn, t)
    s = dg / -span
    dfdh = np.where(np.isfinite(s) & (s > 0), s, 1.0)
    return status, idx, h_top - span * tn, dfdh, h_top - span * tb_c, h_top - span * ta_c


def _bracket(grid, px3, py3, bad, h_top, span, tol_m, step_px):
    """March and Illinois on the quadratic ray for one chunk of points: the missed
    points' status, the hit points (indices), their height estimate, df/dh and the
    march bracket (heights)."""
    n = bad.size
    status = np.zeros(n, dtype=np.int8)
    # quadratic in t = (h_top - h) / span through t = 0, 1/2, 1
    ax, ay = px3[0], py3[0]
    bx = -3 * px3[0] + 4 * px3[1] - px3[2]
    by = -3 * py3[0] + 4 * py3[1] - py3[2]
    qx = 2 * px3[0] - 4 * px3[1] + 2 * px3[2]
    qy = 2 * py3[0] - 4 * py3[1] + 2 * py3[2]
    # pixels per unit t: the largest of |d/dt| at both ends
    speed = np.maximum.reduce([np.abs(bx), np.abs(by), np.abs(bx + 2 * qx), np.abs(by + 2 * qy)])
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(speed > 0, step_px / speed, 1.0)
    dt = np.clip(np.nan_to_num(dt, nan=1.0), 1e-7, 1.0)
    # the heights of the DEM tiles under each ray's trace narrow its search
    t0, t1 = np.zeros(n), np.ones(n)
    bounds = getattr(grid, "trace_height_bounds", None)
    if bounds is not None:
        zlo, zhi = bounds(px3, py3)
        pad = max(1e-3 * span, 0.5)
        with np.errstate(invalid="ignore"):
            t0 = np.clip(np.where(np.isfinite(zhi), (h_top - zhi - pad) / span, 0.0), 0.0, 1.0)
            t1 = np.clip(np.where(np.isfinite(zlo), (h_top - zlo + pad) / span, 1.0), 0.0, 1.0)
        t1 = np.maximum(t1, t0)

    def g_at(k, t):
        """f at parameter t for the points k: h(t) - z(ray(t)) (NaN: no DEM)."""
        z, _ = grid.sample_pixel(ax[k] + t * (bx[k] + t * qx[k]), ay[k] + t * (by[k] + t * qy[k]))
        return (h_top - span * t) - z

    # -- march down from the top: the first sign change brackets the first hit ----------
    act = np.flatnonzero(~bad)
    t_a = t0.copy()
    g_a = np.full(n, np.nan)
    t_b = t1.copy()
    g_b = np.full(n, np.nan)
    g_a[act] = g_at(act, t0[act])
    seen_nodata = np.zeros(n, dtype=bool)
    seen_nodata[act] = ~np.isfinite(g_a[act])
    hit = np.zeros(n, dtype=bool)
    k = 1
    block = np.arange(_MARCH_BLOCK)[:, None]
    while act.size:
        # _MARCH_BLOCK steps at once, the first sign change per point
        t = np.minimum(t0[act] + (k + block) * dt[act], t1[act])
        g = g_at(act, t)
        below = g <= 0
        any_hit = below.any(axis=0)
        first = np.where(any_hit, below.argmax(axis=0), _MARCH_BLOCK)
        before = block < first
        seen_nodata[act] |= (before & ~np.isfinite(g)).any(axis=0)
        j = np.flatnonzero(any_hit)
        hk = act[j]
        fh = first[j]
        hit[hk] = True
        t_b[hk] = t[fh, j]
        g_b[hk] = g[fh, j]
        inb = fh > 0  # the step before the hit, if in this block
        t_a[hk[inb]] = t[fh[inb] - 1, j[inb]]
        g_a[hk[inb]] = g[fh[inb] - 1, j[inb]]
        keep = ~any_hit & (t[-1] < t1[act])
        t_a[act[keep]] = t[-1, keep]
        g_a[act[keep]] = g[-1, keep]
        act = act[keep]
        k += _MARCH_BLOCK
    missed = ~bad & ~hit
    status[missed & seen_nodata] = Status.NO_DEM_DATA
    status[missed & ~seen_nodata] = Status.NO_INTERSECTION

    # -- Illinois on the quadratic ray, compressed to the open points -----------------
    act = np.flatnonzero(hit)
    m = act.size
    h_lo_b = h_top - span * t_b[act]
    h_hi_b = h_top - span * t_a[act]
    out_t = t_b[act].copy()
    out_s = np.ones(m)
    idx = np.arange(m)
    ta, tb = t_a[act], t_b[act]
    ga, gb = g_a[act], g_b[act]
    gat, gbt = ga.copy(), gb.copy()
    side = np.zeros(m, dtype=np.int8)
    co = np.stack([ax[act], bx[act], qx[act], ay[act], by[act], qy[act]])
    tol = 0.5 * tol_m  # the exact stage then meets tol_m at its first evaluation
    # first guess: the root of the parabola through both ends and the midpoint (f is
    # quadratic along the ray inside one DEM cell: then the guess is the root)
    tm = 0.5 * (ta + tb)
    zm, _ = grid.sample_pixel(co[0] + tm * (co[1] + tm * co[2]), co[3] + tm * (co[4] + tm * co[5]))
    gm = (h_top - span * tm) - zm
    guess = _first_root_of_parabola(ga, gm, gb)
    mid_below = gm <= 0
    ta, tb = np.where(mid_below, ta, tm), np.where(mid_below, tm, tb)
    # with u in the old bracket [0, 1]: the guess in the new half
    t_guess = t_a[act] + guess * (t_b[act] - t_a[act])
    ga, gb = np.where(mid_below, ga, gm), np.where(mid_below, gm, gb)
    gat, gbt = ga.copy(), gb.copy()
    for it in range(_ILLINOIS_ITER):
        if idx.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t_guess if it == 0 else (ta * gb - tb * ga) / (gb - ga)
        ok = np.isfinite(tn) & (tn >= ta) & (tn <= tb)
        if not ok.all():
            tn = np.where(ok, tn, 0.5 * (ta + tb))
        z, _ = grid.sample_pixel(
            co[0] + tn * (co[1] + tn * co[2]), co[3] + tn * (co[4] + tn * co[5])
        )
        gn = (h_top - span * tn) - z
        below = gn <= 0  # NaN (no DEM) counts as above the terrain
        above = ~below
        # Illinois: halve the value of an end kept twice in a row
        ga = np.where(below & (side == -1), 0.5 * ga, ga)
        gb = np.where(above & (side == 1), 0.5 * gb, gb)
        ta = np.where(below, ta, tn)
        ga = np.where(below, ga, gn)
        gat = np.where(below, gat, gn)
        tb = np.where(below, tn, tb)
        gb = np.where(below, gn, gb)
        gbt = np.where(below, gn, gbt)
        side = np.where(below, -1, 1).astype(np.int8)
        conv = (np.abs(gn) <= tol) | ((tb - ta) * span <= tol) | (it == _ILLINOIS_ITER - 1)
        if conv.sum() * 4 > conv.size or it == _ILLINOIS_ITER - 1 or conv.all():
            ci = idx[conv]
            out_t[ci] = tn[conv]
            with np.errstate(divide="ignore", invalid="ignore"):
                out_s[ci] = (gat[conv] - gbt[conv]) / ((tb[conv] - ta[conv]) * span)
            keep = ~conv
            idx, ta, tb, ga, gb, gat, gbt, side = (
                v[keep] for v in (idx, ta, tb, ga, gb, gat, gbt, side)
            )
            co = co[:, keep]
    dfdh = np.where(np.isfinite(out_s) & (out_s > 0), out_s, 1.0)
    h_est = h_top - span * out_t
    return status, act, h_est, dfdh, h_lo_b, h_hi_b


def _first_root_of_parabola(f0, fm, f1):
    """The smallest root in (0, 1) of the parabola through (0, f0), (1/2, fm), (1, f1)
    (f0 > 0 >= f1), NaN when there is none (the caller falls back to bisection)."""
    C = 2.0 * f0 - 4.0 * fm + 2.0 * f1
    B = f1 - f0 - C
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(B * B - 4.0 * C * f0)
        lin = -f0 / B
        # the two roots written without cancellation
        q = -0.5 * (B + np.copysign(disc, B))
        r1 = q / C
        r2 = f0 / q
    small = np.abs(C) <= 1e-12 * (np.abs(B) + np.abs(f0))
    lo = np.fmin(
        np.where((r1 > 0) & (r1 < 1), r1, np.nan), np.where((r2 > 0) & (r2 < 1), r2, np.nan)
    )
    return np.where(small, lin, lo)
