"""The computations behind both the plugin's dialogs and its Processing algorithms (one
code path each, no widgets here): scene input, footprint as a QgsGeometry, image points
localized on a height or a DEM layer, GCPs of a point layer, the geolocation grid.

Everything here runs on a stock QGIS Python: numpy, pyproj and GDAL's bindings only (no
shapely, rasterio or click).  scipy is needed by the global refinement and the bundle
adjustment only (see :data:`.core.ACTION_MODULES`).
"""

from __future__ import annotations

import os

import numpy as np

from ._vendor.pbsensor import load_scene
from ._vendor.pbsensor.errors import InputError, ProjectionError
from ._vendor.pbsensor.geodesy.lon import wrap_lon_deg
from ._vendor.pbsensor.gis import footprint as _fp
from ._vendor.pbsensor.io.atomic import atomic_path, check_writable
from ._vendor.pbsensor.io.gcps import GcpSet


def scene_input(text):
    """The scene of a ``SCENE`` value: a pbsensor scene JSON, a product metadata file
    (whatever :func:`pbsensor.load_scene` reads) or ``demo``."""
    text = "" if text is None else str(text).strip()
    if not text:
        raise InputError("give a scene: a scene JSON file, a product metadata file or demo")
    return load_scene(text)


def _ccw(ring, ccw=True):
    """``ring`` ((x, y) list, closed) oriented counter-clockwise (or clockwise)."""
    x = np.array([p[0] for p in ring])
    y = np.array([p[1] for p in ring])
    area2 = float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))
    return ring if (area2 > 0) == ccw else ring[::-1]


def _rounded(geom, nd=7):
    """``geom`` (Polygon/MultiPolygon QgsGeometry) with coordinates rounded to ``nd``
    decimals (as pbsensor's GeoJSON) and counter-clockwise exteriors, clockwise holes."""
    from qgis.core import QgsGeometry, QgsPointXY

    def ring(r, ccw):
        pts = [(round(p.x(), nd), round(p.y(), nd)) for p in r]
        return [QgsPointXY(x, y) for x, y in _ccw(pts, ccw)]

    polys = geom.asMultiPolygon() if geom.isMultipart() else [geom.asPolygon()]
    polys = [[ring(r, k == 0) for k, r in enumerate(p)] for p in polys]
    if len(polys) == 1:
        return QgsGeometry.fromPolygonXY(polys[0])
    return QgsGeometry.fromMultiPolygonXY(polys)


def polygon_from_ring(lon, lat):
    """The QgsGeometry of a closed lon/lat image-border ring, cut at the antimeridian
    (a MultiPolygon then): what ``pbsensor.gis.polygons._polygon_from_ring`` does with
    shapely, done with QGIS's GEOS.  A ring that winds around a pole is refused (its
    polygon needs shapely: ``pbsensor.footprint``)."""
    from qgis.core import QgsGeometry, QgsPointXY, QgsRectangle, QgsWkbTypes

    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    lon_u = lon[0] + np.concatenate([[0.0], np.cumsum(wrap_lon_deg(np.diff(lon)))])
    closing = wrap_lon_deg(lon[0] - lon[-1])
    if abs(lon_u[-1] + closing - lon_u[0]) > 180.0:
        raise ProjectionError(
            "footprint: the scene contains a pole; its lon/lat polygon is built by "
            "pbsensor with shapely >= 2, which this Python lacks"
        )
    pts = [QgsPointXY(float(x), float(y)) for x, y in zip(lon_u, lat)]
    pts.append(pts[0])
    poly = QgsGeometry.fromPolygonXY([pts])
    if not poly.isGeosValid():
        raise ProjectionError(
            "footprint: the image border crosses itself in lon/lat; no valid outline"
        )
    bb = poly.boundingBox()
    pieces = []
    k0 = int(np.floor((bb.xMinimum() + 180.0) / 360.0))
    k1 = int(np.floor((bb.xMaximum() + 180.0) / 360.0))
    for kk in range(k0, k1 + 1):
        box = QgsGeometry.fromRect(
            QgsRectangle(-180.0 + 360.0 * kk, -90.0, 180.0 + 360.0 * kk, 90.0)
        )
        part = poly.intersection(box)
        if part.isEmpty():
            continue
        part.translate(-360.0 * kk, 0.0)
        for g in part.asGeometryCollection():
            if g.type() == QgsWkbTypes.PolygonGeometry and g.area() > 0:
                pieces.append(g)
    if not pieces:
        raise ProjectionError(
            "footprint: the image border passes through (or too close to) a pole; its "
            "outline cannot be drawn in lon/lat"
        )
    geom = pieces[0] if len(pieces) == 1 else QgsGeometry.collectGeometry(pieces)
    return _rounded(geom)


def dem_holes_error(exc, dem):
    """``exc`` (pbsensor's "DEM does not cover the scene"), told apart when the DEM layer
    does cover the scene's window but has nodata pixels there: holes, not coverage."""
    holes = getattr(dem, "nodata_pixels", 0)
    if "does not cover" not in str(exc) or not holes:
        return exc
    total = max(getattr(dem, "pixels", holes), 1)
    return InputError(
        f"{exc} — the DEM layer has nodata holes under the scene ({holes} of {total} "
        "pixels read are nodata): fill them (Raster ▸ Analysis ▸ Fill nodata) or "
        "choose a DEM without holes"
    )


def footprint_geometry(source, *, h=None, dem=None, tol_px=0.05, size=None):
    """``(QgsGeometry, properties)`` of the footprint of a scene, model or RPC (lon/lat
    degrees; a MultiPolygon when cut at the antimeridian): pbsensor's border (the stages
    of :func:`pbsensor.gis.footprint.footprint_feature`: the same vertices, tolerance and
    properties) closed into a polygon by :func:`polygon_from_ring` (QGIS's GEOS, no
    shapely, which Debian 12's QGIS Python lacks)."""
    opts = _fp.FootprintOptions(h=h, dem=dem, tol_px=tol_px, max_vertices=1 << 16, size=size)
    model = _fp._model_of(source)
    n_rows, n_cols, guessed = _fp._image_size(source, opts)
    h_used = _fp.finite_height(_fp.reference_height(source), None) if opts.h is None else opts.h
    sample, dem_label = _fp._height_source(opts.dem)
    _fp._check_one_to_one(model, n_rows, n_cols, h_used)
    border = _fp._Border(model, n_rows, n_cols, h_used, sample, dem_label)
    try:
        ring = _fp._border_ring(border, opts)
    except InputError as exc:
        raise dem_holes_error(exc, dem) from None
    geom = polygon_from_ring(ring.lon, ring.lat)
    kind = "MultiPolygon" if geom.isMultipart() else "Polygon"
    props = _fp._properties(source, border, ring, opts, guessed, kind, False)
    return geom, props


def localize(model, row, col, h=None, dem=None):
    """Ground points of image points: ``(lon_deg, lat_deg, h_m, ok)``.

    With ``dem`` (a :class:`pbsensor.sensor.terrain.DemGrid`, e.g. the DEM layer's
    window from :func:`.dem_layer.dem_layer_grid`, or a sampler) each point is the
    first intersection of its line of sight with the terrain: the core's
    ``model.localize(row, col, dem=dem)``; ``ok`` is False where the ray leaves the DEM,
    meets nodata or misses the terrain.  Without it, ``h`` is the height of each point."""
    row = np.asarray(row, float)
    col = np.asarray(col, float)
    if dem is not None:
        lon, lat, hh, st = model.localize(row, col, dem=dem, return_status=True)
        return np.asarray(lon), np.asarray(lat), np.asarray(hh), np.asarray(st) == 0
    hh = np.broadcast_to(np.asarray(0.0 if h is None else h, float), row.shape).copy()
    lon, lat, st = model.localize(row, col, hh, return_status=True)
    return np.asarray(lon), np.asarray(lat), hh, np.asarray(st) == 0


def gcps_of_layer(layer, id_field, row_field, col_field, h_field=None, enabled_field=None):
    """A :class:`pbsensor.GcpSet` of a point layer of any CRS (``layers.read_point_layer``
    checks each feature); ``enabled_field`` (0/1, optional) switches GCPs off."""
    from .layers import read_point_layer

    cols = read_point_layer(layer, id_field, row_field, col_field, h_field)
    enabled = None
    if enabled_field and enabled_field in layer.fields().names():
        enabled = np.array(
            [bool(int(f[enabled_field] or 0)) for f in layer.getFeatures()], dtype=bool
        )
    return GcpSet(
        id=np.array(cols["id"], dtype=str),
        row=np.array(cols["row"], float),
        col=np.array(cols["col"], float),
        lon_deg=np.array(cols["lon_deg"], float),
        lat_deg=np.array(cols["lat_deg"], float),
        h=np.array(cols["h"], float),
        path=layer.name(),
        enabled=enabled,
    )


def write_geolocation_gdal(source, vrt_path, *, step=32, h=None):
    """GDAL's geolocation arrays of a scene: ``<stem>_lonlat.tif`` (band 1 lon, band 2
    lat, Float64, at every ``step`` pixels) and the VRT carrying the GEOLOCATION metadata
    that points at it (``gdalwarp -geoloc``).  The grid and the VRT text are pbsensor's
    (:func:`pbsensor.gis.geoloc.geolocation_grid`); the files are written with GDAL's
    bindings (QGIS has them; pbsensor's own writer uses rasterio), through temporaries.
    Returns the grid."""
    from osgeo import gdal  # reason: GDAL's bindings, always in QGIS's Python

    from ._vendor.pbsensor.gis.geoloc import _vrt_text, geolocation_grid

    vrt = os.fspath(vrt_path)
    stem, _ext = os.path.splitext(vrt)
    tif = stem + "_lonlat.tif"
    check_writable(vrt, tif)
    grid = geolocation_grid(source, step=step, h=h)
    ni, nj = grid.lon_deg.shape
    with atomic_path(tif) as tmp_tif, atomic_path(vrt, suffix=".tmp") as tmp_vrt:
        ds = gdal.GetDriverByName("GTiff").Create(str(tmp_tif), nj, ni, 2, gdal.GDT_Float64)
        if ds is None:
            raise InputError(f"cannot create the GeoTIFF: {gdal.GetLastErrorMsg()}", path=tif)
        for band, values, text in (
            (1, grid.lon_deg, "longitude (deg)"),
            (2, grid.lat_deg, "latitude (deg)"),
        ):
            b = ds.GetRasterBand(band)
            b.WriteArray(np.asarray(values, dtype=np.float64))
            b.SetDescription(text)
        ds.FlushCache()
        ds = None
        tmp_vrt.write_text(_vrt_text(grid, os.path.abspath(tif)), encoding="utf-8")
    return grid
