"""QGIS layers of the plugin: footprint polygons, GCP points styled by residual, GCPs
read from a project layer, and rasters warped on the fly with their RPC."""

from __future__ import annotations

import math
import os

from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsCsException,
    QgsFeature,
    QgsField,
    QgsFields,
    QgsGeometry,
    QgsMarkerSymbol,
    QgsPointXY,
    QgsProject,
    QgsRasterLayer,
    QgsRectangle,
    QgsRuleBasedRenderer,
    QgsSymbol,
    QgsVectorFileWriter,
    QgsVectorLayer,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QVariant

WGS84 = "EPSG:4326"


def wgs84():
    return QgsCoordinateReferenceSystem(WGS84)


def geometry_from_geojson(geom: dict) -> QgsGeometry:
    """A QgsGeometry of a GeoJSON Polygon or MultiPolygon (dict), with the same doubles
    (no text round trip, no shapely: Debian 12's QGIS Python has no shapely 2)."""

    def ring(coords):
        return [QgsPointXY(float(x), float(y)) for x, y, *_ in coords]

    kind, coords = geom["type"], geom["coordinates"]
    if kind == "Polygon":
        return QgsGeometry.fromPolygonXY([ring(r) for r in coords])
    if kind == "MultiPolygon":
        return QgsGeometry.fromMultiPolygonXY([[ring(r) for r in poly] for poly in coords])
    raise ValueError(f"not a polygon: {kind}")


def earth_note(scene):
    """For a scene on a spherical Earth: why its EPSG:4326 label is only a label (None
    for the WGS 84 ellipsoid)."""
    from ._vendor.pbsensor import SphericalEarth

    earth = getattr(getattr(scene, "model", None), "earth", None)
    if isinstance(earth, SphericalEarth):
        return (
            "Spherical Earth model (radius "
            f"{earth.radius_m:.0f} m): the lon/lat are spherical coordinates, labelled "
            "EPSG:4326 only so that QGIS can draw them; they differ from WGS 84 by up to "
            "about 0.2° in latitude."
        )
    return None


def gpkg_layer_names(path) -> list:
    """The layer (table) names of an existing GeoPackage ([] when there is no file)."""
    if not os.path.exists(path):
        return []
    probe = QgsVectorLayer(path, "probe", "ogr")
    if not probe.isValid():
        return []
    return [s.split("!!::!!")[1] for s in probe.dataProvider().subLayers() if "!!::!!" in s]


def unique_layer_name(path, base) -> str:
    """``base``, or ``base_2``, ``base_3``... : the first name that is not yet a table of
    the GeoPackage at ``path`` (a second footprint never overwrites the first)."""
    taken = {n.lower() for n in gpkg_layer_names(path)}
    name, k = base, 1
    while name.lower() in taken:
        k += 1
        name = f"{base}_{k}"
    return name


def _write_gpkg(layer, path, layer_name):
    """Write ``layer`` into a GeoPackage (replacing that layer) and open it from disk."""
    opts = QgsVectorFileWriter.SaveVectorOptions()
    opts.driverName = "GPKG"
    opts.layerName = layer_name
    opts.fileEncoding = "UTF-8"
    if os.path.exists(path):
        opts.actionOnExistingFile = QgsVectorFileWriter.CreateOrOverwriteLayer
    err, msg, *_ = QgsVectorFileWriter.writeAsVectorFormatV3(
        layer, path, QgsProject.instance().transformContext(), opts
    )
    if err != QgsVectorFileWriter.NoError:
        from ._vendor.pbsensor.errors import InputError

        raise InputError(f"cannot write the GeoPackage: {msg}", path=path)
    out = QgsVectorLayer(f"{path}|layername={layer_name}", layer.name(), "ogr")
    if not out.isValid():
        from ._vendor.pbsensor.errors import InputError

        raise InputError("the written GeoPackage layer cannot be opened", path=path)
    return out


def footprint_layer(geom, scene, *, name="Footprint", h=None, dem=None, output_path=None):
    """A polygon layer (memory, or GeoPackage at ``output_path``: a new table
    ``footprint``, ``footprint_2``... beside those already there) holding ``geom``
    (a QgsGeometry)."""
    multi = QgsWkbTypes.isMultiType(geom.wkbType())
    note = earth_note(scene)
    layer = QgsVectorLayer(
        "MultiPolygon?crs=EPSG:4326" if multi else "Polygon?crs=EPSG:4326",
        name,
        "memory",
    )
    if note:  # Layer Properties ▸ Metadata / the legend tooltip say it
        layer.setAbstract(note)
        layer.setTitle(f"{name} (spherical Earth)")
    fields = QgsFields()
    for fname, ftype in (
        ("scene", QVariant.String),
        ("sensor", QVariant.String),
        ("rows", QVariant.Int),
        ("cols", QVariant.Int),
        ("height_m", QVariant.Double),
        ("dem", QVariant.String),
        ("start_time", QVariant.String),
    ):
        fields.append(QgsField(fname, ftype))
    pr = layer.dataProvider()
    pr.addAttributes(fields)
    layer.updateFields()
    f = QgsFeature(layer.fields())
    f.setGeometry(geom)
    f.setAttributes(
        [
            scene.name,
            scene.sensor or getattr(scene.instrument, "name", "") or "",
            scene.n_rows,
            scene.n_cols,
            None if h is None or dem else float(h),
            dem,
            scene.start_time,
        ]
    )
    pr.addFeatures([f])
    layer.updateExtents()
    sym = QgsSymbol.defaultSymbol(layer.geometryType())
    sym.setColor(sym.color().fromRgb(52, 101, 164, 60))
    sym.symbolLayer(0).setStrokeColor(sym.color().fromRgb(32, 74, 135))
    sym.symbolLayer(0).setStrokeWidth(0.6)
    layer.renderer().setSymbol(sym)
    if output_path:
        out = _write_gpkg(layer, output_path, unique_layer_name(output_path, "footprint"))
        out.setAbstract(layer.abstract())
        out.setTitle(layer.title())
        out.setRenderer(layer.renderer().clone())
        return out
    return layer


def _antimeridian_extent(layer):
    """For a layer cut at the antimeridian (parts touching -180° and +180°), the extent
    of its largest part (the whole-world extent would be useless), else None."""
    if layer.crs().authid() != "EPSG:4326":
        return None
    ext = layer.extent()
    if not (ext.xMinimum() <= -179.999999 and ext.xMaximum() >= 179.999999):
        return None
    parts = []
    for f in layer.getFeatures():
        g = f.geometry()
        if g.isMultipart():
            parts += g.asGeometryCollection()
    if len(parts) < 2:
        return None
    return max(parts, key=lambda g: g.area()).boundingBox()


def zoom_to_layer(canvas, layer):
    """Zoom the map canvas to ``layer`` (extent transformed to the canvas CRS); a layer
    cut at the antimeridian: to its largest part."""
    ext = _antimeridian_extent(layer) or layer.extent()
    dest = canvas.mapSettings().destinationCrs()
    if dest.isValid() and dest != layer.crs():
        tr = QgsCoordinateTransform(layer.crs(), dest, QgsProject.instance())
        ext = tr.transformBoundingBox(ext)
    elif not dest.isValid():
        canvas.setDestinationCrs(layer.crs())
    ext.scale(1.1)
    canvas.setExtent(ext)
    canvas.refresh()


# -- GCPs ------------------------------------------------------------------------------


def read_point_layer(layer, id_field, row_field, col_field, h_field=None):
    """GCP columns from a point layer of any CRS (reprojected to WGS 84 lon/lat).

    Returns ``dict(id, row, col, lon_deg, lat_deg, h)`` of lists.  Raises
    ``pbsensor.errors.GcpError`` naming the layer, the feature and the field.
    """
    from ._vendor.pbsensor.errors import GcpError

    src = layer.name()
    if layer.geometryType() != QgsWkbTypes.PointGeometry:
        raise GcpError("not a point layer", path=src)
    names = layer.fields().names()
    for label, f in (("row", row_field), ("col", col_field)):
        if not f or f not in names:
            raise GcpError(f"choose the {label} field", path=src, field=label)
    tr = None
    if layer.crs() != wgs84():
        if not layer.crs().isValid():
            raise GcpError("the layer has no valid CRS", path=src, field="crs")
        tr = QgsCoordinateTransform(layer.crs(), wgs84(), QgsProject.instance())
    out = {k: [] for k in ("id", "row", "col", "lon_deg", "lat_deg", "h")}

    def number(feat, field, label):
        v = feat[field]
        try:
            if v is None or (hasattr(v, "isNull") and v.isNull()):
                raise ValueError
            x = float(v)
        except (TypeError, ValueError):
            raise GcpError(
                f"expected a number, got {v!r}",
                path=src,
                record=f"feature {feat.id()}",
                field=field,
            ) from None
        if x != x or x in (float("inf"), float("-inf")):
            raise GcpError(
                "expected a finite number", path=src, record=f"feature {feat.id()}", field=field
            )
        return x

    for feat in layer.getFeatures():
        geom = feat.geometry()
        if geom.isNull() or geom.isEmpty():
            raise GcpError(
                "feature without a point", path=src, record=f"feature {feat.id()}", field="geometry"
            )
        pt = geom.vertexAt(0)
        x, y = pt.x(), pt.y()
        if tr is not None:
            try:
                p = tr.transform(QgsPointXY(x, y))
            except QgsCsException as exc:
                raise GcpError(
                    f"point ({x:g}, {y:g}) cannot be transformed from "
                    f"{layer.crs().authid() or 'the layer CRS'} to WGS 84: "
                    f"{str(exc).strip().splitlines()[0] if str(exc).strip() else exc}",
                    path=src,
                    record=f"feature {feat.id()}",
                    field="geometry",
                ) from None
            x, y = p.x(), p.y()
        if not (
            math.isfinite(x) and math.isfinite(y) and -180.0 <= x <= 180.0 and -90.0 <= y <= 90.0
        ):
            raise GcpError(
                f"point ({pt.x():g}, {pt.y():g}) is not a valid position "
                f"(lon {x:g}, lat {y:g} in WGS 84)",
                path=src,
                record=f"feature {feat.id()}",
                field="geometry",
            )
        out["lon_deg"].append(x)
        out["lat_deg"].append(y)
        out["id"].append(str(feat[id_field]) if id_field and id_field in names else str(feat.id()))
        out["row"].append(number(feat, row_field, "row"))
        out["col"].append(number(feat, col_field, "col"))
        if h_field and h_field in names:
            out["h"].append(number(feat, h_field, "h"))
        else:
            z = pt.z()
            out["h"].append(float(z) if z == z else 0.0)
    if not out["id"]:
        raise GcpError("the layer has no features", path=src)
    return out


GCP_FIELDS = (
    ("id", QVariant.String),
    ("row", QVariant.Double),
    ("col", QVariant.Double),
    ("lon_deg", QVariant.Double),
    ("lat_deg", QVariant.Double),
    ("h", QVariant.Double),
    ("enabled", QVariant.Int),
    ("res_before_px", QVariant.Double),
    ("res_after_px", QVariant.Double),
    ("rejected", QVariant.Int),
)

#: residual classes (px) of the GCP layer style: upper bound, colour, label
RESIDUAL_CLASSES = (
    (0.5, "#1a9641", "< 0.5 px"),
    (1.0, "#a6d96a", "0.5 – 1 px"),
    (2.0, "#fdae61", "1 – 2 px"),
    (None, "#d7191c", "≥ 2 px"),
)


def gcp_layer(records, *, name="GCPs"):
    """A memory point layer of GCP records (dicts with the GCP_FIELDS keys), styled by
    the residual after refinement (before, when not refined); rejected GCPs are crosses."""
    layer = QgsVectorLayer("Point?crs=EPSG:4326", name, "memory")
    pr = layer.dataProvider()
    pr.addAttributes([QgsField(n, t) for n, t in GCP_FIELDS])
    layer.updateFields()
    feats = []
    for rec in records:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(rec["lon_deg"], rec["lat_deg"])))
        f.setAttributes(
            [
                rec.get(n)
                if n not in ("enabled", "rejected")
                else (None if rec.get(n) is None else int(bool(rec.get(n))))
                for n, _t in GCP_FIELDS
            ]
        )
        feats.append(f)
    pr.addFeatures(feats)
    layer.updateExtents()
    style_gcp_layer(layer)
    return layer


def style_gcp_layer(layer):
    """Rule-based style: rejected (red cross), disabled (grey), then residual classes."""
    root = QgsRuleBasedRenderer.Rule(None)
    res = 'coalesce("res_after_px", "res_before_px")'

    def rule(expr, label, color, shape="circle", size=2.6):
        cross = shape.startswith("cross")
        sym = QgsMarkerSymbol.createSimple(
            {
                "name": shape,
                "color": color,
                "size": str(size),
                "outline_color": color if cross else "#222222",
                "outline_width": "0.9" if cross else "0.2",
            }
        )
        r = QgsRuleBasedRenderer.Rule(sym, 0, 0, expr, label)
        root.appendChild(r)

    rule('"rejected" = 1', "rejected", "#d7191c", "cross2", 3.6)
    rule('"enabled" = 0', "disabled", "#9e9e9e", "circle", 2.0)
    lo = None
    for hi, color, label in RESIDUAL_CLASSES:
        parts = ['"enabled" = 1', 'coalesce("rejected", 0) = 0']
        if lo is not None:
            parts.append(f"{res} >= {lo}")
        if hi is not None:
            parts.append(f"{res} < {hi}")
        rule(" AND ".join(parts), label, color)
        lo = hi
    rule(f'"enabled" = 1 AND {res} IS NULL', "no residual yet", "#3465a4")
    layer.setRenderer(QgsRuleBasedRenderer(root))
    return layer


def write_gcp_gpkg(layer, path):
    return _write_gpkg(layer, path, "gcps")


#: residual vector kinds: value, label, colour, pen style
RESIDUAL_KINDS = (
    ("before", "before refinement", "#f57900", "dash"),
    ("after", "after refinement", "#5c3566", "solid"),
    ("current", "current scene", "#5c3566", "solid"),
)


def residual_vector_layer(segments, *, name="GCP residuals", scale=1.0):
    """Lines from each GCP's ground point to where the model places its image point
    (residual in local East/North metres, drawn ``scale`` times longer).

    ``segments``: iterable of ``(id, kind, lon0, lat0, lon1, lat1, dE_m, dN_m,
    residual_px)`` with ``kind`` one of ``before``/``after``/``current``; categorized
    style with one legend entry per kind."""
    from qgis.core import QgsCategorizedSymbolRenderer, QgsLineSymbol, QgsRendererCategory

    layer = QgsVectorLayer("LineString?crs=EPSG:4326", name, "memory")
    pr = layer.dataProvider()
    pr.addAttributes(
        [
            QgsField("id", QVariant.String),
            QgsField("kind", QVariant.String),
            QgsField("res_e_m", QVariant.Double),
            QgsField("res_n_m", QVariant.Double),
            QgsField("res_m", QVariant.Double),
            QgsField("res_px", QVariant.Double),
            QgsField("scale", QVariant.Double),
        ]
    )
    layer.updateFields()
    feats = []
    kinds = set()
    for gid, kind, lon0, lat0, lon1, lat1, de, dn, r in segments:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPolylineXY([QgsPointXY(lon0, lat0), QgsPointXY(lon1, lat1)]))
        f.setAttributes(
            [
                gid,
                kind,
                float(de),
                float(dn),
                float(math.hypot(de, dn)),
                None if r is None else float(r),
                float(scale),
            ]
        )
        feats.append(f)
        kinds.add(kind)
    pr.addFeatures(feats)
    layer.updateExtents()
    cats = []
    for value, label, color, style in RESIDUAL_KINDS:
        if value not in kinds:
            continue
        sym = QgsLineSymbol.createSimple(
            {"line_color": color, "line_width": "0.6", "line_style": style}
        )
        cats.append(QgsRendererCategory(value, sym, f"residual {label} (×{scale:g})"))
    layer.setRenderer(QgsCategorizedSymbolRenderer("kind", cats))
    return layer


# -- rasters -------------------------------------------------------------------------


def warped_vrt_path(raster) -> str:
    stem, _ext = os.path.splitext(raster)
    return stem + "_rpc_warped.vrt"


def add_rpc_raster(raster, *, h=0.0, name=None):
    """Add ``raster`` to the project through a GDAL warped VRT that applies its RPC (so
    QGIS shows it orthorectified on the fly at height ``h``); returns the layer."""
    from osgeo import gdal

    from ._vendor.pbsensor.errors import RpcError

    vrt = warped_vrt_path(raster)
    gdal.UseExceptions()
    try:
        opts = gdal.WarpOptions(
            format="VRT",
            dstSRS=WGS84,
            rpc=True,
            dstAlpha=True,
            transformerOptions=[f"RPC_HEIGHT={float(h)}"],
            resampleAlg="bilinear",
        )
        ds = gdal.Warp(vrt, raster, options=opts)
        if ds is None:
            raise RuntimeError("gdal.Warp returned nothing")
        ds = None  # noqa: F841 - flush the VRT
    except RuntimeError as exc:
        raise RpcError(
            f"GDAL cannot warp the raster with its RPC: {str(exc).strip()[:160]}", path=raster
        ) from None
    layer = QgsRasterLayer(vrt, name or os.path.basename(raster) + " (RPC)", "gdal")
    if not layer.isValid():
        raise RpcError("QGIS cannot open the warped raster", path=vrt)
    QgsProject.instance().addMapLayer(layer)
    return layer


def extent_of(layers) -> QgsRectangle:
    ext = QgsRectangle()
    ext.setMinimal()
    for lyr in layers:
        ext.combineExtentWith(lyr.extent())
    return ext
