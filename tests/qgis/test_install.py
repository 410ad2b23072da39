"""The built zip passes the QGIS plugin repository's rules, installs, loads as QGIS
loads it (qgis.utils) and puts its menu entries and toolbar in place."""

import ast
import io
import subprocess
import sys
import zipfile
from pathlib import Path

from conftest import ROOT

PLUGIN = "pushbroom_qgis"
MENU = "&Pushbroom Sensor"
ENTRIES = [
    "Scene…",
    "Footprint",
    "GCP table…",
    "Refine attitude",
    "Undo scene change",
    "Export RPC…",
    "Orthorectify…",
    "Help",
]


def test_vendored_core_is_the_checkouts_core(plugin_zip):
    # the pbsensor core vendored under pushbroom_qgis/_vendor/: every tracked file of
    # every subpackage (git's list, not a hand list), py.typed included, except the
    # command line (click) and the numba kernels (QGIS has no numba)
    names = zipfile.ZipFile(plugin_zip).namelist()
    prefix = f"{PLUGIN}/_vendor/"
    vendored = {n[len(prefix) :] for n in names if n.startswith(prefix) and not n.endswith("/")}
    tracked = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "pbsensor"], capture_output=True, text=True, check=True
    ).stdout.split()
    core = {p for p in tracked if (ROOT / p).is_file()}
    cli = {p for p in core if p.startswith("pbsensor/cli/") or p == "pbsensor/__main__.py"}
    cli.add("pbsensor/sensor/_kernels_numba.py")
    assert "pbsensor/cli/main.py" in cli and "pbsensor/py.typed" in core
    assert vendored == (core - cli) | {"__init__.py"}
    assert not any(n.startswith(f"{PLUGIN}/ext/") for n in names)
    # every dialog is a Designer file beside its .py
    for d in ("scene", "footprint", "gcp", "refine", "rpc"):
        assert f"{PLUGIN}/{d}_dialog.ui" in names and f"{PLUGIN}/{d}_dialog.py" in names


def test_core_uses_relative_imports_only(plugins_dir):
    # what lets the core live under any parent package: no module of the vendored core
    # imports pbsensor by its absolute name
    core = plugins_dir / PLUGIN / "_vendor" / "pbsensor"
    n = 0
    for path in sorted(core.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                mods = [node.module or ""]
            for m in mods:
                assert m.split(".")[0] != "pbsensor", (path, m)
        n += 1
    assert n > 40


def test_build_is_reproducible(plugin_zip, tmp_path):
    # two builds back to back (not against the session's zip: the vendored pbsensor of the
    # checkout may be edited while the suite runs)
    zips = []
    for k in range(2):
        res = subprocess.run(
            [sys.executable, str(ROOT / "scripts/build_plugin.py"), "-o", str(tmp_path / str(k))],
            capture_output=True,
            text=True,
            check=True,
        )
        zips.append(Path(res.stdout.strip().splitlines()[-1]).read_bytes())
    assert zips[0] == zips[1]
    assert zipfile.ZipFile(io.BytesIO(zips[0])).namelist() == zipfile.ZipFile(plugin_zip).namelist()


def test_loads_from_the_installed_zip_with_vendored_core(installed, plugins_dir):
    import qgis.utils

    mod = sys.modules[PLUGIN]
    vendored = sys.modules[f"{PLUGIN}._vendor.pbsensor"]
    assert mod.__file__.startswith(str(plugins_dir / PLUGIN))
    assert vendored.__file__.startswith(str(plugins_dir / PLUGIN / "_vendor" / "pbsensor"))
    # nothing of the plugin on sys.path but the plugins folder itself (as QGIS has it)
    assert not [p for p in sys.path if p.startswith(str(plugins_dir / PLUGIN))]
    assert PLUGIN in qgis.utils.active_plugins
    assert type(installed).__name__ == "PushbroomPlugin"
    assert qgis.utils.pluginMetadata(PLUGIN, "qgisMinimumVersion") == "3.22"
    assert qgis.utils.pluginMetadata(PLUGIN, "name") == "Pushbroom Sensor"


def test_pbsensor_import_loads_no_qt(plugins_dir):
    # the vendored core imported alone in a fresh interpreter pulls in no Qt/QGIS, and
    # importing it gives no top-level `pbsensor`
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); "
        "from pushbroom_qgis._vendor import pbsensor; "
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('PyQt5', 'qgis', 'osgeo', 'click', 'rasterio', 'pbsensor')]; "
        "assert pbsensor.__file__.startswith(sys.argv[1]), pbsensor.__file__; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(plugins_dir)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_vendored_core_imports_without_click_shapely_or_scipy(plugins_dir):
    # every module of the vendored core imports in a fresh interpreter where click,
    # shapely and scipy cannot be imported (pbsensor imports them inside functions), so
    # the plugin can import its core directly, with no probing
    code = (
        "import sys, importlib, pkgutil\n"
        "for m in ('click', 'shapely', 'scipy', 'rasterio'): sys.modules[m] = None\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "from pushbroom_qgis._vendor import pbsensor\n"
        "assert pbsensor.__file__.startswith(sys.argv[1]), pbsensor.__file__\n"
        "names = [i.name for i in pkgutil.walk_packages(pbsensor.__path__, "
        "pbsensor.__name__ + '.')]\n"
        "for n in names: importlib.import_module(n)\n"
        "print(len(names))\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(plugins_dir)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert int(res.stdout) > 40


def test_plugin_code_never_imports_the_cli(plugins_dir):
    # the zip has no pbsensor.cli: no plugin module may import it (or click)
    for path in sorted((plugins_dir / PLUGIN).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [("." * node.level) + (node.module or "")]
            else:
                continue
            for m in mods:
                assert "cli" not in m.split(".")
                assert not m.startswith(("pbsensor", "click")), (path.name, m)
    assert not (plugins_dir / PLUGIN / "_vendor" / "pbsensor" / "cli").exists()


def test_raster_menu_entries_and_toolbar(installed, menus, qgis_iface):
    ours = [(n, a) for n, a in menus.raster_menu if n == MENU]
    assert [a.text() for _n, a in ours] == ENTRIES
    tb = installed.toolbar
    assert tb is not None and tb.windowTitle() == "Pushbroom Sensor"
    assert [a.text() for a in tb.actions()] == [
        e for e in ENTRIES if e not in ("Undo scene change", "Help")
    ]
    # every action is enabled (the plugin ships its own core: nothing to probe); undo
    # waits for a scene change (other tests may have left some on the stack of this
    # session's plugin)
    installed.previous_scenes.clear()
    installed.update_actions()
    for key, action in installed.actions.items():
        assert action.isEnabled() == (key != "undo"), key
    scene = installed.scene or sys.modules[f"{PLUGIN}._vendor.pbsensor"].load_scene("demo")
    installed.set_scene(scene)
    installed.set_scene(scene.with_model(scene.model), keep_previous=True)
    assert installed.actions["undo"].isEnabled()
    installed.undo_refinement()
    assert not installed.actions["undo"].isEnabled()


def test_qgis_profile_is_outside_the_repository(installed):
    # pytest-qgis's profile (QGIS3.ini, qgis.db, qgis-auth.db) goes to a temporary folder
    import os

    from conftest import QGIS_PROFILE
    from qgis.core import QgsApplication

    settings = os.path.realpath(QgsApplication.qgisSettingsDirPath())
    assert settings.startswith(os.path.realpath(QGIS_PROFILE) + os.sep), settings
    assert os.environ["QGIS_CUSTOM_CONFIG_PATH"] == str(QGIS_PROFILE / ".qgis-settings")
    assert not (ROOT / "tests" / "qgis" / ".qgis-settings").exists()
