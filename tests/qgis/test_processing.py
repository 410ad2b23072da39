"""The Processing provider ``pbsensor``: registered by the installed plugin, its
algorithms run in-process (as the Toolbox, the modeler and batch mode run them) and in
``qgis_process`` on the installed zip in a fresh profile, and give the library's
answers."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

ALGS = {
    "scenefromproduct",
    "footprint",
    "localizepoints",
    "refineattitude",
    "refinerpc",
    "exportrpc",
    "geolocationgrid",
    "orthorectify",
}


def registry():
    from qgis.core import QgsApplication

    return QgsApplication.processingRegistry()


def feedback_recorder():
    """A QgsProcessingFeedback that keeps what the algorithm reports."""
    from qgis.core import QgsProcessingFeedback

    class Recorder(QgsProcessingFeedback):
        def __init__(self):
            super().__init__()
            self.errors, self.infos, self.progress = [], [], []
            self.progressChanged.connect(self.progress.append)

        def reportError(self, error, fatalError=False):  # noqa: N802, N803
            self.errors.append(error)

        def pushInfo(self, info):  # noqa: N802
            self.infos.append(info)

    return Recorder()


def run(alg_id, params, *, cancel=False):
    from qgis.core import QgsProcessingContext, QgsProject

    alg = registry().algorithmById(alg_id)
    assert alg is not None, alg_id
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    feedback = feedback_recorder()
    if cancel:
        feedback.cancel()
    ok_params, why = alg.checkParameterValues(params, context)
    assert ok_params, why
    results, ok = alg.run(params, context, feedback)
    return results, ok, feedback, context


def test_provider_registered_with_every_algorithm(installed):
    p = registry().providerById("pbsensor")
    assert p is not None and p.name() == "Pushbroom Sensor"
    ids = {a.name() for a in p.algorithms()}
    assert ids == ALGS
    for a in p.algorithms():
        assert a.id() == f"pbsensor:{a.name()}"
        assert len(a.shortHelpString()) > 80, a.id()
        names = [d.name() for d in a.parameterDefinitions()]
        assert "OUTPUT" in names, a.id()
        if a.name() != "refinerpc":
            assert "SCENE" in names, a.id()
        # every parameter can be given as a string (batch mode / modeler / qgis_process)
        for d in a.parameterDefinitions():
            assert d.type() and d.description(), (a.id(), d.name())


def test_unload_removes_provider_and_start_brings_it_back(installed):
    import qgis.utils
    from conftest import PLUGIN, alias_vendored_core

    assert qgis.utils.unloadPlugin(PLUGIN)
    assert registry().providerById("pbsensor") is None
    assert qgis.utils.loadPlugin(PLUGIN) and qgis.utils.startPlugin(PLUGIN)
    alias_vendored_core()
    assert registry().providerById("pbsensor") is not None


def test_footprint_algorithm_equals_library(installed, small_scene_doc, tmp_path):
    from qgis.core import QgsGeometry, QgsVectorLayer

    import pbsensor
    from pbsensor.gis.footprint import footprint_feature
    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    sfile = tmp_path / "s.json"
    pbsensor.save_scene(scene, sfile)
    out = str(tmp_path / "fp.gpkg")
    res, ok, _fb, _ctx = run(
        "pbsensor:footprint", {"SCENE": str(sfile), "HEIGHT": 300.0, "OUTPUT": out}
    )
    assert ok
    layer = QgsVectorLayer(res["OUTPUT"], "fp", "ogr")
    feats = list(layer.getFeatures())
    assert len(feats) == 1 and layer.crs().authid() == "EPSG:4326"
    want = footprint_feature(scene, h=300.0)
    ref = QgsGeometry.fromPolygonXY(
        [
            [
                __import__("qgis.core").core.QgsPointXY(x, y)
                for x, y in want["geometry"]["coordinates"][0]
            ]
        ]
    )
    got = feats[0].geometry()
    a = np.array([(p.x(), p.y()) for p in got.asPolygon()[0]])
    b = np.array(want["geometry"]["coordinates"][0])
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-7
    assert got.isGeosEqual(ref) or got.symDifference(ref).area() < 1e-14
    f = feats[0]
    assert f["rows"] == 2000 and f["cols"] == 1500 and f["height_m"] == 300.0
    assert f["vertices"] == want["properties"]["vertices"]


def test_footprint_across_the_antimeridian_is_cut(installed, small_scene_doc):
    from pbsensor.gis.footprint import footprint_feature
    from pbsensor.io.scene import scene_from_dict
    from pushbroom_qgis import ops

    doc = json.loads(json.dumps(small_scene_doc))
    # the node longitude puts the scene on 180° (found by localizing its centre)
    scene = scene_from_dict(doc)
    lon_c, _ = scene.model.localize(1000.0, 750.0, 0.0)
    doc["orbit"]["node_lon_deg"] = 30.0 + (180.0 - float(lon_c))
    scene = scene_from_dict(doc)
    want = footprint_feature(scene)
    assert want["geometry"]["type"] == "MultiPolygon"
    geom, props = ops.footprint_geometry(scene)
    assert geom.isMultipart() and props["crosses_antimeridian"]
    got = geom.asMultiPolygon()
    assert len(got) == len(want["geometry"]["coordinates"])
    for g, w in zip(
        sorted(got, key=lambda p: p[0][0].x()),
        sorted(want["geometry"]["coordinates"], key=lambda p: p[0][0][0]),
    ):
        a = np.array([(p.x(), p.y()) for p in g[0]])
        assert np.abs(a).max() <= 180.0
        # same ring (the start vertex of a cut ring may differ): same vertex set
        aw = np.array(w[0])
        assert a.shape == aw.shape
        assert {tuple(v) for v in np.round(a, 7)} == {tuple(v) for v in np.round(aw, 7)}


def test_cancelled_algorithm_stops_with_a_message(installed):
    from qgis.core import QgsProcessingException

    # QgsProcessingAlgorithm.run reports the exception through the feedback, as the
    # Toolbox dialog and qgis_process show it
    res, ok, fb, _ = run("pbsensor:footprint", {"SCENE": "demo", "OUTPUT": "memory:"}, cancel=True)
    assert not ok and fb.errors == ["Cancelled."]
    del QgsProcessingException


def test_bad_scene_is_one_line_processing_error(installed, tmp_path):
    from qgis.core import QgsProcessingException

    res, ok, fb, _ = run(
        "pbsensor:footprint", {"SCENE": str(tmp_path / "no.json"), "OUTPUT": "memory:"}
    )
    assert not ok and len(fb.errors) == 1
    assert "no.json: no such file" in fb.errors[0] and "\n" not in fb.errors[0]
    del QgsProcessingException


def points_layer(rows, cols, extra=None):
    from qgis.core import QgsFeature, QgsField, QgsVectorLayer
    from qgis.PyQt.QtCore import QVariant

    layer = QgsVectorLayer("None", "pts", "memory")
    pr = layer.dataProvider()
    pr.addAttributes([QgsField("row", QVariant.Double), QgsField("col", QVariant.Double)])
    layer.updateFields()
    feats = []
    for r, c in zip(rows, cols):
        f = QgsFeature(layer.fields())
        f.setAttributes([float(r), float(c)])
        feats.append(f)
    pr.addFeatures(feats)
    return layer


def test_localize_points_equals_model(installed, small_scene_doc):
    from qgis.core import QgsProject

    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    rows, cols = np.array([0.0, 500.5, 1999.0]), np.array([0.0, 700.25, 1499.0])
    layer = points_layer(rows, cols)
    QgsProject.instance().addMapLayer(layer)
    doc = Path(os.environ.get("TMPDIR", "/tmp")) / f"pbs-{os.getpid()}-scene.json"
    import pbsensor

    pbsensor.save_scene(scene, doc)
    try:
        res, ok, _fb, ctx = run(
            "pbsensor:localizepoints",
            {"SCENE": str(doc), "INPUT": layer.id(), "HEIGHT": 250.0, "OUTPUT": "memory:"},
        )
    finally:
        doc.unlink()
    out = ctx.getMapLayer(res["OUTPUT"])
    feats = sorted(out.getFeatures(), key=lambda f: f["row"])
    lon, lat = scene.model.localize(rows, cols, 250.0)
    np.testing.assert_allclose([f["lon_deg"] for f in feats], lon, atol=1e-12, rtol=0)
    np.testing.assert_allclose([f["lat_deg"] for f in feats], lat, atol=1e-12, rtol=0)
    assert [f["ok"] for f in feats] == [1, 1, 1]
    assert feats[1].geometry().asPoint().x() == pytest.approx(lon[1], abs=1e-12)


def gcp_memory_layer(truth, crs="EPSG:4326"):
    from qgis.core import QgsFeature, QgsField, QgsGeometry, QgsPointXY, QgsVectorLayer
    from qgis.PyQt.QtCore import QVariant

    layer = QgsVectorLayer(f"Point?crs={crs}", "gcps", "memory")
    pr = layer.dataProvider()
    pr.addAttributes(
        [QgsField("id", QVariant.String)]
        + [QgsField(k, QVariant.Double) for k in ("row", "col", "h")]
    )
    layer.updateFields()
    feats = []
    for k in range(len(truth["id"])):
        f = QgsFeature(layer.fields())
        f.setAttributes(
            [truth["id"][k], float(truth["row"][k]), float(truth["col"][k]), float(truth["h"][k])]
        )
        f.setGeometry(
            QgsGeometry.fromPointXY(QgsPointXY(float(truth["lon"][k]), float(truth["lat"][k])))
        )
        feats.append(f)
    pr.addFeatures(feats)
    return layer


def test_refine_attitude_algorithm_equals_library(installed, truth, tmp_path):
    from qgis.core import QgsProject

    import pbsensor

    layer = gcp_memory_layer(truth)
    QgsProject.instance().addMapLayer(layer)
    sfile = tmp_path / "s.json"
    pbsensor.save_scene(truth["scene"], sfile)
    out = tmp_path / "refined.json"
    res, ok, _fb, ctx = run(
        "pbsensor:refineattitude",
        {
            "SCENE": str(sfile),
            "GCPS": layer.id(),
            "METHOD": 0,
            "ETA_URAD": 50.0,
            "DEGREE": 3,
            "OUTPUT": str(out),
            "RESIDUALS": "memory:",
        },
    )
    assert ok and out.is_file()
    got = pbsensor.load_scene(out)
    g = pbsensor.GcpSet.from_arrays(
        truth["id"], truth["row"], truth["col"], truth["lon"], truth["lat"], truth["h"]
    )
    want = pbsensor.refine_attitude(truth["scene"], g, eta_urad=50.0, degree=3)
    np.testing.assert_allclose(
        got.model.attitude.roll, want.scene.model.attitude.roll, atol=1e-12, rtol=0
    )
    res_layer = ctx.getMapLayer(res["RESIDUALS"])
    assert res_layer.featureCount() == len(truth["id"])
    after = {f["id"]: f["res_after_px"] for f in res_layer.getFeatures()}
    np.testing.assert_allclose(
        [after[i] for i in want.report.id],
        want.report.image_residual_after_px,
        atol=1e-9,
        rtol=0,
    )


def test_refine_rpc_algorithm_recovers_a_shift(installed, small_scene_doc, tmp_path):
    from qgis.core import QgsProject

    import pbsensor
    from pbsensor.io.rpc_files import read_rpc, write_rpc
    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    rpc, _ = pbsensor.fit_rpc(scene, height_range=(-100.0, 1000.0))
    path = tmp_path / "v_RPC.TXT"
    write_rpc(rpc, path)
    r = np.array([100.0, 900.0, 1800.0, 400.0])
    c = np.array([200.0, 1200.0, 600.0, 1400.0])
    lon, lat = rpc.localize(r, c, 100.0)
    truth = {
        "id": ["a", "b", "c", "d"],
        "row": r + 2.0,
        "col": c - 1.0,
        "h": np.full(4, 100.0),
        "lon": lon,
        "lat": lat,
    }
    layer = gcp_memory_layer(truth)
    QgsProject.instance().addMapLayer(layer)
    out = tmp_path / "refined_RPC.TXT"
    res, ok, fb, _ = run(
        "pbsensor:refinerpc", {"RPC": str(path), "GCPS": layer.id(), "MODEL": 0, "OUTPUT": str(out)}
    )
    assert ok
    new = read_rpc(out)
    rr, cc = new.project(lon, lat, 100.0)
    np.testing.assert_allclose(rr, r + 2.0, atol=1e-3)
    np.testing.assert_allclose(cc, c - 1.0, atol=1e-3)


# ------------------------------------------------------------------------ qgis_process


def qgis_process():
    """Debian's /usr/bin/qgis_process is a wrapper that adds $QGIS_OPTS from
    /etc/default/qgis (--noversioncheck, which qgis_process refuses): run the binary."""
    exe = shutil.which("qgis_process")
    if exe is None:
        pytest.fail("no qgis_process: `make setup` installs Debian's qgis package")
    return exe + ".bin" if os.path.exists(exe + ".bin") else exe


@pytest.fixture(scope="module")
def fresh_profile(tmp_path_factory):
    """A new QGIS profile folder with the plugin installed from a freshly built zip
    (build_plugin.py --install) and enabled (`qgis_process plugins enable`)."""
    base = tmp_path_factory.mktemp("qgis_process_profile")
    plugins = base / "profiles" / "default" / "python" / "plugins"
    res = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "build_plugin.py"),
            "-o",
            str(base / "dist"),
            "--install",
            str(plugins),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(QT_QPA_PLATFORM="offscreen", QGIS_CUSTOM_CONFIG_PATH=str(base))
    env["PATH"] = os.pathsep.join(
        p for p in env.get("PATH", "").split(os.pathsep) if ".venv" not in p
    )
    out = subprocess.run(
        [qgis_process(), "plugins", "enable", "pushbroom_qgis"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return base, env


def qp_run(env, *args):
    res = subprocess.run(
        [qgis_process(), "--json", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        cwd=env["QGIS_CUSTOM_CONFIG_PATH"],
    )
    return res


def test_qgis_process_lists_the_provider(fresh_profile):
    _base, env = fresh_profile
    res = subprocess.run(
        [qgis_process(), "list"], capture_output=True, text=True, env=env, timeout=300
    )
    assert res.returncode == 0, res.stderr
    listed = {
        line.strip().split()[0].split(":")[1]
        for line in res.stdout.splitlines()
        if line.strip().startswith("pbsensor:")
    }
    assert listed == ALGS
    h = subprocess.run(
        [qgis_process(), "help", "pbsensor:footprint"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert h.returncode == 0 and "SCENE" in h.stdout and "OUTPUT" in h.stdout


def test_qgis_process_footprint_on_the_installed_zip(fresh_profile, small_scene_doc, tmp_path):
    from qgis.core import QgsVectorLayer

    import pbsensor
    from pbsensor.gis.footprint import footprint_feature
    from pbsensor.io.scene import scene_from_dict

    _base, env = fresh_profile
    scene = scene_from_dict(small_scene_doc)
    sfile = tmp_path / "s.json"
    pbsensor.save_scene(scene, sfile)
    out = tmp_path / "fp.gpkg"
    res = qp_run(env, "run", "pbsensor:footprint", "--", f"SCENE={sfile}", f"OUTPUT={out}")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    doc = json.loads(res.stdout)
    assert doc["results"]["OUTPUT"] == str(out)
    # Debian's system Python (qgis_process) has no shapely 2: the footprint was built by
    # the plugin's QgsGeometry path, and equals the library's (shapely, this process)
    layer = QgsVectorLayer(str(out), "fp", "ogr")
    feats = list(layer.getFeatures())
    assert len(feats) == 1
    a = np.array([(p.x(), p.y()) for p in feats[0].geometry().asPolygon()[0]])
    b = np.array(footprint_feature(scene)["geometry"]["coordinates"][0])
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-7
    del layer


def test_qgis_process_exportrpc_and_geolocationgrid(fresh_profile, small_scene_doc, tmp_path):
    from osgeo import gdal

    import pbsensor
    from pbsensor.io.rpc_files import read_rpc
    from pbsensor.io.scene import scene_from_dict

    _base, env = fresh_profile
    scene = scene_from_dict(small_scene_doc)
    sfile = tmp_path / "s.json"
    pbsensor.save_scene(scene, sfile)
    out = tmp_path / "s_RPC.TXT"
    res = qp_run(
        env,
        "run",
        "pbsensor:exportrpc",
        "--",
        f"SCENE={sfile}",
        "HEIGHT_MIN=-100",
        "HEIGHT_MAX=1500",
        f"OUTPUT={out}",
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    rpc = read_rpc(out)
    want, _ = pbsensor.fit_rpc(scene, height_range=(-100.0, 1500.0))
    r, c = np.array([10.0, 1000.0, 1990.0]), np.array([5.0, 700.0, 1490.0])
    lon, lat = scene.model.localize(r, c, 500.0)
    rr, cc = rpc.project(lon, lat, 500.0)
    assert np.abs(rr - r).max() < 1e-2 and np.abs(cc - c).max() < 1e-2
    assert json.loads(res.stdout)["results"]["G2I_MAX_PX"] < 1e-2
    vrt = tmp_path / "g.vrt"
    res = qp_run(
        env, "run", "pbsensor:geolocationgrid", "--", f"SCENE={sfile}", "STEP=100", f"OUTPUT={vrt}"
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    tif = tmp_path / "g_lonlat.tif"
    ds = gdal.Open(str(tif))
    lon_g, lat_g = ds.GetRasterBand(1).ReadAsArray(), ds.GetRasterBand(2).ReadAsArray()
    ds = None
    rows = np.arange(lon_g.shape[0]) * 100.0  # pbsensor's nodes: 0, step, 2 step...
    cols = np.arange(lon_g.shape[1]) * 100.0
    h0 = pbsensor.gis.rpc_fit.reference_height(scene)
    lon_m, lat_m = scene.model.localize(rows[:, None] * 1.0, cols[None, :] * 1.0, h0)
    np.testing.assert_allclose(lon_g, lon_m, atol=1e-9, rtol=0)
    np.testing.assert_allclose(lat_g, lat_m, atol=1e-9, rtol=0)
    md = gdal.Open(str(vrt)).GetMetadata("GEOLOCATION")
    assert md["X_DATASET"] == str(tif.resolve()) and md["PIXEL_STEP"] == "100"


def test_qgis_process_error_is_one_line(fresh_profile, tmp_path):
    _base, env = fresh_profile
    res = qp_run(
        env,
        "run",
        "pbsensor:footprint",
        "--",
        f"SCENE={tmp_path / 'missing.json'}",
        f"OUTPUT={tmp_path / 'x.gpkg'}",
    )
    assert "missing.json: no such file" in res.stdout + res.stderr
    assert "Traceback" not in res.stdout + res.stderr
    assert not (tmp_path / "x.gpkg").exists()


def test_algorithms_chain_in_a_graphical_model(installed, small_scene_doc, tmp_path):
    # what the modeler builds: scenefromproduct's OUTPUT feeds footprint's SCENE
    from qgis.core import (
        QgsProcessingContext,
        QgsProcessingModelAlgorithm,
        QgsProcessingModelChildAlgorithm,
        QgsProcessingModelChildParameterSource,
        QgsProcessingModelOutput,
        QgsProcessingModelParameter,
        QgsProcessingParameterFile,
        QgsProject,
        QgsVectorLayer,
    )

    import pbsensor
    from pbsensor.gis.footprint import footprint_feature
    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    sfile = tmp_path / "in.json"
    pbsensor.save_scene(scene, sfile)
    model = QgsProcessingModelAlgorithm("chain", "tests")
    model.addModelParameter(
        QgsProcessingParameterFile("product", "product"), QgsProcessingModelParameter("product")
    )
    a = QgsProcessingModelChildAlgorithm("pbsensor:scenefromproduct")
    a.setChildId("scene")
    a.addParameterSources(
        "SCENE", [QgsProcessingModelChildParameterSource.fromModelParameter("product")]
    )
    a.addParameterSources(
        "OUTPUT", [QgsProcessingModelChildParameterSource.fromStaticValue(str(tmp_path / "s.json"))]
    )
    model.addChildAlgorithm(a)
    b = QgsProcessingModelChildAlgorithm("pbsensor:footprint")
    b.setChildId("fp")
    b.addParameterSources(
        "SCENE", [QgsProcessingModelChildParameterSource.fromChildOutput("scene", "OUTPUT")]
    )
    b.addParameterSources("HEIGHT", [QgsProcessingModelChildParameterSource.fromStaticValue(50.0)])
    out = QgsProcessingModelOutput("footprint")
    out.setChildId("fp")
    out.setChildOutputName("OUTPUT")
    b.setModelOutputs({"footprint": out})
    model.addChildAlgorithm(b)
    model.updateDestinationParameters()
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    dest = str(tmp_path / "fp.gpkg")
    fb = feedback_recorder()
    res, ok = model.run({"product": str(sfile), "fp:footprint": dest}, context, fb)
    assert ok, fb.errors
    layer = QgsVectorLayer(dest, "fp", "ogr")
    a_ = np.array([(p.x(), p.y()) for p in next(layer.getFeatures()).geometry().asPolygon()[0]])
    b_ = np.array(footprint_feature(scene, h=50.0)["geometry"]["coordinates"][0])
    assert a_.shape == b_.shape and np.abs(a_ - b_).max() <= 1e-7


def test_batch_of_scenes_through_one_algorithm_instance(installed, small_scene_doc, tmp_path):
    # batch mode runs createInstance() copies with one parameter set per row
    from qgis.core import QgsProcessingContext

    import pbsensor
    from pbsensor.io.rpc_files import read_rpc
    from pbsensor.io.scene import scene_from_dict

    alg = registry().algorithmById("pbsensor:exportrpc")
    outs = []
    for k, alt in enumerate((600e3, 700e3)):
        doc = json.loads(json.dumps(small_scene_doc))
        doc["orbit"]["altitude_m"] = alt
        f = tmp_path / f"s{k}.json"
        pbsensor.save_scene(scene_from_dict(doc), f)
        inst = alg.createInstance()
        inst.initAlgorithm()
        out = tmp_path / f"s{k}_RPC.TXT"
        res, ok = inst.run(
            {"SCENE": str(f), "HEIGHT_MIN": 0.0, "HEIGHT_MAX": 1000.0, "OUTPUT": str(out)},
            QgsProcessingContext(),
            feedback_recorder(),
        )
        assert ok and res["OUTPUT"] == str(out)
        outs.append(read_rpc(out))
    assert outs[0].lat_off != outs[1].lat_off or outs[0].lat_scale != outs[1].lat_scale


def test_footprint_of_an_rpc_on_a_dem_reads_only_its_window(installed, small_scene_doc, tmp_path):
    from qgis.core import QgsProject, QgsRasterLayer, QgsVectorLayer
    from test_gcp_picking import plane_dem

    import pbsensor
    from pbsensor.io.rpc_files import write_rpc
    from pbsensor.io.scene import scene_from_dict
    from pushbroom_qgis.dem_layer import scene_window
    from pushbroom_qgis.processing_provider import _window_source

    scene = scene_from_dict(small_scene_doc)
    rpc, _ = pbsensor.fit_rpc(scene, height_range=(-100.0, 3000.0))
    rfile = tmp_path / "v_RPC.TXT"
    write_rpc(rpc, rfile)
    lon, lat = scene.model.localize(1000.0, 750.0, 0.0)
    plane_dem(tmp_path / "dem.tif", lon - 1.0, lat - 1.0, lon + 1.0, lat + 1.0)
    dem = QgsRasterLayer(str(tmp_path / "dem.tif"), "dem")
    QgsProject.instance().addMapLayer(dem)
    window = scene_window(dem, _window_source(pbsensor.io.rpc_files.read_rpc(rfile)))
    assert window is not None and window[2] * window[3] < 0.1 * dem.width() * dem.height()
    out = str(tmp_path / "fp.gpkg")
    res, ok, fb, _ = run("pbsensor:footprint", {"RPC": str(rfile), "DEM": dem.id(), "OUTPUT": out})
    assert ok, fb.errors
    f = next(QgsVectorLayer(out, "fp", "ogr").getFeatures())
    assert f["dem"] and f["rows"] == scene.n_rows


def test_refine_far_gcps_get_the_hint_in_processing(installed, truth, tmp_path):
    from qgis.core import QgsProject

    import pbsensor

    far = dict(truth)
    far["lon"] = truth["lon"] + 0.2
    layer = gcp_memory_layer(far)
    QgsProject.instance().addMapLayer(layer)
    sfile = tmp_path / "s.json"
    pbsensor.save_scene(truth["scene"], sfile)
    res, ok, fb, _ = run(
        "pbsensor:refineattitude",
        {"SCENE": str(sfile), "GCPS": layer.id(), "OUTPUT": str(tmp_path / "o.json")},
    )
    assert not ok and len(fb.errors) == 1
    assert "above the bound" in fb.errors[0] and "from where the scene sees them" in fb.errors[0]
    assert not (tmp_path / "o.json").exists()


def test_library_warnings_reach_the_algorithm_log(installed, small_scene_doc, tmp_path):
    import pbsensor
    from pbsensor.io.rpc_files import write_rpc
    from pbsensor.io.scene import scene_from_dict

    rpc, _ = pbsensor.fit_rpc(scene_from_dict(small_scene_doc), height_range=(0.0, 1000.0))
    rfile = tmp_path / "v_RPC.TXT"  # an _RPC.TXT carries no image size
    write_rpc(rpc, rfile)
    res, ok, fb, _ = run("pbsensor:footprint", {"RPC": str(rfile), "OUTPUT": "memory:"})
    assert ok
    assert any("does not give the image size" in e and "size=" not in e for e in fb.errors)


def shared_products():
    """The real product metadata of shared/data/real_metadata (read from there), found as
    tests/_shared.py finds it."""
    for cand in (os.environ.get("PBSENSOR_SHARED"), ROOT.parent / "shared", "/work/shared"):
        d = Path(cand or "") / "data" / "real_metadata"
        if cand and d.is_dir():
            return d
    pytest.fail("shared/data/real_metadata not found; set PBSENSOR_SHARED")


def test_qgis_process_on_a_real_product(fresh_profile, tmp_path):
    # the scene input goes through pbsensor.load_scene: a SPOT 6 DIMAP V2 product file
    from qgis.core import QgsVectorLayer

    import pbsensor
    from pbsensor.gis.footprint import footprint_feature

    _base, env = fresh_profile
    product = shared_products() / "dimap_v2" / "SPOT6.XML"
    out = tmp_path / "spot6.gpkg"
    res = qp_run(env, "run", "pbsensor:footprint", "--", f"SCENE={product}", f"OUTPUT={out}")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    want = footprint_feature(pbsensor.load_scene(product))
    f = next(QgsVectorLayer(str(out), "fp", "ogr").getFeatures())
    a = np.array([(p.x(), p.y()) for p in f.geometry().asPolygon()[0]])
    b = np.array(want["geometry"]["coordinates"][0])
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-7
    assert f["rows"] == want["properties"]["rows"] and f["cols"] == want["properties"]["cols"]
    js = tmp_path / "spot6.json"
    res = qp_run(env, "run", "pbsensor:scenefromproduct", "--", f"SCENE={product}", f"OUTPUT={js}")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    again = pbsensor.load_scene(js)
    r, c = np.array([0.0, 1000.0]), np.array([0.0, 2000.0])
    lon1, lat1 = again.model.localize(r, c, 100.0)
    lon2, lat2 = pbsensor.load_scene(product).model.localize(r, c, 100.0)
    np.testing.assert_allclose(lon1, lon2, atol=1e-12, rtol=0)
    np.testing.assert_allclose(lat1, lat2, atol=1e-12, rtol=0)


def test_scene_dialog_opens_a_real_product(plugin, tmp_path):
    import pbsensor
    from pushbroom_qgis.scene_dialog import SceneDialog

    product = shared_products() / "worldview" / "wv_test1.xml"
    d = SceneDialog()
    assert d.load_file(str(product)), d.messages()
    assert any("vendor product" in m for m in d.messages())
    d.accept()
    scene = d.scene()
    assert scene is not None, d.messages()
    want = pbsensor.load_scene(product)
    r, c = np.array([0.0, 500.0]), np.array([0.0, 800.0])
    np.testing.assert_allclose(
        scene.model.localize(r, c, 0.0), want.model.localize(r, c, 0.0), atol=1e-12, rtol=0
    )


def test_a_product_scene_is_saved_in_the_project(plugin, tmp_path):
    from qgis.core import QgsProject

    import pbsensor

    product = pbsensor.load_scene(shared_products() / "dimap_v2" / "SPOT6.XML")
    plugin.set_scene(product)
    path = str(tmp_path / "p.qgz")
    project = QgsProject.instance()
    assert project.write(path)
    project.clear()
    assert plugin.scene is None
    assert project.read(path)
    r, c = np.array([10.0, 3000.0]), np.array([20.0, 4000.0])
    np.testing.assert_allclose(
        plugin.scene.model.localize(r, c, 50.0), product.model.localize(r, c, 50.0), atol=1e-12
    )
