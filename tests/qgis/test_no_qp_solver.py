"""Without qpsolvers/OSQP (as in a stock QGIS Python) the plugin says how to install
them and the pointwise refinement still runs (pbsensor's scipy/numpy fallback QP),
giving the OSQP answer to 1e-6 µrad.  Run in a fresh QGIS process with both modules
blocked from import."""

import json
import subprocess
import sys

from test_gcp_refine import write_csv

SCRIPT = r"""
import json, os, sys
sys.modules["qpsolvers"] = None   # import fails, as when not installed
sys.modules["osqp"] = None
plugins, scene_file, gcp_file = sys.argv[1:4]
from qgis.core import QgsApplication
app = QgsApplication([], False)
app.initQgis()
sys.path.insert(0, plugins)
import pushbroom_qgis
from pushbroom_qgis import core
from pushbroom_qgis.tasks import RefineTask
from pushbroom_qgis._vendor import pbsensor
import pushbroom_qgis._vendor.pbsensor.io.gcps
assert pbsensor.__file__.startswith(plugins), pbsensor.__file__
assert "pbsensor" not in sys.modules  # never a top-level pbsensor
ok, msg = core.qp_status()
scene = pbsensor.load_scene(scene_file)
gcps = pbsensor.io.gcps.read_gcps(gcp_file)
task = RefineTask(scene, gcps, method="pointwise", eta_urad=10.0, degree=3)
ran = task.run()            # the task body, synchronously
att = task.refinement.scene.model.attitude if ran else None
rep = task.refinement.report if ran else None
print(json.dumps({"ok": ok, "msg": msg, "ran": ran, "outcome": task.outcome,
                  "error": task.error_message, "solver": rep.solver if ran else None,
                  "roll": list(att.roll) if ran else None,
                  "pitch": list(att.pitch) if ran else None}))
sys.stdout.flush()
os._exit(0)
"""


def test_pointwise_refinement_without_osqp(installed, plugins_dir, truth, tmp_path):
    import numpy as np

    import pbsensor

    scene_file = tmp_path / "s.json"
    pbsensor.save_scene(truth["scene"], scene_file)
    gfile = write_csv(tmp_path / "g.csv", truth)
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(plugins_dir), str(scene_file), gfile],
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "QT_QPA_PLATFORM": "offscreen"},
    )
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["ok"] is False
    # the exact install hint of this platform (Debian 12: PEP 668, qpsolvers/osqp not in
    # Debian, hence pip with --break-system-packages; optional)
    from pushbroom_qgis import core

    assert out["msg"] == (
        "QP solver: qpsolvers/OSQP not found, the built-in (scipy fallback) "
        "solver is used. " + core.install_hint(["qpsolvers", "osqp"])
    )
    rel = core.os_release()
    if rel.get("ID") == "debian":
        assert (
            "python3 -m pip install --user --break-system-packages qpsolvers osqp "
            "(optional: without them the built-in solver is used); then restart QGIS." in out["msg"]
        ), out["msg"]
    assert out["ran"] and out["outcome"] == "ok", out["error"]
    assert "osqp" not in out["solver"].lower()
    # the same refinement with OSQP in this process
    # (eta = 10 µrad < the 20 µrad error: the bound is active, so the QP solver matters)
    ref = pbsensor.refine_attitude(
        truth["scene"],
        pbsensor.io.gcps.read_gcps(gfile),
        eta_urad=10.0,
        degree=3,
        method="pointwise",
        solver="osqp",
    )
    assert "osqp" in ref.report.solver.lower() and ref.report.n_active > 0
    att = ref.scene.model.attitude
    np.testing.assert_allclose(out["roll"], att.roll, atol=1e-12, rtol=0)  # 1e-6 µrad
    np.testing.assert_allclose(out["pitch"], att.pitch, atol=1e-12, rtol=0)
