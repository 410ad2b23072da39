"""Geolocation arrays: a lon/lat tie-point grid of the image (Popescu's grid)
in GDAL's GEOLOCATION form, which ``gdalwarp -geoloc`` and QGIS read.

Nodes sit on pixel centres ``row = i * step``, ``col = j * step`` (the last node at or
beyond the last pixel, so every pixel is interpolated, never extrapolated).  In GDAL's
pixel space (origin at the top-left *corner*) node (i, j) is at (pixel, line) =
(0.5 + j * step, 0.5 + i * step), hence ``GEOREFERENCING_CONVENTION=TOP_LEFT_CORNER``
(GDAL's default, understood by every GDAL version), ``PIXEL_OFFSET = LINE_OFFSET = 0.5``
and ``PIXEL_STEP = LINE_STEP = step``.  (With ``PIXEL_CENTER`` GDAL 3.6 places node j at
``PIXEL_OFFSET + (j + 0.5) * step``, i.e. half a *step* off — checked by the tests.)
The interpolation error of the grid is measured against exact ``localize`` at the
centre of every grid cell, where bilinear interpolation is worst.

Longitudes are continuous: a scene across the antimeridian gets them in 0 .. 360°
(GDAL's geolocation transformer interpolates them as given; with a jump from +180 to
-180 inside a cell ``gdalwarp -geoloc`` cannot even compute the output bounds).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional
from xml.sax.saxutils import escape

import numpy as np

from .._limits import check_height, check_resource
from .._parallel import accepts_workers
from ..enums import Status
from ..errors import InputError, ProjectionError
from ..geodesy.lon import wrap_lon_deg
from ..io.atomic import atomic_path, check_writable
from ..sensor.terrain import localize_on_dem
from ._common import image_size, reference_height

__all__ = ["GeolocationGrid", "geolocation_grid", "write_geolocation", "lonlat_path"]


@dataclass(frozen=True)
class GeolocationGrid:
    """Lon/lat at the grid nodes and the grid's interpolation error.

    Attributes
    ----------
    lon_deg, lat_deg : ndarray, shape (n_i, n_j)
        Node coordinates (node (i, j) is image row ``i * step``, col ``j * step``);
        longitudes continuous (0 .. 360° for a grid across the antimeridian).
    step : int
    height_m : float
    n_rows, n_cols : int
        Image size.
    max_error_m, rms_error_m, max_error_px : float
        Bilinear interpolation error at cell centres vs exact ``localize`` (NaN when
        not computed).
    """

    lon_deg: np.ndarray
    lat_deg: np.ndarray
    step: int
    height_m: float
    n_rows: int
    n_cols: int
    max_error_m: float = float("nan")
    rms_error_m: float = float("nan")
    max_error_px: float = float("nan")

    def report(self) -> str:
        ni, nj = self.lon_deg.shape
        return "\n".join(
            [
                f"geolocation grid: {ni} x {nj} nodes, step {self.step} px, "
                + ("on the DEM" if math.isnan(self.height_m) else f"height {self.height_m:g} m")
                + f", image {self.n_rows} x {self.n_cols}",
                f"bilinear interpolation error at cell centres: max {self.max_error_m:.3e} m "
                f"({self.max_error_px:.3e} px), RMS {self.rms_error_m:.3e} m",
            ]
        )


def _nodes(n, step):
    k = int(math.ceil((n - 1) / step)) + 1 if n > 1 else 2
    return step * np.arange(k, dtype=float)


@accepts_workers
def geolocation_grid(
    source, *, step: int = 32, h: Optional[float] = None, check: bool = True, dem=None
) -> GeolocationGrid:
    """Lon/lat tie-point grid of a scene (or model, or RPC) at ``step`` pixels.

    Parameters
    ----------
    source : Scene, PushbroomModel or RPC
    step : int
        Node spacing in pixels (rows and columns).
    h : float, optional
        Height (m); default the scene's reference height / RPC HEIGHT_OFF.
    check : bool
        Measure the bilinear interpolation error at every cell centre.
    dem : path, DemGrid or sampler, optional
        Localize every node on this DEM instead of at a height (``height_m`` is then
        NaN); the error is measured against localization on the DEM.

    Examples
    --------
    >>> import pbsensor
    >>> g = geolocation_grid(pbsensor.load_scene("demo"), step=512)
    >>> g.lon_deg.shape, g.max_error_px < 0.01
    ((71, 60), True)
    """
    if int(step) != step or step < 1:
        raise InputError(f"step must be a positive integer, got {step!r}", field="step")
    step = int(step)
    model = getattr(source, "model", source)
    n_rows, n_cols = image_size(source)
    hh = reference_height(source) if h is None else float(h)
    check_height(hh, field="h")
    n_nodes = (math.ceil((n_rows - 1) / step) + 1) * (math.ceil((n_cols - 1) / step) + 1)
    # before any allocation (the interpolation check costs 2 more grids of cell centres)
    check_resource("grid nodes", n_nodes, field="step")
    rows, cols = _nodes(n_rows, step), _nodes(n_cols, step)
    if dem is not None:
        if h is not None:
            raise InputError("give a height or a DEM, not both", field="h")
        hh = float("nan")
        # any model (a vendor product model too): the generic intersection
        lon, lat, _h, st = localize_on_dem(
            model, rows[:, None], cols[None, :], dem, return_status=True
        )
    else:
        lon, lat, st = model.localize(rows[:, None], cols[None, :], hh, return_status=True)
    st = np.asarray(st)
    if st.any():
        bad = np.argwhere(st != 0)[0]
        raise ProjectionError(
            f"geolocation grid: {int((st != 0).sum())} nodes cannot be localized "
            f"(first: row {rows[bad[0]]:g}, col {cols[bad[1]]:g}: "
            f"{Status.describe(st[tuple(bad)])}); the grid reaches the next multiple of "
            "the step beyond the last row and column: a step dividing n_rows - 1 and "
            "n_cols - 1 keeps it inside"
        )
    lon = _continuous_longitudes(np.asarray(lon, dtype=float))
    lat = np.asarray(lat)
    err = (float("nan"),) * 3
    if check:
        err = _interpolation_error(model, rows, cols, lon, lat, hh, dem)
    return GeolocationGrid(lon, lat, step, hh, n_rows, n_cols, *err)


def _continuous_longitudes(lon):
    """Longitudes without a jump: a grid across the antimeridian is given in 0 .. 360°
    (e.g. 179.9 .. 180.2), so that GDAL's geolocation transformer and ``gdalwarp
    -geoloc`` interpolate across it instead of between +180 and -180.  Grids that do
    not cross it keep -180 .. 180."""
    w = wrap_lon_deg(lon)
    if w.size < 2:
        return w
    jumps = max(
        np.abs(np.diff(w, axis=0)).max(initial=0.0), np.abs(np.diff(w, axis=1)).max(initial=0.0)
    )
    if jumps <= 180.0:
        return w
    e = w % 360.0
    ej = max(
        np.abs(np.diff(e, axis=0)).max(initial=0.0), np.abs(np.diff(e, axis=1)).max(initial=0.0)
    )
    if ej > 180.0:
        raise ProjectionError(
            "geolocation grid: the longitudes jump both at ±180° and at "
            "0° (a scene around a pole?); no continuous grid exists"
        )
    return e


def _interpolation_error(model, rows, cols, lon, lat, h, dem=None):
    rc = 0.5 * (rows[1:] + rows[:-1])
    cc = 0.5 * (cols[1:] + cols[:-1])
    # bilinear at a cell centre = mean of its 4 nodes (longitudes unwrapped locally)
    ref = lon[:-1, :-1]
    lon_i = ref + 0.25 * sum(
        wrap_lon_deg(a - ref) for a in (lon[:-1, :-1], lon[1:, :-1], lon[:-1, 1:], lon[1:, 1:])
    )
    lon_i = wrap_lon_deg(lon_i)
    lat_i = 0.25 * (lat[:-1, :-1] + lat[1:, :-1] + lat[:-1, 1:] + lat[1:, 1:])
    if dem is None:
        lon_e, lat_e = model.localize(rc[:, None], cc[None, :], h)
    else:
        lon_e, lat_e, h = localize_on_dem(model, rc[:, None], cc[None, :], dem)
    earth = getattr(model, "earth", None)
    if earth is not None and hasattr(earth, "distance_m"):
        dist = earth.distance_m(lon_e, lat_e, lon_i, lat_i, h)
    else:
        # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
        from pyproj import Geod

        dist = Geod(ellps="WGS84").inv(lon_e, lat_e, lon_i, lat_i)[2]
    r, c = model.project(lon_i, lat_i, h)
    px = np.hypot(r - rc[:, None], c - cc[None, :])
    return (float(np.nanmax(dist)), float(np.sqrt(np.nanmean(dist**2))), float(np.nanmax(px)))


def _vrt_text(
    grid: GeolocationGrid, lonlat_path: str, image=None, image_bands=None, image_dtype="Byte"
):
    srs = (
        'GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563]],'
        'PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433],'
        'AXIS["Latitude",NORTH],AXIS["Longitude",EAST],AUTHORITY["EPSG","4326"]]'
    )
    md = [
        ("SRS", srs),
        # the grid is named relative to the VRT's folder; GDAL (3.6) opens geolocation
        # datasets from the working directory unless *_RELATIVE_TO_SOURCE says otherwise
        ("X_DATASET", lonlat_path),
        ("X_DATASET_RELATIVE_TO_SOURCE", "YES"),
        ("X_BAND", "1"),
        ("Y_DATASET", lonlat_path),
        ("Y_DATASET_RELATIVE_TO_SOURCE", "YES"),
        ("Y_BAND", "2"),
        ("PIXEL_OFFSET", "0.5"),
        ("LINE_OFFSET", "0.5"),
        ("PIXEL_STEP", str(grid.step)),
        ("LINE_STEP", str(grid.step)),
        ("GEOREFERENCING_CONVENTION", "TOP_LEFT_CORNER"),
    ]
    out = [
        f'<VRTDataset rasterXSize="{grid.n_cols}" rasterYSize="{grid.n_rows}">',
        '  <Metadata domain="GEOLOCATION">',
    ]
    out += [f'    <MDI key="{k}">{escape(v)}</MDI>' for k, v in md]
    out.append("  </Metadata>")
    if image is None:
        out += [
            '  <VRTRasterBand dataType="Byte" band="1">',
            "    <Description>no image attached (geolocation only)</Description>",
            "  </VRTRasterBand>",
        ]
    else:
        src = escape(Path(image).as_posix())
        for b in range(1, image_bands + 1):
            out += [
                f'  <VRTRasterBand dataType="{image_dtype}" band="{b}">',
                "    <SimpleSource>",
                f'      <SourceFilename relativeToVRT="1">{src}</SourceFilename>',
                f"      <SourceBand>{b}</SourceBand>",
                f'      <SrcRect xOff="0" yOff="0" xSize="{grid.n_cols}" ySize="{grid.n_rows}" />',
                f'      <DstRect xOff="0" yOff="0" xSize="{grid.n_cols}" ySize="{grid.n_rows}" />',
                "    </SimpleSource>",
                "  </VRTRasterBand>",
            ]
    out.append("</VRTDataset>")
    return "\n".join(out) + "\n"


_GDAL_TYPES = {
    "uint8": "Byte",
    "int8": "Int8",
    "uint16": "UInt16",
    "int16": "Int16",
    "uint32": "UInt32",
    "int32": "Int32",
    "float32": "Float32",
    "float64": "Float64",
}


def lonlat_path(vrt_path) -> Path:
    """The grid file :func:`write_geolocation` writes beside the VRT.

    >>> lonlat_path("out/g.vrt").as_posix()
    'out/g_lonlat.tif'
    """
    vrt = Path(vrt_path)
    return vrt.with_name(vrt.stem + "_lonlat.tif")


@accepts_workers
def write_geolocation(
    source,
    vrt_path,
    *,
    step: int = 32,
    h: Optional[float] = None,
    image=None,
    check: bool = True,
    dem=None,
) -> GeolocationGrid:
    """Write the geolocation grid as ``<stem>_lonlat.tif`` (band 1 lon, band 2 lat,
    Float64) and a VRT of the image's size carrying GDAL's GEOLOCATION metadata.

    ``image`` (optional) is a raster of the scene's size whose bands the VRT exposes,
    so ``gdalwarp -geoloc out.vrt ortho.tif`` orthorectifies it.  Without ``image`` the
    VRT carries the geolocation only (one empty band): ``gdalwarp`` on it gives an
    empty raster.  Both files are checked writable first, then written through
    temporary files and renamed.  The VRT names both the image (``relativeToVRT="1"``)
    and the grid (``X_DATASET_RELATIVE_TO_SOURCE=YES``) by paths relative to the VRT's
    folder, so the folder can be moved or shared as a whole.  ``dem``: as for
    :func:`geolocation_grid`.

    Examples
    --------
    >>> import os, tempfile, pbsensor
    >>> d = tempfile.mkdtemp()
    >>> g = write_geolocation(pbsensor.load_scene("demo"), os.path.join(d, "g.vrt"),
    ...                       step=1024)
    >>> sorted(os.listdir(d))
    ['g.vrt', 'g_lonlat.tif']
    """

    # rasterio: optional extra [gis], only raster files need it
    import rasterio

    vrt = Path(vrt_path)
    tif = lonlat_path(vrt)
    check_writable(vrt, tif)  # both outputs, before anything is computed or written
    bands, dtype = None, "Byte"
    model_size = image_size(source)
    if image is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                with rasterio.open(str(image)) as ds:
                    size, bands, dt = (ds.height, ds.width), ds.count, ds.dtypes[0]
        except rasterio.errors.RasterioIOError as exc:
            raise InputError(
                f"cannot open raster: {str(exc).splitlines()[0]}", path=image
            ) from None
        if size != model_size:
            raise InputError(
                f"raster is {size[0]} rows x {size[1]} cols but the scene "
                f"is {model_size[0]} x {model_size[1]}",
                path=image,
            )
        dtype = _GDAL_TYPES.get(dt, "Float64")
        image = Path(os.path.relpath(Path(image).resolve(), vrt.resolve().parent))
    grid = geolocation_grid(source, step=step, h=h, check=check, dem=dem)
    ni, nj = grid.lon_deg.shape
    # both files through temporary names; the VRT is renamed first, the grid last, and
    # a failure on either removes both temporaries
    with atomic_path(tif) as tmp_tif, atomic_path(vrt, suffix=".tmp") as tmp_vrt:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
            with rasterio.open(
                tmp_tif, "w", driver="GTiff", width=nj, height=ni, count=2, dtype="float64"
            ) as ds:
                ds.write(grid.lon_deg, 1)
                ds.write(grid.lat_deg, 2)
                ds.set_band_description(1, "longitude (deg)")
                ds.set_band_description(2, "latitude (deg)")
        # the grid sits beside the VRT: its bare name, relative to the VRT's folder
        tmp_vrt.write_text(_vrt_text(grid, tif.name, image, bands, dtype), encoding="utf-8")
    return grid
