"""scripts/build_plugin.py: only files git tracks go into the zip, ``--install`` refuses
entries that could write outside the plugins folder, and an upgrade of the installed
plugin in a running QGIS loads the new code (plugin and vendored core)."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest
from conftest import ROOT

PLUGIN = "pushbroom_qgis"


def build_module():
    spec = importlib.util.spec_from_file_location("build_plugin", ROOT / "scripts/build_plugin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def git(cwd, *args):
    return subprocess.run(
        ["git", "-C", str(cwd), *args], capture_output=True, text=True, check=True
    ).stdout


@pytest.fixture
def checkout(tmp_path):
    """A git repository holding the tracked files of this checkout (as they are now)."""
    repo = tmp_path / "repo"
    files = git(ROOT, "ls-files", "--", PLUGIN, "pbsensor", "metadata.txt", "LICENSE").split("\n")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (repo / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / rel)
    (repo / ".gitignore").write_text("*.secret\n")
    git(repo, "init", "-q")
    git(repo, "add", "-A")
    git(
        repo,
        "-c",
        "user.name=t",
        "-c",
        "user.email=t@t.org",
        "commit",
        "-q",
        "-m",
        "snapshot",
    )
    return repo


def run_build(root, out, *args):
    return subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts/build_plugin.py"),
            "--root",
            str(root),
            "-o",
            str(out),
            *args,
        ],
        capture_output=True,
        text=True,
    )


def test_untracked_and_ignored_files_stay_out_of_the_zip(checkout, tmp_path):
    (checkout / PLUGIN / "credentials.json").write_text('{"token": "s3cret"}')
    (checkout / PLUGIN / "api.secret").write_text("ignored by .gitignore")
    (checkout / "pbsensor" / "leftover.py").write_text("x = 1\n")
    (checkout / PLUGIN / "_vendor" / "pbsensor").mkdir()
    (checkout / PLUGIN / "_vendor" / "pbsensor" / "stale.py").write_text("old copy\n")
    res = run_build(checkout, tmp_path / "dist")
    assert res.returncode == 0, res.stderr
    names = zipfile.ZipFile(res.stdout.strip().splitlines()[-1]).namelist()
    for bad in ("credentials.json", "api.secret", "leftover.py", "stale.py"):
        assert not [n for n in names if n.endswith(bad)], bad
    assert f"{PLUGIN}/_vendor/pbsensor/__init__.py" in names
    # once tracked, a file is packed
    git(checkout, "add", f"{PLUGIN}/credentials.json")
    res = run_build(checkout, tmp_path / "dist2")
    names = zipfile.ZipFile(res.stdout.strip().splitlines()[-1]).namelist()
    assert f"{PLUGIN}/credentials.json" in names


def test_not_a_git_checkout_is_one_line_error(checkout, tmp_path):
    shutil.rmtree(checkout / ".git")
    res = run_build(checkout, tmp_path / "dist")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "not a git checkout" in res.stderr
    assert not (tmp_path / "dist").exists() or not list((tmp_path / "dist").iterdir())


@pytest.mark.parametrize(
    "entry, why",
    [
        ("../evil.py", "'..'"),
        (f"{PLUGIN}/../../evil.py", "'..'"),
        ("/tmp/evil.py", "absolute"),
        ("C:/evil.py", "Windows"),
        ("other_plugin/__init__.py", "outside"),
        (f"{PLUGIN}\\..\\evil.py", "Windows"),
    ],
)
def test_install_refuses_unsafe_entries(tmp_path, entry, why):
    mod = build_module()
    z = tmp_path / "bad.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr(f"{PLUGIN}/__init__.py", "")
        zf.writestr(entry, "print('pwned')")
    plugins = tmp_path / "profile" / "plugins"
    (plugins / PLUGIN).mkdir(parents=True)
    (plugins / PLUGIN / "keep.txt").write_text("old install")
    with pytest.raises(mod.BuildError, match=why):
        mod.install(z, plugins)
    # nothing extracted anywhere, the old install untouched
    assert (plugins / PLUGIN / "keep.txt").read_text() == "old install"
    assert sorted(p.name for p in plugins.iterdir()) == [PLUGIN]
    assert not list(tmp_path.rglob("evil.py"))


def test_install_refuses_symlink_entries(tmp_path):
    mod = build_module()
    z = tmp_path / "link.zip"
    with zipfile.ZipFile(z, "w") as zf:
        info = zipfile.ZipInfo(f"{PLUGIN}/link")
        info.external_attr = 0o120777 << 16
        zf.writestr(info, "/etc/passwd")
    with pytest.raises(mod.BuildError, match="symbolic link"):
        mod.install(z, tmp_path / "plugins")


def test_install_cli_replaces_the_old_folder(plugin_zip, tmp_path):
    plugins = tmp_path / "plugins"
    (plugins / PLUGIN).mkdir(parents=True)
    (plugins / PLUGIN / "removed_module.py").write_text("")
    mod = build_module()
    dest = mod.install(plugin_zip, plugins)
    assert dest == plugins / PLUGIN
    assert not (dest / "removed_module.py").exists()
    assert (dest / "_vendor" / "pbsensor" / "__init__.py").is_file()
    assert sorted(p.name for p in plugins.iterdir()) == [PLUGIN]  # no staging leftovers


UPGRADE = r"""
import json, os, sys, shutil
plugins, zip_v1, zip_v2 = sys.argv[1:4]
from pytest_qgis.mock_qgis_classes import MockMessageBar
from pytest_qgis.qgis_interface import QgisInterface
from qgis.core import QgsApplication
app = QgsApplication([], False)
app.initQgis()
from qgis.gui import QgsMapCanvas
from qgis.PyQt.QtWidgets import QMainWindow
win = QMainWindow()
import qgis.utils
qgis.utils.iface = QgisInterface(QgsMapCanvas(win), MockMessageBar(), win)
sys.path.insert(0, plugins)
qgis.utils.plugin_paths.insert(0, plugins)
sys.path.insert(0, os.path.dirname(sys.argv[4]))
import build_plugin
build_plugin.install(zip_v1, plugins)
qgis.utils.updateAvailablePlugins()
assert qgis.utils.loadPlugin("pushbroom_qgis") and qgis.utils.startPlugin("pushbroom_qgis")
reg = QgsApplication.processingRegistry()
import importlib
out = {"v1_core": importlib.import_module("pushbroom_qgis._vendor.pbsensor").__version__,
       "v1_name": reg.providerById("pbsensor").longName(),
       "top_level_pbsensor": "pbsensor" in sys.modules}
# some module of the core loaded behind QGIS's import hook (importlib)
importlib.import_module("pushbroom_qgis._vendor.pbsensor.gis.geoloc")
# the Plugin Manager's upgrade: new files, then reloadPlugin
build_plugin.install(zip_v2, plugins)
assert qgis.utils.reloadPlugin("pushbroom_qgis")
core = importlib.import_module("pushbroom_qgis._vendor.pbsensor")
geoloc = importlib.import_module("pushbroom_qgis._vendor.pbsensor.gis.geoloc")
out.update(v2_core=core.__version__,
           v2_name=reg.providerById("pbsensor").longName(),
           v2_marker=getattr(geoloc, "UPGRADE_MARKER", None),
           stale=[n for n, m in sys.modules.items() if n.startswith("pushbroom_qgis")
                  and getattr(m, "__file__", None) and not os.path.exists(m.__file__)])
print(json.dumps(out)); sys.stdout.flush(); os._exit(0)
"""


def test_upgrade_in_a_running_qgis_loads_the_new_core(checkout, tmp_path):
    # v1: the checkout as it is; v2: version bumped and a marker in a core module
    res = run_build(checkout, tmp_path / "v1")
    assert res.returncode == 0, res.stderr
    zip_v1 = res.stdout.strip().splitlines()[-1]
    version = checkout / "pbsensor" / "_version.py"
    old = build_module().core_version(checkout)
    new = old + ".post9"
    version.write_text(version.read_text().replace(old, new))
    meta = checkout / "metadata.txt"
    meta.write_text(meta.read_text().replace(f"version={old}", f"version={new}"))
    geoloc = checkout / "pbsensor" / "gis" / "geoloc.py"
    geoloc.write_text(geoloc.read_text() + "\nUPGRADE_MARKER = 'v2'\n")
    res = run_build(checkout, tmp_path / "v2")
    assert res.returncode == 0, res.stderr
    zip_v2 = res.stdout.strip().splitlines()[-1]
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            UPGRADE,
            str(tmp_path / "plugins"),
            zip_v1,
            zip_v2,
            str(ROOT / "scripts" / "build_plugin.py"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "QT_QPA_PLATFORM": "offscreen"},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["v1_core"] == old and out["v2_core"] == new
    assert new in out["v2_name"] and new not in out["v1_name"]
    assert out["v2_marker"] == "v2"
    assert out["stale"] == [] and not out["top_level_pbsensor"]
