"""Without shapely, scipy and rasterio (Debian's python3-qgis brings numpy and pyproj,
not these), the plugin loads, says once what is missing (scipy) with the install hint of
this platform, draws footprints (QgsGeometry, no shapely) equal to the library's, offers
only the pointwise refinement (global and bundle disabled, with the reason) and runs it.  Without
rasterio alone nothing is missing: a DEM footprint reads the raster layer through QGIS
and equals the library's (rasterio) footprint.  Fresh QGIS processes with the modules
blocked from import, the plugin loaded from the built zip."""

import json
import subprocess
import sys

from test_gcp_refine import write_csv

#: the start shared by both subprocess scripts: QGIS offscreen with the stub iface,
#: the plugin loaded from `plugins` as QGIS starts it
START_QGIS = r"""
# pytest-qgis's iface stub (as the in-process suite uses); imported before the
# QgsApplication exists, as pytest loads it, or its slot signatures do not resolve
from pytest_qgis.mock_qgis_classes import MockMessageBar
from pytest_qgis.qgis_interface import QgisInterface
from qgis.core import Qgis, QgsApplication, QgsProject, QgsRasterLayer
app = QgsApplication([], False)   # as the suite runs (qgis_gui_enabled = false)
app.initQgis()
sys.path.insert(0, plugins)
from qgis.gui import QgsMapCanvas
from qgis.PyQt.QtWidgets import QMainWindow
win = QMainWindow()
bar = MockMessageBar()
iface = QgisInterface(QgsMapCanvas(win), bar, win)
import qgis.utils
qgis.utils.iface = iface
import pushbroom_qgis
plugin = pushbroom_qgis.classFactory(iface)
plugin.initGui()                       # as QGIS starts a plugin
from pushbroom_qgis._vendor import pbsensor
import pushbroom_qgis._vendor.pbsensor.io.gcps
assert pbsensor.__file__.startswith(plugins), pbsensor.__file__
assert "pbsensor" not in sys.modules  # never a top-level pbsensor
from pushbroom_qgis import core
"""

SCRIPT = (
    r"""
import json, os, sys
for m in ("shapely", "scipy", "rasterio"):
    sys.modules[m] = None   # import fails, as when not installed
plugins, scene_file, gcp_file, kepler_file = sys.argv[1:5]
"""
    + START_QGIS
    + r"""
out = {"load_warnings": list(bar.get_messages(Qgis.Warning)),
       "footprint_tooltip": plugin.actions["footprint"].toolTip(),
       "footprint_enabled": plugin.actions["footprint"].isEnabled(),
       "hint": core.install_hint(["scipy"])}
bar.clear_messages()
plugin.set_scene(pbsensor.load_scene(scene_file))
plugin.actions["footprint"].trigger()
out["footprint_dialog"] = "footprint" in plugin.dialogs
layer = plugin.add_footprint(zoom=False)
out["footprint_errors"] = list(bar.get_messages(Qgis.Critical))
out["footprint_wkb"] = None if layer is None else bytes(
    next(layer.getFeatures()).geometry().asWkb()).hex()
bar.clear_messages()
g = plugin.gcp_dialog()
assert g.load_file(gcp_file)
plugin.actions["refine"].trigger()
rd = plugin.dialogs["refine"]
out["available"] = rd.available()
out["problems"] = rd.problems
out["can_choose_global"] = rd.set_method("global")
task = plugin.refine(method="global")   # refused before any task starts
out["global_task"] = task is not None
out["global_errors"] = list(bar.get_messages(Qgis.Critical))
# bundle on a scene whose platform supports it: refused for scipy, not for the platform
plugin.set_scene(pbsensor.load_scene(kepler_file))
plugin.actions["refine"].trigger()
out["kepler_problems"] = plugin.dialogs["refine"].problems
# the DEM option of Footprint says why it is disabled
from pushbroom_qgis.footprint_dialog import FootprintDialog
fd = FootprintDialog()
fd.set_dem_problem(core.action_problem("footprint_dem"))
out["dem_enabled"] = fd.demRadio.isEnabled()
out["dem_msg"] = fd.demMsg.text()
# the pointwise refinement runs (task body, synchronously)
from pushbroom_qgis.tasks import RefineTask
plugin.set_scene(pbsensor.load_scene(scene_file))
t = RefineTask(plugin.scene, g.gcp_set(), method="pointwise", eta_urad=50.0, degree=3)
out["pointwise_ran"] = t.run()
out["pointwise_error"] = t.error_message
out["pointwise_roll"] = list(t.refinement.scene.model.attitude.roll) if t.refinement else None
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)
"""
)


def test_plugin_without_shapely_scipy_rasterio(installed, plugins_dir, truth, tmp_path):
    import numpy as np
    from conftest import ROOT

    import pbsensor
    from pushbroom_qgis import core

    scene_file = tmp_path / "s.json"
    pbsensor.save_scene(truth["scene"], scene_file)
    gfile = write_csv(tmp_path / "g.csv", truth)
    kepler = ROOT / "examples" / "cbers2b_hrc" / "scene_kepler.json"
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(plugins_dir), str(scene_file), gfile, str(kepler)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "QT_QPA_PLATFORM": "offscreen"},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("load_warnings", "footprint_errors", "global_errors"):  # "title:text"
        out[key] = [m.split("Pushbroom Sensor:", 1)[-1] for m in out[key]]
    hint = out["hint"]
    assert hint == core.install_hint(["scipy"])
    if core.os_release().get("ID") == "debian":
        assert "sudo apt install python3-scipy" in hint, hint
        assert "pip" not in hint, hint  # Debian 12's scipy is recent enough: no pip
    # at load: one warning naming scipy, what it disables, and the hint; nothing about
    # shapely or rasterio (no action needs them)
    assert len(out["load_warnings"]) == 1, out["load_warnings"]
    w = out["load_warnings"][0]
    assert "rasterio" not in w and "shapely" not in w, w
    for text in ("scipy not found: global refinement and bundle adjustment unavailable", hint):
        assert text in w, w
    # Footprint works without shapely and equals the library's (shapely, this process)
    assert "needs" not in out["footprint_tooltip"]
    assert out["footprint_dialog"] and out["footprint_errors"] == []
    import shapely

    g = shapely.from_wkb(bytes.fromhex(out["footprint_wkb"]))
    want = pbsensor.footprint(truth["scene"])
    a, b = np.asarray(g.exterior.coords), np.asarray(want.exterior.coords)
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-7
    # Refine: only pointwise; global and bundle disabled with the reason
    assert out["available"] == ["pointwise"]
    assert out["problems"]["global"] == "global needs scipy (not found). " + core.install_hint(
        ["scipy"]
    )
    assert out["problems"]["bundle"].startswith("bundle needs scipy (not found)")
    assert out["kepler_problems"]["bundle"].startswith("bundle needs scipy (not found)")
    assert not out["can_choose_global"] and not out["global_task"]
    assert out["global_errors"] == [
        "The global refinement needs scipy (not found). " + core.install_hint(["scipy"])
    ]
    assert out["dem_enabled"] and out["dem_msg"] == ""
    # and the pointwise refinement still gives the library's answer
    assert out["pointwise_ran"], out["pointwise_error"]
    ref = pbsensor.refine_attitude(
        truth["scene"],
        pbsensor.io.gcps.read_gcps(gfile),
        eta_urad=50.0,
        degree=3,
        method="pointwise",
    )
    np.testing.assert_allclose(
        out["pointwise_roll"], ref.scene.model.attitude.roll, atol=1e-12, rtol=0
    )


SCRIPT_NO_RASTERIO = (
    r"""
import json, os, sys
sys.modules["rasterio"] = None   # import fails, as in a stock QGIS Python
plugins, scene_file, dem_file = sys.argv[1:4]
"""
    + START_QGIS
    + r"""
from pushbroom_qgis.footprint_dialog import FootprintDialog
out = {"load_warnings": list(bar.get_messages(Qgis.Warning)),
       "dem_problem": core.action_problem("footprint_dem")}
fd = FootprintDialog()
fd.set_dem_problem(out["dem_problem"])
out["dem_enabled"] = fd.demRadio.isEnabled()
plugin.set_scene(pbsensor.load_scene(scene_file))
dem = QgsRasterLayer(dem_file, "dem")
QgsProject.instance().addMapLayer(dem)
layer = plugin.add_footprint(dem_layer_id=dem.id(), zoom=False)
out["errors"] = list(bar.get_messages(Qgis.Critical))
out["wkb"] = None if layer is None else bytes(
    next(layer.getFeatures()).geometry().asWkb()).hex()
out["dem_attr"] = None if layer is None else next(layer.getFeatures())["dem"]
out["rasterio_blocked"] = sys.modules.get("rasterio", 0) is None
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)
"""
)


def test_dem_footprint_without_rasterio(installed, plugins_dir, small_scene_doc, tmp_path):
    import os

    import numpy as np
    import shapely
    from osgeo import gdal, osr

    import pbsensor
    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    scene_file = tmp_path / "s.json"
    pbsensor.save_scene(scene, scene_file)
    # a sloped lon/lat DEM with nodata pixels outside the scene
    minx, miny, maxx, maxy = pbsensor.footprint(scene, h=0.0).buffer(0.05).bounds
    nx, ny = 80, 70
    z = 200.0 + 60.0 * np.arange(ny)[:, None] / ny + 25.0 * np.arange(nx)[None, :] / nx
    z[-2:, -4:] = -32768.0
    dem_file = str(tmp_path / "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(dem_file, nx, ny, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((minx, (maxx - minx) / nx, 0, maxy, 0, -(maxy - miny) / ny))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).SetNoDataValue(-32768.0)
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT_NO_RASTERIO, str(plugins_dir), str(scene_file), dem_file],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "QT_QPA_PLATFORM": "offscreen"},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["rasterio_blocked"]
    assert out["load_warnings"] == [] and out["dem_problem"] is None and out["dem_enabled"]
    assert out["errors"] == [] and out["wkb"] is not None, out["errors"]
    assert out["dem_attr"] == dem_file
    g = shapely.from_wkb(bytes.fromhex(out["wkb"]))
    want = pbsensor.footprint(scene, dem=dem_file)  # this process: rasterio reads the file
    if not g.equals_exact(want, 0.0):
        a, b = np.asarray(g.exterior.coords), np.asarray(want.exterior.coords)
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-9
    assert not g.equals_exact(pbsensor.footprint(scene, h=0.0), 1e-7)  # the DEM mattered
