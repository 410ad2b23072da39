"""The rules of plugins.qgis.org's upload validator, applied to the built zip.

Source of the rules: qgis/QGIS-Django, ``qgis-app/plugins/validator.py`` (commit
f2b9bd9 of 2025-02-11) and the model fields of ``qgis-app/plugins/models.py``
(``email = EmailField``, ``repository``/``tracker``/``homepage`` = ``URLField``).  Every
check below is one of those rules, written from that source; the only rule not applied
is the reachability of the three URLs (an HTTP HEAD request: it needs the network, and
the URLs of an unpublished repository cannot answer).
"""

import codecs
import configparser
import re
import subprocess
import sys
import zipfile
from io import StringIO
from urllib.parse import urlparse

import pytest
from conftest import ROOT

MAX_SIZE = 25_000_000  # PLUGIN_MAX_UPLOAD_SIZE
REQUIRED = (  # PLUGIN_REQUIRED_METADATA
    "name",
    "description",
    "version",
    "qgisMinimumVersion",
    "author",
    "email",
    "about",
    "tracker",
    "repository",
)
BOOLEAN = ("experimental", "deprecated", "server")
FORBIDDEN_URLS = {
    "tracker": "http://bugs",
    "repository": "http://repo",
    "homepage": "http://homepage",
}
# Django's EmailValidator, the part that decides for ordinary addresses
EMAIL = re.compile(
    r"^[-!#$%&'*+/=?^_`{}|~0-9A-Za-z]+(\.[-!#$%&'*+/=?^_`{}|~0-9A-Za-z]+)*@"
    r"((?:[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?\.)+)"
    r"(?:[A-Za-z0-9-]{2,63}(?<!-))$"
)


def validate(path, *, is_new=True):
    """The validator's verdict on the zip at ``path``: a list of problems (empty: it
    would be accepted, URL reachability aside) and the metadata."""
    problems = []
    if path.stat().st_size > MAX_SIZE:
        problems.append("File is too big")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        return ["Could not unzip file"], {}
    for zname in zf.namelist():
        if zname.find("..") != -1 or zname.find("/") == 0:
            problems.append(f"path information: {zname}")
        if zname.find(".pyc") != -1:
            problems.append(f".pyc file: {zname}")
        for forbidden in ("__MACOSX", ".git", "__pycache__"):
            if forbidden in zname.split("/"):
                problems.append(f"forbidden directory {forbidden}: {zname}")
    if zf.testzip():
        problems.append("Bad zip")
    namelist = zf.namelist()
    if len({n.split("/")[0] for n in namelist}) > 1:
        problems.append("multiple parent folders (a warning on the site)")
    if "/" not in namelist[0]:
        return problems + ["Cannot find a folder inside the compressed package"], {}
    package = namelist[0][: namelist[0].index("/")]
    if is_new and not re.match(r"^[a-z_][a-z0-9_]*$", package):
        problems.append("top level directory is not PEP 8 compliant")
    if not re.match(r"^[A-Za-z][A-Za-z0-9-_]+$", package):
        problems.append("top level directory name")
    init, metaname = f"{package}/__init__.py", f"{package}/metadata.txt"
    if init not in namelist:
        problems.append("Cannot find __init__.py")
    if metaname not in namelist:
        return problems + ["no metadata.txt"], {}
    # the site's parser: ConfigParser() with its DEFAULT interpolation ('%' must be '%%')
    parser = configparser.ConfigParser()
    parser.optionxform = str
    try:
        parser.read_file(StringIO(codecs.decode(zf.read(metaname), "utf8")))
        meta = dict(parser.items("general"))
    except Exception as exc:  # noqa: BLE001 - the site reports any parse error
        return problems + [f"Errors parsing metadata.txt: {exc}"], {}
    missing = [k for k in REQUIRED if k not in meta]
    if missing:
        problems.append(f"missing metadata {missing}")
    icon = meta.get("icon", "")
    icon = icon[2:] if icon.startswith("./") else icon
    if icon and f"{package}/{icon}" not in namelist:
        problems.append("icon not in the zip (the site shows none)")
    for key, bad in FORBIDDEN_URLS.items():
        url = meta.get(key)
        if url is None and key == "homepage":
            continue
        u = urlparse(url or "")
        if url == bad or not (u.scheme and u.netloc):
            problems.append(f"invalid url: {key}")
    if f"{package}/LICENSE" not in namelist:
        problems.append("Cannot find LICENSE")
    if not re.match(r"^[^/]+$", meta.get("author", "")):
        problems.append("Author name cannot contain slashes")
    if not EMAIL.match(meta.get("email", "")):
        problems.append("email is not a valid address")
    if not re.match(r"^\d+(\.\d+)*$", meta.get("version", "").strip()):
        problems.append("version: only digits and dots")
    for flag in BOOLEAN:
        if flag in meta and meta[flag].strip().lower() not in ("true", "false", "1", "0"):
            problems.append(f"{flag} is not a boolean")
    return problems, meta


def test_built_zip_passes_the_validator(plugin_zip):
    problems, meta = validate(plugin_zip)
    assert problems == []
    assert meta["qgisMinimumVersion"] == "3.22"
    assert meta["hasProcessingProvider"] == "yes"
    zf = zipfile.ZipFile(plugin_zip)
    assert zf.read(f"pushbroom_qgis/{meta['icon']}")[:8] == b"\x89PNG\r\n\x1a\n"


def test_validator_rules_catch_what_the_site_rejects(tmp_path):
    # the rules above are not vacuous: each bad zip is refused
    good_meta = (ROOT / "metadata.txt").read_text(encoding="utf-8")

    def make(name, entries):
        p = tmp_path / name
        with zipfile.ZipFile(p, "w") as z:
            for n, data in entries:
                z.writestr(n, data)
        return p

    base = [
        ("pushbroom_qgis/", ""),
        ("pushbroom_qgis/__init__.py", ""),
        ("pushbroom_qgis/LICENSE", "MIT"),
        ("pushbroom_qgis/icons/icon.png", "x"),
    ]
    assert validate(make("ok.zip", base + [("pushbroom_qgis/metadata.txt", good_meta)]))[0] == []
    cases = {
        "pyc": base + [("pushbroom_qgis/metadata.txt", good_meta), ("pushbroom_qgis/a.pyc", "")],
        "macosx": base + [("pushbroom_qgis/metadata.txt", good_meta), ("__MACOSX/x", "")],
        "dotdot": base + [("pushbroom_qgis/metadata.txt", good_meta), ("pushbroom_qgis/../x", "")],
        "license": [e for e in base if "LICENSE" not in e[0]]
        + [("pushbroom_qgis/metadata.txt", good_meta)],
        "percent": base + [("pushbroom_qgis/metadata.txt", good_meta + "tags=100% raster\n")],
        "url": base
        + [
            (
                "pushbroom_qgis/metadata.txt",
                good_meta.replace("repository=", "repository=http://repo\nx_old_repository="),
            )
        ],
        "email": base
        + [("pushbroom_qgis/metadata.txt", re.sub(r"(?m)^email=.*$", "email=nobody", good_meta))],
    }
    for name, entries in cases.items():
        assert validate(make(f"{name}.zip", entries))[0], name


def build(tmp_path, *args):
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_plugin.py"), "-o", str(tmp_path), *args],
        capture_output=True,
        text=True,
    )


def test_release_build_refuses_placeholders_and_set_overrides(tmp_path):
    res = build(tmp_path / "a", "--release")
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "--release" in res.stderr and "email" in res.stderr
    res = build(
        tmp_path / "b",
        "--release",
        "--set",
        "email=maintainer@pbsensor.org",
        "--set",
        "repository=https://codeberg.org/pbsensor/pbsensor",
        "--set",
        "tracker=https://codeberg.org/pbsensor/pbsensor/issues",
        "--set",
        "homepage=https://pbsensor.org",
    )
    assert res.returncode == 0, res.stderr
    z = zipfile.ZipFile(res.stdout.strip().splitlines()[-1])
    problems, meta = validate(z.filename and __import__("pathlib").Path(z.filename))
    assert problems == []
    assert meta["email"] == "maintainer@pbsensor.org"
    assert meta["tracker"] == "https://codeberg.org/pbsensor/pbsensor/issues"
    # everything else as committed
    committed = configparser.ConfigParser(interpolation=None)
    committed.optionxform = str
    committed.read_string((ROOT / "metadata.txt").read_text(encoding="utf-8"))
    for k, v in committed.items("general"):
        if k not in ("email", "repository", "tracker", "homepage"):
            assert meta[k] == v, k


@pytest.mark.parametrize("bad", ["email", "=x", "about=two\nlines"])
def test_bad_set_is_one_line_error(tmp_path, bad):
    res = build(tmp_path, "--set", bad)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) <= 3  # argparse usage + error, or ours
    assert "Traceback" not in res.stderr
