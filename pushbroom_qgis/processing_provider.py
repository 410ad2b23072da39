"""The plugin's Processing provider (id ``pbsensor``): pbsensor's commands as QGIS
Processing algorithms, for the Toolbox, the graphical modeler, batch mode and
``qgis_process``.

Every algorithm takes typed parameters (a scene input named ``SCENE``: a pbsensor scene
JSON, a product metadata file or ``demo``; the main output named ``OUTPUT``), reports
progress, honours Cancel between its steps (and inside the refinement), and turns
pbsensor's one-line errors into :class:`QgsProcessingException`.  The computations are
those of the dialogs (:mod:`.ops`, :mod:`.layers`, the vendored pbsensor).

Algorithms: ``scenefromproduct``, ``footprint``, ``localizepoints``, ``refineattitude``,
``refinerpc``, ``exportrpc``, ``geolocationgrid``, ``orthorectify`` (``pbsensor ortho``:
GDAL's warper through the vendor's RPC or an RPC fit of the exact model).
"""

from __future__ import annotations

import os

from qgis.core import (
    QgsFeature,
    QgsFeatureSink,
    QgsField,
    QgsFields,
    QgsGeometry,
    QgsPointXY,
    QgsProcessing,
    QgsProcessingAlgorithm,
    QgsProcessingException,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterCrs,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterField,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterVectorLayer,
    QgsProcessingProvider,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QCoreApplication, QVariant
from qgis.PyQt.QtGui import QIcon

from .ui import icon_path

PROVIDER_ID = "pbsensor"
#: the "(*)" also accepts the word demo (QGIS checks a file value against the filter)
SCENE_FILTER = "Scene or product (*.json *.JSON *.xml *.XML *.dim *.DIM);;All files (*)"
SCENE_HELP = (
    "<p><b>Scene</b>: a pbsensor scene JSON file, a product metadata file (what "
    "pbsensor.load_scene reads: DIMAP / WorldView XML once supported by the core) or the "
    "word <code>demo</code> (a built-in Pléiades-like scene).</p>"
)
EARTH_NOTE = (
    "<p>Outputs are lon/lat on pbsensor's Earth model and labelled EPSG:4326; for a "
    "scene on a spherical Earth they are spherical coordinates, not WGS 84.</p>"
)


def tr(text):
    return QCoreApplication.translate("PushbroomProcessing", text)


def _fail(exc):
    """A QgsProcessingException with pbsensor's one-line message."""
    return QgsProcessingException(str(exc))


class _Base(QgsProcessingAlgorithm):
    NAME = ""
    TITLE = ""
    HELP = ""

    def name(self):
        return self.NAME

    def displayName(self):  # noqa: N802
        return tr(self.TITLE)

    def group(self):
        return tr("Pushbroom sensor model")

    def groupId(self):  # noqa: N802
        return "sensormodel"

    def shortHelpString(self):  # noqa: N802
        return tr(self.HELP)

    def icon(self):
        return QIcon(icon_path("icon.png"))

    def createInstance(self):  # noqa: N802
        return type(self)()

    def flags(self):
        # pbsensor's numpy code is thread-safe, but the DEM and GCP layers are read through
        # their providers: keep to the main thread with layer access
        return super().flags() | QgsProcessingAlgorithm.FlagNoThreading

    def add_scene(self, optional=False, description="Scene (JSON, product file or demo)"):
        p = QgsProcessingParameterFile(
            "SCENE",
            tr(description),
            behavior=QgsProcessingParameterFile.File,
            fileFilter=SCENE_FILTER,
            optional=optional,
        )
        self.addParameter(p)

    def scene(self, parameters, context):
        from . import ops

        text = self.parameterAsString(parameters, "SCENE", context)
        try:
            return ops.scene_input(text)
        except Exception as exc:  # noqa: BLE001 - pbsensor's errors are one line
            raise _fail(exc) from None

    def call(self, feedback, fn, *args, **kwargs):
        """``fn(*args, **kwargs)``, with pbsensor's errors as QgsProcessingException."""
        import warnings

        from ._vendor.pbsensor.errors import Cancelled, PbsensorError

        try:
            with warnings.catch_warnings(record=True) as seen:
                warnings.simplefilter("always")
                out = fn(*args, **kwargs)
            for w in seen:  # pbsensor's warnings go to the algorithm's log
                text = str(w.message).split("; give size=")[0]
                feedback.reportError(text, False)
            return out
        except Cancelled:
            raise QgsProcessingException(tr("Cancelled.")) from None
        except (PbsensorError, ValueError, OSError) as exc:
            raise _fail(exc) from None

    @staticmethod
    def check(feedback, fraction):
        feedback.setProgress(100.0 * fraction)
        if feedback.isCanceled():
            raise QgsProcessingException(tr("Cancelled."))


# ------------------------------------------------------------------------------ scene


class SceneFromProduct(_Base):
    NAME = "scenefromproduct"
    TITLE = "Scene from product"
    HELP = (
        "Reads a satellite product's metadata (or a pbsensor scene JSON, or demo) and "
        "writes the pbsensor scene JSON that every other algorithm of this provider takes."
        + SCENE_HELP
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene(description="Product metadata, scene JSON or demo")
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", tr("Scene JSON"), fileFilter="Scene JSON (*.json)"
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from ._vendor.pbsensor import save_scene

        scene = self.scene(parameters, context)
        self.check(feedback, 0.5)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        self.call(feedback, save_scene, scene, out)
        feedback.pushInfo(
            f"{scene.name or 'scene'}: {scene.n_rows} x {scene.n_cols} px, {scene.duration_s:g} s"
        )
        feedback.setProgress(100)
        return {"OUTPUT": out}


# -------------------------------------------------------------------------- footprint

FOOTPRINT_FIELDS = (
    ("sensor", QVariant.String),
    ("rows", QVariant.Int),
    ("cols", QVariant.Int),
    ("height_m", QVariant.Double),
    ("dem", QVariant.String),
    ("start_time", QVariant.String),
    ("end_time", QVariant.String),
    ("gsd_m", QVariant.Double),
    ("incidence_deg", QVariant.Double),
    ("azimuth_deg", QVariant.Double),
    ("vertices", QVariant.Int),
    ("border_max_deviation_px", QVariant.Double),
    ("crosses_antimeridian", QVariant.Bool),
)


def _fields(spec):
    fields = QgsFields()
    for name, kind in spec:
        fields.append(QgsField(name, kind))
    return fields


class _RpcAsScene:
    """What :func:`.dem_layer.scene_window` needs of a scene (size and a model that
    localizes), for an RPC: its size, or the one the footprint uses without it
    (``2 * LINE_OFF + 1`` x ``2 * SAMP_OFF + 1``, as pbsensor's ``image_size``)."""

    def __init__(self, rpc):
        self.model = rpc
        self.n_rows, self.n_cols = (int(v) for v in (rpc.extent_rows, rpc.extent_cols))


def _window_source(source):
    """The scene (or an RPC seen as one) whose ground window of the DEM is read."""
    if hasattr(source, "model"):
        return source
    if hasattr(source, "extent_rows") and hasattr(source, "extent_cols"):
        return _RpcAsScene(source)
    return None


class Footprint(_Base):
    NAME = "footprint"
    TITLE = "Footprint"
    HELP = (
        "The ground footprint of a scene (or of a vendor RPC) as a polygon, at a constant "
        "height or on a DEM layer.  The border is bisected until every segment lies within "
        "the tolerance (pixels) of the true image border; a footprint crossing the "
        "antimeridian is a MultiPolygon cut at ±180°."
        + SCENE_HELP
        + "<p><b>RPC</b>: instead of a scene, a raster with RPC metadata or an RPC text file "
        "(_RPC.TXT, .RPB, RPC XML).</p><p><b>DEM</b>: any raster layer; only the window the "
        "scene sees is read.</p>" + EARTH_NOTE
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene(optional=True)
        self.addParameter(
            QgsProcessingParameterFile(
                "RPC", tr("or an RPC (raster or RPC text file)"), optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "HEIGHT",
                tr("Height (m; empty: the scene's reference height)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
                minValue=-1000.0,
                maxValue=10000.0,
            )
        )
        self.addParameter(QgsProcessingParameterRasterLayer("DEM", tr("DEM"), optional=True))
        self.addParameter(
            QgsProcessingParameterNumber(
                "TOLERANCE_PX",
                tr("Border tolerance (px)"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.05,
                minValue=1e-4,
                maxValue=100.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "OUTPUT", tr("Footprint"), QgsProcessing.TypeVectorPolygon
            )
        )

    def source(self, parameters, context):
        rpc_path = self.parameterAsFile(parameters, "RPC", context)
        scene_text = self.parameterAsString(parameters, "SCENE", context)
        if rpc_path and scene_text:
            raise QgsProcessingException(tr("Give a scene or an RPC, not both."))
        if rpc_path:
            from ._vendor.pbsensor.io.rpc_files import read_rpc

            try:
                return read_rpc(rpc_path)
            except Exception as exc:  # noqa: BLE001
                raise _fail(exc) from None
        if not scene_text:
            raise QgsProcessingException(tr("Give a scene (SCENE) or an RPC (RPC)."))
        return self.scene(parameters, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from . import ops

        source = self.source(parameters, context)
        h = None
        if parameters.get("HEIGHT") not in (None, ""):
            h = self.parameterAsDouble(parameters, "HEIGHT", context)
        dem_layer = self.parameterAsRasterLayer(parameters, "DEM", context)
        tol = self.parameterAsDouble(parameters, "TOLERANCE_PX", context)
        self.check(feedback, 0.1)
        dem = None
        if dem_layer is not None:
            from .dem_layer import dem_layer_sampler

            dem = self.call(feedback, dem_layer_sampler, dem_layer, _window_source(source))
            feedback.pushInfo(f"DEM {dem.__name__}")
        self.check(feedback, 0.3)
        geom, props = self.call(feedback, ops.footprint_geometry, source, h=h, dem=dem, tol_px=tol)
        self.check(feedback, 0.9)
        multi = QgsWkbTypes.isMultiType(geom.wkbType())
        fields = _fields(FOOTPRINT_FIELDS)
        from .layers import wgs84

        sink, dest = self.parameterAsSink(
            parameters,
            "OUTPUT",
            context,
            fields,
            QgsWkbTypes.MultiPolygon if multi else QgsWkbTypes.Polygon,
            wgs84(),
        )
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        f = QgsFeature(fields)
        f.setGeometry(geom)
        f.setAttributes([props.get(name) for name, _k in FOOTPRINT_FIELDS])
        sink.addFeature(f, QgsFeatureSink.FastInsert)
        feedback.pushInfo(
            f"{props.get('vertices')} vertices, border within "
            f"{props.get('border_max_deviation_px')} px"
        )
        from .layers import earth_note

        note = earth_note(source)
        if note:
            feedback.pushInfo(note)
        feedback.setProgress(100)
        return {"OUTPUT": dest}


# --------------------------------------------------------------------- localize points


class LocalizePoints(_Base):
    NAME = "localizepoints"
    TITLE = "Localize image points"
    HELP = (
        "Image points (a table or layer with row and column fields; pixel centres are "
        "integers, 0-based) to ground points: at a height field, a constant height, or on "
        "a DEM layer (the first intersection of each line of sight with the terrain, "
        "pbsensor's localize on a DEM; only the DEM window under the scene is read).  "
        "The output keeps every input attribute and adds lon_deg, lat_deg, h_m and ok "
        "(0 where the ray misses the Earth or the DEM has no height)." + SCENE_HELP + EARTH_NOTE
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene()
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                "INPUT", tr("Image points"), [QgsProcessing.TypeVector]
            )
        )
        self.addParameter(
            QgsProcessingParameterField(
                "ROW_FIELD",
                tr("Row field"),
                defaultValue="row",
                parentLayerParameterName="INPUT",
                optional=True,  # see _gcp_parameters
            )
        )
        self.addParameter(
            QgsProcessingParameterField(
                "COL_FIELD",
                tr("Column field"),
                defaultValue="col",
                parentLayerParameterName="INPUT",
                optional=True,  # see _gcp_parameters
            )
        )
        self.addParameter(
            QgsProcessingParameterField(
                "HEIGHT_FIELD",
                tr("Height field (m)"),
                parentLayerParameterName="INPUT",
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "HEIGHT",
                tr("Height (m) without a height field or DEM"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.0,
                minValue=-1000.0,
                maxValue=10000.0,
            )
        )
        self.addParameter(QgsProcessingParameterRasterLayer("DEM", tr("DEM"), optional=True))
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "OUTPUT", tr("Ground points"), QgsProcessing.TypeVectorPoint
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        import numpy as np

        from . import ops
        from .layers import wgs84

        scene = self.scene(parameters, context)
        src = self.parameterAsSource(parameters, "INPUT", context)
        if src is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, "INPUT"))
        rf = self.parameterAsString(parameters, "ROW_FIELD", context) or "row"
        cf = self.parameterAsString(parameters, "COL_FIELD", context) or "col"
        hf = self.parameterAsString(parameters, "HEIGHT_FIELD", context)
        h0 = self.parameterAsDouble(parameters, "HEIGHT", context)
        dem_layer = self.parameterAsRasterLayer(parameters, "DEM", context)
        feats = list(src.getFeatures())
        names = src.fields().names()
        for f in (rf, cf) + ((hf,) if hf else ()):
            if f not in names:
                raise QgsProcessingException(f"{src.sourceName()}: no field {f!r}")

        def number(feat, name):
            v = feat[name]
            try:
                x = float(str(v).replace(",", ".")) if isinstance(v, str) else float(v)
            except (TypeError, ValueError):
                raise QgsProcessingException(
                    f"{src.sourceName()}: feature {feat.id()}, field {name}: expected a "
                    f"number, got {v!r}"
                ) from None
            if not np.isfinite(x):
                raise QgsProcessingException(
                    f"{src.sourceName()}: feature {feat.id()}, field {name}: not finite"
                )
            return x

        row = np.array([number(f, rf) for f in feats], float)
        col = np.array([number(f, cf) for f in feats], float)
        h = np.array([number(f, hf) for f in feats], float) if hf else np.full(row.size, h0)
        self.check(feedback, 0.2)
        dem = None
        if dem_layer is not None:
            from .dem_layer import dem_layer_grid

            dem = self.call(feedback, dem_layer_grid, dem_layer, scene)
            self.check(feedback, 0.3)
        lon, lat, hh, ok = self.call(feedback, ops.localize, scene.model, row, col, h, dem)
        self.check(feedback, 0.8)
        fields = QgsFields(src.fields())
        for name, kind in (
            ("lon_deg", QVariant.Double),
            ("lat_deg", QVariant.Double),
            ("h_m", QVariant.Double),
            ("ok", QVariant.Int),
        ):
            if name not in names:
                fields.append(QgsField(name, kind))
        sink, dest = self.parameterAsSink(
            parameters, "OUTPUT", context, fields, QgsWkbTypes.Point, wgs84()
        )
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        for k, f in enumerate(feats):
            out = QgsFeature(fields)
            attrs = dict(zip(names, f.attributes()))
            attrs.update(
                lon_deg=float(lon[k]),
                lat_deg=float(lat[k]),
                h_m=float(hh[k]),
                ok=int(bool(ok[k])),
            )
            out.setAttributes([attrs.get(n) for n in fields.names()])
            if ok[k] or np.isfinite(lon[k]):
                out.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(float(lon[k]), float(lat[k]))))
            sink.addFeature(out, QgsFeatureSink.FastInsert)
        feedback.pushInfo(f"{int(ok.sum())} of {ok.size} points localized")
        feedback.setProgress(100)
        return {"OUTPUT": dest}


# ------------------------------------------------------------------ refine attitude


def _gcp_parameters(alg, layer_help):
    alg.addParameter(
        QgsProcessingParameterVectorLayer("GCPS", tr(layer_help), [QgsProcessing.TypeVectorPoint])
    )
    for key, label, default, optional in (
        ("ID_FIELD", "GCP id field", "id", True),
        # "optional" with a default: QGIS 3.22's field parameter refuses a missing value
        # even when it has a default (qgis_process, scripts); the default is used
        ("ROW_FIELD", "Row field", "row", True),
        ("COL_FIELD", "Column field", "col", True),
        ("HEIGHT_FIELD", "Height field (m; empty: the point's Z, else 0)", "h", True),
    ):
        alg.addParameter(
            QgsProcessingParameterField(
                key,
                tr(label),
                defaultValue=default,
                parentLayerParameterName="GCPS",
                optional=optional,
            )
        )


def _gcps(alg, parameters, context):
    from . import ops

    layer = alg.parameterAsVectorLayer(parameters, "GCPS", context)
    if layer is None:
        raise QgsProcessingException(alg.invalidSourceError(parameters, "GCPS"))
    args = [
        alg.parameterAsString(parameters, k, context) or None
        for k in ("ID_FIELD", "ROW_FIELD", "COL_FIELD", "HEIGHT_FIELD")
    ]
    try:
        return ops.gcps_of_layer(layer, *args, enabled_field="enabled")
    except Exception as exc:  # noqa: BLE001 - GcpError: one line
        raise _fail(exc) from None


RESIDUAL_FIELDS = (
    ("id", QVariant.String),
    ("row", QVariant.Double),
    ("col", QVariant.Double),
    ("status", QVariant.String),
    ("used", QVariant.Int),
    ("res_before_px", QVariant.Double),
    ("res_after_px", QVariant.Double),
    ("ground_before_m", QVariant.Double),
    ("ground_after_m", QVariant.Double),
)


class RefineAttitude(_Base):
    NAME = "refineattitude"
    TITLE = "Refine attitude from GCPs"
    HELP = (
        "Refines the roll and pitch of a scene from ground control points (a point layer "
        "of any CRS with row and column fields; an <code>enabled</code> 0/1 field switches "
        "points off) and writes the refined scene JSON and a residual layer.  Methods: "
        "pointwise (built-in solver when qpsolvers/OSQP are missing) and global (needs "
        "scipy).  Outliers are rejected by studentized residuals; the bound on the "
        "correction is the nominal attitude accuracy eta (µrad)." + SCENE_HELP
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene()
        _gcp_parameters(self, "GCPs (point layer)")
        self.addParameter(
            QgsProcessingParameterEnum(
                "METHOD", tr("Method"), options=["pointwise", "global"], defaultValue=0
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "ETA_URAD",
                tr("Attitude accuracy eta (µrad)"),
                QgsProcessingParameterNumber.Double,
                defaultValue=50.0,
                minValue=0.001,
                maxValue=1e5,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "DEGREE", tr("Polynomial degree"), defaultValue=3, minValue=0, maxValue=10
            )
        )
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", tr("Refined scene"), fileFilter="Scene JSON (*.json)"
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "RESIDUALS", tr("GCP residuals"), QgsProcessing.TypeVectorPoint, optional=True
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from . import core
        from ._vendor.pbsensor import refine_attitude, save_scene
        from .layers import wgs84

        scene = self.scene(parameters, context)
        gcps = _gcps(self, parameters, context)
        method = ["pointwise", "global"][self.parameterAsEnum(parameters, "METHOD", context)]
        problem = core.method_problem(method)
        if problem:
            raise QgsProcessingException(f"The {method} refinement {problem}")
        eta = self.parameterAsDouble(parameters, "ETA_URAD", context)
        degree = self.parameterAsInt(parameters, "DEGREE", context)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        feedback.pushInfo(f"{int(gcps.enabled.sum())} enabled GCPs of {len(gcps)}")

        def progress(fraction):
            feedback.setProgress(5.0 + 85.0 * float(fraction))
            return not feedback.isCanceled()

        try:
            ref = self.call(
                feedback,
                refine_attitude,
                scene,
                gcps,
                eta_urad=eta,
                degree=degree,
                method=method,
                progress=progress,
            )
        except QgsProcessingException as exc:
            if "above the bound" not in str(exc):
                raise
            from .results import bound_hint

            raise QgsProcessingException(str(exc) + bound_hint(scene, gcps)) from None
        self.check(feedback, 0.92)
        self.call(feedback, save_scene, ref.scene, out)
        result = {"OUTPUT": out}
        rep = ref.report
        if parameters.get("RESIDUALS") is not None:
            fields = _fields(RESIDUAL_FIELDS)
            sink, dest = self.parameterAsSink(
                parameters, "RESIDUALS", context, fields, QgsWkbTypes.Point, wgs84()
            )
            if sink is not None:
                index = {str(i): k for k, i in enumerate(gcps.id)}
                for k, gid in enumerate(rep.id):
                    j = index.get(str(gid))
                    f = QgsFeature(fields)
                    f.setAttributes(
                        [
                            str(gid),
                            float(rep.row[k]),
                            float(rep.col[k]),
                            str(rep.status[k]),
                            int(bool(rep.used[k])),
                            float(rep.image_residual_before_px[k]),
                            float(rep.image_residual_after_px[k]),
                            float(rep.ground_residual_before_m[k]),
                            float(rep.ground_residual_after_m[k]),
                        ]
                    )
                    if j is not None:
                        f.setGeometry(
                            QgsGeometry.fromPointXY(
                                QgsPointXY(float(gcps.lon_deg[j]), float(gcps.lat_deg[j]))
                            )
                        )
                    sink.addFeature(f, QgsFeatureSink.FastInsert)
                result["RESIDUALS"] = dest
        for w in getattr(rep, "warnings", ()) or ():
            feedback.reportError(str(w), fatalError=False)
        from .results import summary_text

        feedback.pushInfo(summary_text(ref))
        feedback.setProgress(100)
        return result


# ------------------------------------------------------------------------ refine RPC


class RefineRpc(_Base):
    NAME = "refinerpc"
    TITLE = "Refine vendor RPC from GCPs"
    HELP = (
        "Estimates an image-space bias correction (shift: 2 parameters, ≥ 1 GCP; affine: "
        "6 parameters, ≥ 3 GCPs) of a vendor RPC from GCPs (Grodecki & Dial 2003) and "
        "writes the refitted RPC as an _RPC.TXT file.  The RPC comes from a raster with "
        "RPC metadata or an RPC text file (_RPC.TXT, .RPB, RPC XML)."
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile("RPC", tr("RPC (raster or RPC text file)")))
        _gcp_parameters(self, "GCPs (point layer)")
        self.addParameter(
            QgsProcessingParameterEnum(
                "MODEL", tr("Correction"), options=["shift", "affine"], defaultValue=0
            )
        )
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", tr("Refined RPC"), fileFilter="RPC text (*_RPC.TXT *.TXT *.txt)"
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from ._vendor.pbsensor.io.rpc_files import read_rpc, write_rpc
        from ._vendor.pbsensor.refine.rpc_bias import refine_rpc

        path = self.parameterAsFile(parameters, "RPC", context)
        rpc = self.call(feedback, read_rpc, path)
        gcps = _gcps(self, parameters, context)
        on = gcps.enabled
        model = ["shift", "affine"][self.parameterAsEnum(parameters, "MODEL", context)]
        self.check(feedback, 0.3)
        new, report = self.call(
            feedback,
            refine_rpc,
            rpc,
            gcps.row[on],
            gcps.col[on],
            gcps.lon_deg[on],
            gcps.lat_deg[on],
            gcps.h[on],
            model,
            ids=list(gcps.id[on]),
            path=gcps.path,
        )
        self.check(feedback, 0.9)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        self.call(feedback, write_rpc, new, out, fmt="txt")
        for line in str(report).splitlines():
            feedback.pushInfo(line)
        feedback.setProgress(100)
        return {"OUTPUT": out}


# ------------------------------------------------------------------------ export RPC


class ExportRpc(_Base):
    NAME = "exportrpc"
    TITLE = "Export RPC"
    HELP = (
        "Fits an RPC (rational polynomial camera) to the scene's physical model over a "
        "height range and writes it as an _RPC.TXT file, and, if a GeoTIFF of the scene's "
        "size is given, into that raster's RPC metadata, so that GDAL and QGIS can "
        "orthorectify the image.  The fit's errors (ground→image, image→ground, pixels) "
        "are in the log." + SCENE_HELP
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene()
        for key, label, default in (
            ("HEIGHT_MIN", "Lowest height (m)", -500.0),
            ("HEIGHT_MAX", "Highest height (m)", 9000.0),
        ):
            self.addParameter(
                QgsProcessingParameterNumber(
                    key,
                    tr(label),
                    QgsProcessingParameterNumber.Double,
                    defaultValue=default,
                    minValue=-11000.0,
                    maxValue=20000.0,
                )
            )
        self.addParameter(
            QgsProcessingParameterFile(
                "RASTER",
                tr("Also write into this GeoTIFF (the scene's image)"),
                optional=True,
                fileFilter="GeoTIFF (*.tif *.tiff *.TIF *.TIFF)",
            )
        )
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", tr("RPC file"), fileFilter="RPC text (*_RPC.TXT *.TXT *.txt)"
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from ._vendor.pbsensor import fit_rpc
        from ._vendor.pbsensor.io.rpc_files import write_rpc, write_rpc_into_raster

        scene = self.scene(parameters, context)
        lo = self.parameterAsDouble(parameters, "HEIGHT_MIN", context)
        hi = self.parameterAsDouble(parameters, "HEIGHT_MAX", context)
        if not lo < hi:
            raise QgsProcessingException(
                f"the lowest height ({lo:g} m) must be below the highest ({hi:g} m)"
            )
        raster = self.parameterAsFile(parameters, "RASTER", context)
        self.check(feedback, 0.1)
        rpc, report = self.call(feedback, fit_rpc, scene, height_range=(lo, hi))
        self.check(feedback, 0.8)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        self.call(feedback, write_rpc, rpc, out, fmt="txt")
        if raster:
            self.call(feedback, write_rpc_into_raster, rpc, raster)
        feedback.pushInfo(str(report))
        feedback.setProgress(100)
        return {"OUTPUT": out, "G2I_MAX_PX": report.g2i_max_px, "I2G_MAX_PX": report.i2g_max_px}


# --------------------------------------------------------------- geolocation grid


class GeolocationGrid(_Base):
    NAME = "geolocationgrid"
    TITLE = "Geolocation grid"
    HELP = (
        "Writes GDAL geolocation arrays of the scene: a VRT of the image's size carrying "
        "GEOLOCATION metadata and <code>&lt;name&gt;_lonlat.tif</code> beside it (band 1 "
        "longitude, band 2 latitude, one node every STEP pixels), for "
        "<code>gdalwarp -geoloc</code>.  The bilinear interpolation error between nodes "
        "is measured and reported in pixels." + SCENE_HELP + EARTH_NOTE
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.add_scene()
        self.addParameter(
            QgsProcessingParameterNumber(
                "STEP", tr("Node spacing (px)"), defaultValue=32, minValue=1, maxValue=100000
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "HEIGHT",
                tr("Height (m; empty: the scene's reference height)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
                minValue=-1000.0,
                maxValue=10000.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterBoolean("LOAD", tr("Open the lon/lat grid"), defaultValue=False)
        )
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", tr("Geolocation VRT"), fileFilter="VRT (*.vrt)"
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from . import ops

        scene = self.scene(parameters, context)
        step = self.parameterAsInt(parameters, "STEP", context)
        h = None
        if parameters.get("HEIGHT") not in (None, ""):
            h = self.parameterAsDouble(parameters, "HEIGHT", context)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        self.check(feedback, 0.1)
        grid = self.call(feedback, ops.write_geolocation_gdal, scene, out, step=step, h=h)
        feedback.pushInfo(grid.report())
        feedback.setProgress(100)
        return {
            "OUTPUT": out,
            "LONLAT": os.path.splitext(out)[0] + "_lonlat.tif",
            "MAX_ERROR_PX": grid.max_error_px,
        }


# ------------------------------------------------------------------------ orthorectify


def raster_path(layer):
    """The file (or GDAL dataset name) of a GDAL raster layer, as GDAL opens it."""
    if layer.providerType() != "gdal":
        raise QgsProcessingException(
            f"{layer.name()}: a GDAL raster (file) is needed, not a '{layer.providerType()}' layer"
        )
    return layer.source().split("|")[0]


class Orthorectify(_Base):
    NAME = "orthorectify"
    TITLE = "Orthorectify"
    RESAMPLINGS = ("near", "bilinear", "cubic", "cubicspline", "lanczos", "average")
    HELP = (
        "Orthorectifies the raw image (a raster of the scene's size, rows along track) "
        "with GDAL's warper: through the vendor's RPC (RPC file, or the raster's own RPC "
        "metadata when neither a scene nor an RPC is given), or through an RPC fitted to "
        "the scene's physical model (about 1e-4 px over the DEM's heights).  With a DEM "
        "layer (a GDAL raster, heights above the ellipsoid) the terrain displacement is "
        "corrected; without it the image is put at the scene's reference height."
        + SCENE_HELP
        + "<p><b>Resolution</b>: the output pixel size in the target CRS's units (0: the "
        "ground sampling distance at the scene centre).  <b>Target CRS</b>: empty gives "
        "the UTM zone of the scene centre.  <b>COG</b> writes a Cloud Optimized "
        "GeoTIFF.  The input raster is never modified.</p>"
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterRasterLayer("INPUT", tr("Raw image")))
        self.add_scene(optional=True)
        self.addParameter(
            QgsProcessingParameterFile(
                "RPC", tr("or an RPC (raster or RPC text file)"), optional=True
            )
        )
        self.addParameter(QgsProcessingParameterRasterLayer("DEM", tr("DEM"), optional=True))
        self.addParameter(
            QgsProcessingParameterNumber(
                "RESOLUTION",
                tr("Resolution (target CRS units; 0: the scene's GSD)"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.0,
                minValue=0.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterCrs(
                "TARGET_CRS", tr("Target CRS (empty: UTM zone of the scene)"), optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterEnum(
                "RESAMPLING", tr("Resampling"), options=list(self.RESAMPLINGS), defaultValue=1
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "NODATA",
                tr("Output nodata value"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterBoolean("COG", tr("Cloud Optimized GeoTIFF"), defaultValue=False)
        )
        self.addParameter(QgsProcessingParameterRasterDestination("OUTPUT", tr("Orthoimage")))

    def source(self, parameters, context, image):
        from ._vendor.pbsensor.io.rpc_files import read_rpc

        rpc_path = self.parameterAsFile(parameters, "RPC", context)
        scene_text = self.parameterAsString(parameters, "SCENE", context)
        if rpc_path and scene_text:
            raise QgsProcessingException(tr("Give a scene or an RPC, not both."))
        if scene_text:
            return self.scene(parameters, context)
        try:
            return read_rpc(rpc_path or image)
        except Exception as exc:  # noqa: BLE001 - pbsensor's errors are one line
            if rpc_path:
                raise _fail(exc) from None
            raise QgsProcessingException(
                tr("Give a scene (SCENE) or an RPC (RPC): the raw image has no RPC ({})").format(
                    exc
                )
            ) from None

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from ._vendor.pbsensor.gis.ortho import orthorectify

        layer = self.parameterAsRasterLayer(parameters, "INPUT", context)
        if layer is None:
            raise QgsProcessingException(self.invalidRasterError(parameters, "INPUT"))
        image = raster_path(layer)
        source = self.source(parameters, context, image)
        dem_layer = self.parameterAsRasterLayer(parameters, "DEM", context)
        dem = None if dem_layer is None else raster_path(dem_layer)
        res = self.parameterAsDouble(parameters, "RESOLUTION", context) or None
        crs = None
        if parameters.get("TARGET_CRS") not in (None, ""):
            qcrs = self.parameterAsCrs(parameters, "TARGET_CRS", context)
            if qcrs.isValid():
                crs = qcrs.authid() or qcrs.toWkt()
        name = self.RESAMPLINGS[self.parameterAsEnum(parameters, "RESAMPLING", context)]
        nodata = self.parameterAsDouble(parameters, "NODATA", context)
        cog = self.parameterAsBool(parameters, "COG", context)
        out = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        self.check(feedback, 0.02)
        fit_note = None
        if dem_layer is not None and hasattr(source, "model"):
            # the RPC is fitted here over the heights of the DEM layer's window under the
            # scene (read through QGIS): pbsensor's own DEM height range reads the file
            # with rasterio and shapely, which a stock QGIS Python lacks; GDAL's warper
            # then reads the DEM itself (RPC_DEM)
            source, res, crs, fit_note = self.rpc_over_dem(feedback, source, dem_layer, res, crs)
        self.check(feedback, 0.05)
        feedback.pushInfo(tr("Warping with GDAL…"))

        def progress(complete, _message, _data):  # GDAL's callback: 0 stops the warp
            feedback.setProgress(5.0 + 95.0 * float(complete))
            return 0 if feedback.isCanceled() else 1

        try:
            rep = self.call(
                feedback,
                orthorectify,
                image,
                source,
                out,
                dem=dem,
                res=res,
                crs=crs,
                resampling=name,
                nodata=nodata,
                cog=cog,
                progress=progress,
            )
        except QgsProcessingException:
            if feedback.isCanceled():
                raise QgsProcessingException(tr("Cancelled.")) from None
            raise
        text = str(rep)
        if fit_note:
            text = text.replace("vendor RPC", fit_note)
        feedback.pushInfo(text)
        feedback.setProgress(100)
        return {"OUTPUT": out, "CRS": rep.crs, "RESOLUTION": rep.res}

    def rpc_over_dem(self, feedback, scene, dem_layer, res, crs):
        """``(rpc, res, crs, note)``: the scene's RPC fitted over the DEM layer's heights
        under the scene (margin as pbsensor's ``dem_height_range``: 10 %, at least 50 m;
        widened to the scene's reference height),
        and the default resolution and CRS that :func:`pbsensor.gis.ortho.orthorectify`
        takes from the scene centre at the scene's reference height."""
        import math

        from ._vendor.pbsensor import fit_rpc
        from ._vendor.pbsensor.gis._common import image_size, reference_height
        from ._vendor.pbsensor.gis.angles import view_angles
        from ._vendor.pbsensor.gis.ortho import utm_crs
        from .dem_layer import dem_layer_grid

        grid = self.call(feedback, dem_layer_grid, dem_layer, scene)
        zmin, zmax = self.call(feedback, grid.height_range)
        m = max(50.0, 0.1 * (zmax - zmin))
        model, h0 = scene.model, reference_height(scene)
        # a given range must hold the scene's working height (pbsensor's rule)
        lo, hi = min(zmin - m, h0), max(zmax + m, h0)
        self.check(feedback, 0.03)
        n_rows, n_cols = image_size(scene)
        rpc, rep = self.call(
            feedback, fit_rpc, scene, height_range=(lo, hi), n_rows=n_rows, n_cols=n_cols
        )
        rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
        if crs is None:
            lon_c, lat_c = model.localize(rc, cc, h0)
            if math.isfinite(lon_c) and math.isfinite(lat_c):
                crs = utm_crs(lon_c, lat_c)
        if res is None and crs is not None:
            from osgeo import osr  # reason: GDAL's bindings, always in QGIS's Python

            srs = osr.SpatialReference()
            srs.SetFromUserInput(str(crs))
            _, _, gsd_r, gsd_c = view_angles(model, rc, cc, h0)
            gsd = math.sqrt(gsd_r * gsd_c)
            res = round(gsd / 111320.0, 9) if srs.IsGeographic() else round(gsd, 3)
        note = (
            f"RPC fit of the exact model (max error {rep.g2i_max_px:.1e} px) over "
            f"{lo:.0f} .. {hi:.0f} m, the DEM layer's heights under the scene"
        )
        return rpc, res, crs, note


ALGORITHMS = (
    SceneFromProduct,
    Footprint,
    LocalizePoints,
    RefineAttitude,
    RefineRpc,
    ExportRpc,
    GeolocationGrid,
    Orthorectify,
)


class PbsensorProvider(QgsProcessingProvider):
    """Processing provider ``pbsensor`` of the Pushbroom Sensor plugin."""

    def id(self):
        return PROVIDER_ID

    def name(self):
        return tr("Pushbroom Sensor")

    def longName(self):  # noqa: N802
        from ._vendor.pbsensor import __version__

        return tr("Pushbroom Sensor (pbsensor {})").format(__version__)

    def icon(self):
        return QIcon(icon_path("icon.png"))

    def loadAlgorithms(self):  # noqa: N802
        for cls in ALGORITHMS:
            self.addAlgorithm(cls())
