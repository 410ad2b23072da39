"""A QGIS raster layer as a DEM for pbsensor: band 1 read through the layer's data
provider (any raster QGIS can read, no rasterio) into a numpy grid with its
geotransform and CRS, nodata as NaN, then handed to ``pbsensor.gis.dem.grid_sampler``.

Only the window of the layer that the scene can see is read (its image border
localized at the lowest and highest terrain heights on Earth), not the whole band.

``qgis.core`` only: no widgets, no message bar (errors are ``pbsensor.InputError``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from qgis.core import Qgis, QgsRasterLayer, QgsRectangle

from ._vendor.pbsensor.errors import InputError
from ._vendor.pbsensor.geodesy.lon import wrap_lon_deg
from ._vendor.pbsensor.gis.dem import grid_sampler
from ._vendor.pbsensor.gis.footprint import border_samples
from ._vendor.pbsensor.sensor.terrain import DemGrid as TerrainGrid

#: Heights (m) at which the scene's ground window is taken: every terrain height on
#: Earth (the Dead Sea shore to above Everest), so every point the DEM footprint
#: samples lies inside the window.
SCENE_HEIGHTS = (-500.0, 9000.0)
#: Pixels added around the window on every side (bilinear neighbours and the sampled
#: border's chords).
MARGIN_PX = 2
#: Border samples per image side for the window.
BORDER_SAMPLES = 32


@dataclass(frozen=True)
class DemGrid:
    """Band 1 of a raster layer (or a window of it) as pbsensor takes a DEM grid.

    Attributes
    ----------
    values : ndarray, shape (n_rows, n_cols)
        Heights (float), NaN where the layer has no data.
    geotransform : tuple of 6 floats
        GDAL's ``(x0, pixel_w, 0, y0, 0, pixel_h)`` of ``values``.
    crs_wkt : str or None
        The layer's CRS (None when it has none).
    label : str
        The DEM's name: the file of a local GDAL raster, else the layer name.
    window : tuple of 4 ints
        ``(col0, row0, n_cols, n_rows)``: the pixels of the layer that were read.
    """

    values: np.ndarray
    geotransform: Tuple[float, float, float, float, float, float]
    crs_wkt: Optional[str]
    label: str
    window: Tuple[int, int, int, int]

    def sampler(self):
        """``pbsensor.gis.dem.grid_sampler`` of the grid, named after the DEM."""
        sample = grid_sampler(self.values, self.geotransform, self.crs_wkt)
        sample.__name__ = self.label
        # nodata pixels read (NaN): lets a "does not cover" message say "nodata holes"
        sample.nodata_pixels = int(np.isnan(self.values).sum())
        sample.pixels = int(self.values.size)
        return sample


def numpy_dtype(data_type) -> Optional[np.dtype]:
    """The numpy dtype of a QGIS raster data type (None for complex / colour types)."""
    table = {
        "Byte": np.uint8,
        "Int8": np.int8,
        "UInt16": np.uint16,
        "Int16": np.int16,
        "UInt32": np.uint32,
        "Int32": np.int32,
        "Float32": np.float32,
        "Float64": np.float64,
    }
    for name, dt in table.items():
        member = getattr(Qgis, name, None)  # Qgis.Int8 exists from QGIS 3.30
        if member is not None and data_type == member:
            return np.dtype(dt)
    return None


def layer_label(layer) -> str:
    """The file of a local GDAL raster layer, else the layer's name."""
    source = layer.source().split("|")[0]
    if layer.providerType() == "gdal" and os.path.exists(source):
        return source
    return layer.name()


def _check(layer):
    if not isinstance(layer, QgsRasterLayer) or not layer.isValid():
        name = layer.name() if hasattr(layer, "name") else repr(layer)
        raise InputError(f"DEM layer '{name}' is not a valid raster layer")
    return layer_label(layer)


def _pixel_size(layer):
    ext = layer.extent()
    return ext, ext.width() / layer.width(), ext.height() / layer.height()


def pixel_window(layer, xmin, ymin, xmax, ymax, *, margin_px: int = MARGIN_PX):
    """``(col0, row0, n_cols, n_rows)``: the layer's pixels that overlap the rectangle
    (layer CRS units), widened by ``margin_px`` on every side and clipped to the layer;
    None when the rectangle misses the layer."""
    ext, rx, ry = _pixel_size(layer)
    nx, ny = layer.width(), layer.height()
    c0 = max(int(np.floor((xmin - ext.xMinimum()) / rx)) - margin_px, 0)
    c1 = min(int(np.ceil((xmax - ext.xMinimum()) / rx)) + margin_px, nx)
    r0 = max(int(np.floor((ext.yMaximum() - ymax) / ry)) - margin_px, 0)
    r1 = min(int(np.ceil((ext.yMaximum() - ymin) / ry)) + margin_px, ny)
    if c1 <= c0 or r1 <= r0:
        return None
    return c0, r0, c1 - c0, r1 - r0


def scene_window(
    layer, scene, *, heights=SCENE_HEIGHTS, margin_px: int = MARGIN_PX
) -> Optional[Tuple[int, int, int, int]]:
    """The pixel window of ``layer`` over the ground ``scene`` can see: its image border
    (outer pixel edges) localized at both ``heights``, in the layer's CRS (pyproj from
    EPSG:4326, as ``grid_sampler`` transforms), widened by ``margin_px``.

    None means "read the whole layer": the border cannot be localized, it spans the
    antimeridian or a pole (more than 180° of longitude), the layer has no CRS, or the
    scene's ground is not on the layer (the sampler then says the DEM does not cover
    it, as with the whole band)."""
    crs = layer.crs()
    if not crs.isValid():
        return None
    k = (BORDER_SAMPLES,) * 4
    rows, cols, _side = border_samples(scene.n_rows, scene.n_cols, k)
    hh = np.repeat(np.asarray(heights, float), rows.size)
    lon, lat = scene.model.localize(np.tile(rows, len(heights)), np.tile(cols, len(heights)), hh)
    ok = np.isfinite(lon) & np.isfinite(lat)
    if not ok.any():
        return None
    lon, lat = lon[ok], lat[ok]
    lon = wrap_lon_deg(lon, center_deg=float(lon[0]))
    if np.ptp(lon) > 180.0 or lon.min() < -180.0 or lon.max() > 180.0:
        return None
    if crs.isGeographic():
        x, y = lon, lat
    else:
        # pyproj comes with QGIS (core.REQUIRED_MODULES); grid_sampler uses it too
        from pyproj import Transformer

        tr = Transformer.from_crs("EPSG:4326", crs.toWkt(), always_xy=True)
        x, y = (np.asarray(v, float) for v in tr.transform(lon, lat))
        good = np.isfinite(x) & np.isfinite(y)
        if not good.all():
            return None
    return pixel_window(
        layer, float(x.min()), float(y.min()), float(x.max()), float(y.max()), margin_px=margin_px
    )


def read_dem_layer(layer, window=None) -> DemGrid:
    """Band 1 of a QGIS raster layer as a :class:`DemGrid`.

    Parameters
    ----------
    layer : QgsRasterLayer
    window : (col0, row0, n_cols, n_rows), optional
        The pixels to read (see :func:`scene_window`); default: the whole band.

    The values come from the layer's data provider at the layer's own resolution;
    nodata (the source's, unless the layer is set to ignore it, compared in the band's
    type as GDAL's nodata mask does, and the layer's own nodata ranges) becomes NaN.
    The geotransform follows from the layer extent and size (north-up rasters).

    Raises
    ------
    pbsensor.InputError
        The layer is not a valid raster, band 1 is not real numbers, or QGIS cannot
        read it.
    """
    label = _check(layer)
    prov = layer.dataProvider()
    nx, ny = layer.width(), layer.height()
    dtype = numpy_dtype(prov.dataType(1))
    if dtype is None or nx < 1 or ny < 1:
        raise InputError(
            f"DEM layer '{label}': band 1 is not a grid of real numbers "
            f"(QGIS data type {prov.dataType(1)}, {nx} x {ny} px)"
        )
    c0, r0, w, h = (0, 0, nx, ny) if window is None else (int(v) for v in window)
    if not (0 <= c0 and 0 <= r0 and w >= 1 and h >= 1 and c0 + w <= nx and r0 + h <= ny):
        raise InputError(f"DEM layer '{label}': window {window} is not inside {nx} x {ny} px")
    ext, rx, ry = _pixel_size(layer)
    x0 = ext.xMinimum() + c0 * rx
    y0 = ext.yMaximum() - r0 * ry
    if (c0, r0, w, h) == (0, 0, nx, ny):
        rect = ext
    else:
        rect = QgsRectangle(x0, y0 - h * ry, x0 + w * rx, y0)
    block = prov.block(1, rect, w, h)
    raw = bytes(block.data()) if block is not None and block.isValid() else b""
    if len(raw) != w * h * dtype.itemsize:
        raise InputError(
            f"DEM layer '{label}': QGIS could not read band 1 "
            f"({len(raw)} bytes for {w} x {h} px of {dtype.name})"
        )
    values = np.frombuffer(raw, dtype=dtype).reshape(h, w)
    bad = np.zeros(values.shape, bool)
    if prov.sourceHasNoDataValue(1) and prov.useSourceNoDataValue(1):
        nodata = prov.sourceNoDataValue(1)
        if np.isnan(nodata):
            bad |= np.isnan(values)
        elif dtype.kind == "f":  # as GDAL's nodata mask: compared in the band's type
            bad |= values == dtype.type(nodata)
        elif float(nodata).is_integer() and (np.iinfo(dtype).min <= nodata <= np.iinfo(dtype).max):
            bad |= values == dtype.type(int(nodata))
    z = values.astype(float)
    for rng in prov.userNoDataValues(1):  # the layer's own nodata ranges
        lo, hi, b = rng.min(), rng.max(), rng.bounds()
        above = z > lo if b in (rng.IncludeMax, rng.Exclusive) else z >= lo
        below = z < hi if b in (rng.IncludeMin, rng.Exclusive) else z <= hi
        bad |= above & below
    z[bad] = np.nan
    crs = layer.crs()
    return DemGrid(
        values=z,
        geotransform=(x0, rx, 0.0, y0, 0.0, -ry),
        crs_wkt=crs.toWkt() if crs.isValid() else None,
        label=label,
        window=(c0, r0, w, h),
    )


def dem_layer_sampler(layer, scene=None):
    """A height sampler ``f(lon_deg, lat_deg) -> (h, inside)`` of band 1 of a QGIS
    raster layer, for ``pbsensor.footprint(..., dem=...)``: with ``scene``, only the
    window the scene can see (:func:`scene_window`) is read.  The sampler's
    ``__name__`` names the DEM (:func:`layer_label`)."""
    _check(layer)
    window = None if scene is None else scene_window(layer, scene)
    return read_dem_layer(layer, window).sampler()


def dem_layer_grid(layer, scene) -> TerrainGrid:
    """Band 1 of a QGIS raster layer over the window ``scene`` can see
    (:func:`scene_window`), as the core's :class:`pbsensor.sensor.terrain.DemGrid`, for
    ``model.localize(row, col, dem=...)``."""
    _check(layer)
    grid = read_dem_layer(layer, scene_window(layer, scene))
    return TerrainGrid(grid.values, grid.geotransform, grid.crs_wkt, name=grid.label)
