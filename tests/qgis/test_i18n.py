"""Translations: the plugin's user strings go through tr() (menu, toolbar, messages,
Processing, dialogs), the committed Qt Linguist template i18n/pushbroom_qgis.ts is up
to date, Qt's lrelease compiles it, and a compiled translation for the user's locale is
installed and used (a test "translation" that prefixes every text)."""

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from conftest import ROOT
from test_build import build_module

TS = ROOT / "pushbroom_qgis" / "i18n" / "pushbroom_qgis.ts"


def test_ts_template_is_up_to_date():
    want = build_module().ts_text(ROOT)
    assert TS.read_text(encoding="utf-8") == want, "run: python scripts/build_plugin.py --update-ts"
    root = ET.fromstring(want)
    contexts = {c.findtext("name"): [m.findtext("source") for m in c.iter("message")] for c in root}
    assert {"PushbroomSensor", "PushbroomProcessing", "GcpDialog", "SceneDialog"} <= set(contexts)
    assert "Scene…" in contexts["PushbroomSensor"]  # the menu entries
    assert "Footprint" in contexts["PushbroomProcessing"]  # an algorithm's name
    assert "Pick GCP on the map" in contexts["GcpDialog"]
    assert sum(len(v) for v in contexts.values()) > 150


def fake_translation(tmp_path, prefix="DE "):
    """A .qm for "de" that prefixes every source text (compiled by Qt's lrelease)."""
    lrelease = shutil.which("lrelease")
    if lrelease is None:
        pytest.fail("no lrelease (Debian: qttools5-dev-tools, pulled in by qgis)")
    text = TS.read_text(encoding="utf-8")

    def translate(m):
        return m.group(0).replace(
            '<translation type="unfinished"></translation>',
            f"<translation>{prefix}{m.group(1)}</translation>",
        )

    text = re.sub(
        r"<source>(.*?)</source>\s*<translation type=\"unfinished\"></translation>",
        translate,
        text,
        flags=re.S,
    )
    ts = tmp_path / "pushbroom_qgis_de.ts"
    ts.write_text(text, encoding="utf-8")
    qm = tmp_path / "pushbroom_qgis_de.qm"
    res = subprocess.run([lrelease, str(ts), "-qm", str(qm)], capture_output=True, text=True)
    assert res.returncode == 0 and qm.is_file(), res.stdout + res.stderr
    assert re.search(r"Generated (\d+) translation", res.stdout).group(1) != "0"
    return qm


SCRIPT = r"""
import json, os, sys
plugins = sys.argv[1]
from pytest_qgis.mock_qgis_classes import MockMessageBar
from pytest_qgis.qgis_interface import QgisInterface
from qgis.core import QgsApplication, QgsSettings
app = QgsApplication([], False)
app.initQgis()
QgsSettings().setValue("locale/userLocale", "de_DE")
from qgis.gui import QgsMapCanvas
from qgis.PyQt.QtWidgets import QMainWindow
win = QMainWindow()
import qgis.utils
iface = QgisInterface(QgsMapCanvas(win), MockMessageBar(), win)
qgis.utils.iface = iface
sys.path.insert(0, plugins)
import pushbroom_qgis
plugin = pushbroom_qgis.classFactory(iface)
plugin.initGui()
alg = QgsApplication.processingRegistry().algorithmById("pbsensor:footprint")
dlg = plugin.gcp_dialog()
out = {"actions": [a.text() for a in plugin.actions.values()],
       "alg": alg.displayName(),
       "gcp_group": dlg.findChild(__import__("qgis.PyQt.QtWidgets", fromlist=["x"]).QGroupBox,
                                  "pickGroup").title(),
       "gcp_window": dlg.windowTitle()}
print(json.dumps(out)); sys.stdout.flush(); os._exit(0)
"""


def test_a_translation_for_the_users_locale_is_used(tmp_path):
    qm = fake_translation(tmp_path)
    plugins = tmp_path / "plugins"
    build_module().install(
        subprocess.run(
            [sys.executable, str(ROOT / "scripts/build_plugin.py"), "-o", str(tmp_path / "d")],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip(),
        plugins,
    )
    shutil.copy(qm, plugins / "pushbroom_qgis" / "i18n" / qm.name)
    env = {
        **os.environ,
        "QT_QPA_PLATFORM": "offscreen",
        "QGIS_CUSTOM_CONFIG_PATH": str(tmp_path / "profile"),
    }
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(plugins)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert all(a.startswith("DE ") for a in out["actions"]), out["actions"]
    assert out["alg"] == "DE Footprint"
    assert out["gcp_group"].startswith("DE ")  # self.tr in a dialog
    assert out["gcp_window"].startswith("DE ")  # a .ui string (uic's retranslateUi)
