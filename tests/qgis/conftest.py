"""Fixtures of the QGIS suite: the plugin built with scripts/build_plugin.py, unpacked
into a plugins folder and loaded the way QGIS loads plugins (qgis.utils), with the
menu calls of pytest-qgis's stub iface recorded.

Every test of this folder runs against the *installed* plugin and its vendored pbsensor
(``pushbroom_qgis/_vendor/pbsensor``, the module ``pushbroom_qgis._vendor.pbsensor``), not
the checkout.  The plugin never makes a top-level ``pbsensor`` importable; for the tests'
own ``import pbsensor`` the ``installed`` fixture aliases that name (and every submodule)
to the vendored modules, so test and plugin share one set of classes.
"""

from __future__ import annotations

import atexit
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
N = 14  # GCPs of the `truth` fixture
PLUGIN = "pushbroom_qgis"
#: the checkout's CLI (``pbsensor ...``) run by this interpreter, for plugin-vs-CLI checks
CLI = (sys.executable, "-m", "pbsensor")
CLI_ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _qgis_profile_in_a_temporary_folder():
    """pytest-qgis writes the QGIS profile (QGIS3.ini, qgis.db, qgis-auth.db, ...) into
    ``<rootdir>/.qgis-settings``, here inside the repository (tests/qgis), and starts QGIS
    before any conftest is imported.  So pytest.ini blocks its entry point (``-p
    no:pytest_qgis``), this conftest points its settings at a temporary folder (removed
    at exit; the QGIS subprocesses of the suite inherit it through
    ``QGIS_CUSTOM_CONFIG_PATH``) and then registers it (:data:`pytest_plugins`): QGIS
    starts in pytest-qgis's ``pytest_configure``, as pytest-qgis does when it is
    registered late.  Returns the folder, or None when pytest-qgis was loaded anyway
    (another ini file): then QGIS already runs with its own profile."""
    if "pytest_qgis.plugin" in sys.modules:
        return None
    import pytest_qgis.plugin as pq

    load = getattr(pq, "_load_qgis_settings", None)
    assert load is not None, "pytest-qgis changed: see where it puts the QGIS profile"
    profile = Path(tempfile.mkdtemp(prefix="pbsensor-qgis-profile-"))
    atexit.register(shutil.rmtree, profile, ignore_errors=True)

    class RootedElsewhere:
        """The pytest config, with the temporary folder as its rootpath."""

        rootpath = profile

        def __init__(self, config):
            self._config = config

        def __getattr__(self, name):
            return getattr(self._config, name)

    pq._load_qgis_settings = lambda config: load(RootedElsewhere(config))
    return profile


QGIS_PROFILE = _qgis_profile_in_a_temporary_folder()
pytest_plugins = [] if QGIS_PROFILE is None else ["pytest_qgis.plugin"]


def _purge(prefixes):
    for name in list(sys.modules):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            del sys.modules[name]


@pytest.fixture(scope="session")
def plugin_zip(tmp_path_factory):
    """The zip built by scripts/build_plugin.py (exactly what `make plugin` runs)."""
    out = tmp_path_factory.mktemp("dist")
    res = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_plugin.py"), "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    path = Path(res.stdout.strip().splitlines()[-1])
    assert path.is_file()
    return path


class MenuRecorder:
    """Records iface menu/toolbar calls (pytest-qgis's stubs do nothing)."""

    def __init__(self):
        self.raster_menu = []  # (menu name, action)
        self.removed = []

    def add(self, name, action):
        self.raster_menu.append((name, action))

    def remove(self, name, action):
        self.removed.append((name, action))
        self.raster_menu = [(n, a) for n, a in self.raster_menu if a is not action]


@pytest.fixture(scope="session")
def menus(qgis_iface):
    rec = MenuRecorder()
    qgis_iface.addPluginToRasterMenu = rec.add
    qgis_iface.removePluginRasterMenu = rec.remove
    return rec


@pytest.fixture(scope="session")
def plugins_dir(plugin_zip, tmp_path_factory):
    """A QGIS profile plugins folder with the zip unpacked as the Plugin Manager does."""
    import zipfile

    d = tmp_path_factory.mktemp("profile") / "python" / "plugins"
    d.mkdir(parents=True)
    with zipfile.ZipFile(plugin_zip) as zf:
        zf.extractall(d)
    return d


@pytest.fixture(scope="session")
def installed(plugins_dir, qgis_iface, menus):
    """Load and start the installed plugin through qgis.utils; returns the plugin object."""
    import qgis.utils

    _purge([PLUGIN, "pbsensor"])  # never the checkout's copies
    sys.path.insert(0, str(plugins_dir))
    qgis.utils.plugin_paths.insert(0, str(plugins_dir))
    qgis.utils.iface = qgis_iface
    qgis.utils.updateAvailablePlugins()
    assert PLUGIN in qgis.utils.available_plugins
    assert qgis.utils.loadPlugin(PLUGIN)
    assert qgis.utils.startPlugin(PLUGIN)
    plugin = qgis.utils.plugins[PLUGIN]
    alias_vendored_core()
    yield plugin
    if PLUGIN in qgis.utils.active_plugins:
        qgis.utils.unloadPlugin(PLUGIN)


VENDORED = f"{PLUGIN}._vendor.pbsensor"


def alias_vendored_core():
    """``sys.modules['pbsensor...']`` = the installed plugin's vendored modules (all of
    them imported first, so that no ``pbsensor.x`` is ever loaded a second time)."""
    import pkgutil

    vendored = importlib.import_module(VENDORED)
    for info in pkgutil.walk_packages(vendored.__path__, VENDORED + "."):
        importlib.import_module(info.name)
    _purge(["pbsensor"])
    for name, mod in list(sys.modules.items()):
        if name == VENDORED or name.startswith(VENDORED + "."):
            sys.modules["pbsensor" + name[len(VENDORED) :]] = mod


@pytest.fixture
def plugin(installed, qgis_new_project, qgis_iface):
    """The running plugin, reset to no scene / empty GCP table, in a new project."""
    import qgis.utils
    from qgis.core import QgsSettings

    import pbsensor  # noqa: F401 - the vendored one (checked in test_install)

    QgsSettings().remove("pbsensor")  # each test starts from no remembered choice
    p = qgis.utils.plugins[PLUGIN]
    p.scene = None
    p.previous_scenes.clear()
    p.refinement = None
    for dlg in list(p.dialogs.values()):
        dlg.close()
        dlg.deleteLater()
    p.dialogs.clear()
    p.update_actions()
    qgis_iface.messageBar().clear_messages()
    qgis_iface.messageBar().clearWidgets()
    return p


@pytest.fixture(autouse=True)
def no_traceback_dialog(monkeypatch):
    """Fail a test if any exception escapes to sys.excepthook — what QGIS turns into its
    Python error (traceback) dialog.  PyQt slots report their exceptions there."""
    import qgis.utils

    seen = []

    def hook(etype, value, tb):
        import traceback

        seen.append("".join(traceback.format_exception(etype, value, tb)))

    monkeypatch.setattr(sys, "excepthook", hook)
    monkeypatch.setattr(
        qgis.utils, "showException", lambda *a, **k: seen.append(f"showException{a[:2]}")
    )
    yield seen
    assert not seen, "a Python traceback would have been shown:\n" + "\n".join(seen)


@pytest.fixture
def bar(qgis_iface):
    return qgis_iface.messageBar()


def critical(bar):
    from qgis.core import Qgis

    return bar.get_messages(Qgis.Critical)


def process_events(ms=0):
    from qgis.PyQt.QtCore import QCoreApplication, QEventLoop

    QCoreApplication.processEvents(QEventLoop.AllEvents, ms)


def wait_for(pred, timeout=60.0):
    import time

    t0 = time.monotonic()
    while not pred():
        process_events(20)
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.01)


def settle(timeout=120.0):
    """Wait until the plugin's background tasks (footprint, RPC fit) are done and their
    results handled (the dialogs' OK runs them in a QgsTask)."""
    import qgis.utils

    p = qgis.utils.plugins.get(PLUGIN)
    wait_for(lambda: not getattr(p, "background_tasks", None), timeout)
    process_events()


@pytest.fixture(scope="session")
def docs_dir():
    d = ROOT / "docs"
    d.mkdir(exist_ok=True)
    return d


@pytest.fixture(scope="session")
def small_scene_doc():
    """A small Pléiades-like scene (2000 × 1500 px) — fast to fit, refine and write."""
    return {
        "pbsensor_scene": 1,
        "name": "small",
        "instrument": {
            "focal_length_m": 12.9,
            "pixel_size_m": 13e-6,
            "n_cols": 1500,
            "dwell_time_s": 0.07e-3,
            "principal_point_col": 750.0,
            "name": "pleiades-crop",
        },
        "orbit": {
            "model": "circular",
            "altitude_m": 694000.0,
            "inclination_deg": 98.2,
            "node_lon_deg": 30.0,
            "initial_position_deg": 180.0,
        },
        "attitude": {
            "guidance": {"roll_deg": 5.0, "pitch_deg": 1.0, "heading_deg": 192.0, "degree": 3}
        },
        "n_rows": 2000,
    }


@pytest.fixture
def truth(small_scene_doc):
    """GCPs of the small scene seen with a perturbed attitude (20/-10 µrad + drift)."""
    import numpy as np

    from pbsensor.io.scene import scene_from_dict

    scene = scene_from_dict(small_scene_doc)
    model = scene.model.replace(
        attitude=scene.model.attitude.corrected(roll=[20e-6, 4e-6], pitch=[-10e-6])
    )
    rng = np.random.default_rng(7)
    row = np.round(rng.uniform(0, scene.n_rows - 1, N), 2)
    col = np.round(rng.uniform(0, scene.n_cols - 1, N), 2)
    h = np.round(rng.uniform(0, 800, N), 1)
    lon, lat = model.localize(row, col, h)
    ids = [f"P{k:02d}" for k in range(N)]
    return {"scene": scene, "id": ids, "row": row, "col": col, "h": h, "lon": lon, "lat": lat}


def importable_ext():
    """The vendored pbsensor path inside the installed plugin."""
    return os.path.dirname(importlib.import_module(VENDORED).__file__)


__all__ = ["critical", "process_events", "settle", "wait_for", "importlib"]
