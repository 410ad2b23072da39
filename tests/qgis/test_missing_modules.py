"""Without shapely, scipy and rasterio (Debian's python3-qgis brings numpy and pyproj,
not these), the plugin loads, says once what is missing with the install hint of this
platform, refuses Footprint with that hint, offers only the pointwise refinement (global
and bundle disabled, with the reason) and runs it.  A fresh QGIS process with the three
modules blocked from import, the plugin loaded from the built zip."""

import json
import subprocess
import sys

from test_gcp_refine import write_csv

SCRIPT = r"""
import json, os, sys
for m in ("shapely", "scipy", "rasterio"):
    sys.modules[m] = None   # import fails, as when not installed
plugins, scene_file, gcp_file, kepler_file = sys.argv[1:5]
# pytest-qgis's iface stub (as the in-process suite uses); imported before the
# QgsApplication exists, as pytest loads it, or its slot signatures do not resolve
from pytest_qgis.mock_qgis_classes import MockMessageBar
from pytest_qgis.qgis_interface import QgisInterface
from qgis.core import Qgis, QgsApplication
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
import pbsensor
assert pbsensor.__file__.startswith(plugins), pbsensor.__file__
from pushbroom_qgis import core
out = {"load_warnings": list(bar.get_messages(Qgis.Warning)),
       "footprint_tooltip": plugin.actions["footprint"].toolTip(),
       "footprint_enabled": plugin.actions["footprint"].isEnabled(),
       "hint": core.install_hint(["rasterio", "scipy", "shapely"])}
bar.clear_messages()
plugin.set_scene(pbsensor.load_scene(scene_file))
plugin.actions["footprint"].trigger()
out["footprint_dialog"] = "footprint" in plugin.dialogs
out["footprint_errors"] = list(bar.get_messages(Qgis.Critical))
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


def test_plugin_without_shapely_scipy_rasterio(installed, plugins_dir, truth, tmp_path):
    import numpy as np
    from conftest import ROOT

    import pbsensor
    from pushbroom_qgis import core
    scene_file = tmp_path / "s.json"
    pbsensor.save_scene(truth["scene"], scene_file)
    gfile = write_csv(tmp_path / "g.csv", truth)
    kepler = ROOT / "examples" / "cbers2b_hrc" / "scene_kepler.json"
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(plugins_dir), str(scene_file), gfile,
                          str(kepler)], capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "QT_QPA_PLATFORM": "offscreen"})
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("load_warnings", "footprint_errors", "global_errors"):  # "title:text"
        out[key] = [m.split("Pushbroom Sensor:", 1)[-1] for m in out[key]]
    hint = out["hint"]
    assert hint == core.install_hint(["rasterio", "scipy", "shapely"])
    if core.os_release().get("ID") == "debian":
        # what apt has (python3-shapely of Debian 12 is 1.8: pip, PEP 668 flag)
        assert "sudo apt install python3-rasterio python3-scipy" in hint, hint
        assert 'pip install --user --break-system-packages "shapely>=2"' in hint, hint
    # at load: one warning naming each module, what it disables, and the hint
    assert len(out["load_warnings"]) == 1, out["load_warnings"]
    w = out["load_warnings"][0]
    for text in ("rasterio not found: footprints on a DEM unavailable",
                 "scipy not found: global refinement and bundle adjustment unavailable",
                 "shapely not found: Footprint unavailable", hint):
        assert text in w, w
    # Footprint: refused with the hint, no dialog, no traceback
    assert "needs shapely (not found)" in out["footprint_tooltip"]
    assert not out["footprint_dialog"]
    assert out["footprint_errors"] == [
        "Footprint needs shapely (not found). " + core.install_hint(["shapely"])]
    # Refine: only pointwise; global and bundle disabled with the reason
    assert out["available"] == ["pointwise"]
    assert out["problems"]["global"] == "global needs scipy (not found). " + \
        core.install_hint(["scipy"])
    assert out["problems"]["bundle"].startswith("bundle needs scipy (not found)")
    assert out["kepler_problems"]["bundle"].startswith("bundle needs scipy (not found)")
    assert not out["can_choose_global"] and not out["global_task"]
    assert out["global_errors"] == ["The global refinement needs scipy (not found). "
                                    + core.install_hint(["scipy"])]
    assert not out["dem_enabled"]
    assert out["dem_msg"] == ("A DEM footprint needs shapely (not found), rasterio (not "
                              "found). " + core.install_hint(["shapely", "rasterio"]))
    # and the pointwise refinement still gives the library's answer
    assert out["pointwise_ran"], out["pointwise_error"]
    ref = pbsensor.refine_attitude(truth["scene"], pbsensor.gcps.read_gcps(gfile), eta_urad=50.0,
                                   degree=3, method="pointwise")
    np.testing.assert_allclose(out["pointwise_roll"], ref.scene.model.attitude.roll,
                               atol=1e-12, rtol=0)
