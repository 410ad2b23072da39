#!/usr/bin/env python3
"""Build the installable QGIS plugin zip (``make plugin``).

The zip holds one folder, ``pushbroom_qgis/``, with the plugin code, the top-level
``metadata.txt``, a ``LICENSE`` and the pbsensor core vendored as the plugin's subpackage
``pushbroom_qgis/_vendor/pbsensor`` (imported as ``pushbroom_qgis._vendor.pbsensor``, never
put on ``sys.path``), so that QGIS's Plugin Manager ("Install from ZIP") installs
everything without pip.

What goes in: only files that git tracks (``git ls-files``) under ``pushbroom_qgis/`` and
``pbsensor/``, never untracked or ignored files (a stray ``credentials.json``, build
leftovers, caches), minus :data:`EXCLUDE_SUFFIXES` and :data:`CORE_EXCLUDE`: the core's
command line (``pbsensor/cli`` needs click, which QGIS's Python lacks, and the plugin
never uses it) and its numba kernels (QGIS's Python has no numba: the core takes its
numpy path).  The archive is reproducible (sorted entries, fixed timestamps)
and passes the rules of plugins.qgis.org's validator (tests/qgis/test_validator.py).

Metadata: ``metadata.txt`` as committed, with ``--set KEY=VALUE`` overriding fields
(e.g. the repository, tracker and homepage URLs and the contact e-mail of a fork).
``--release`` refuses to build while a field still holds a value of
:data:`PLACEHOLDERS` (no-reply e-mail, unpublished URLs).

Usage::

    python scripts/build_plugin.py                 # -> dist/pushbroom_qgis-<version>.zip
    python scripts/build_plugin.py -o /tmp/out     # into another folder
    python scripts/build_plugin.py --install DIR   # also unpack into a QGIS plugins folder
    python scripts/build_plugin.py --release --set email=me@example.org \\
        --set repository=https://... --set tracker=https://... --set homepage=https://...

``--install`` refuses archives with absolute, ``..`` or out-of-folder entries and
replaces the installed folder only once the new one is completely unpacked.

Bad input (missing metadata field, version mismatch, missing icon, not a git checkout)
is one line on stderr and exit status 2; nothing is half-written (temporary + rename).
"""

from __future__ import annotations

import argparse
import configparser
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

ROOT = Path(__file__).resolve().parent.parent
PLUGIN = "pushbroom_qgis"
CORE = "pbsensor"
#: where the core goes inside the plugin folder
VENDOR = "_vendor"
REQUIRED = (
    "name",
    "qgisMinimumVersion",
    "description",
    "about",
    "version",
    "author",
    "email",
    "repository",
    "tracker",
    "tags",
    "homepage",
    "experimental",
    "icon",
)
EXCLUDE_SUFFIXES = (".pyc", ".pyo", ".orig", ".rej", ".swp", "~")
#: Paths of the core (relative to ``pbsensor/``) left out of the zip: the command line
#: (click), its ``python -m pbsensor`` entry point, and the numba kernels (QGIS's Python
#: has no numba; without the module the core takes its numpy path, as it does without
#: numba).
CORE_EXCLUDE = ("cli", "__main__.py", "sensor/_kernels_numba.py")
#: metadata values that are not a real, published contact/location: ``--release``
#: refuses them (a substring match, case-insensitive)
PLACEHOLDERS = {
    "email": ("noreply", "no-reply", "example."),
    "repository": ("example.", "github.com/pbsensor/pbsensor"),
    "tracker": ("example.", "github.com/pbsensor/pbsensor"),
    "homepage": ("example.", "github.com/pbsensor/pbsensor"),
}
DATE = (2020, 1, 1, 0, 0, 0)
MIT = """MIT License

Copyright (c) pbsensor developers

Permission is hereby granted, free of charge, to any person obtaining a copy
of this software and associated documentation files (the "Software"), to deal
in the Software without restriction, including without limitation the rights
to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
"""


class BuildError(Exception):
    pass


def parse_metadata(text: str, source: str) -> dict:
    """The ``[general]`` fields of a metadata.txt text; BuildError when one is missing."""
    parser = configparser.ConfigParser(interpolation=None)
    parser.optionxform = str
    try:
        parser.read_string(text, source=source)
    except configparser.Error as exc:
        raise BuildError(f"{source}: cannot read: {exc}") from None
    if not parser.has_section("general"):
        raise BuildError(f"{source}: no [general] section")
    meta = dict(parser.items("general"))
    for key in REQUIRED:
        if not meta.get(key, "").strip():
            raise BuildError(f"{source}: field '{key}' is missing or empty")
    return meta


def read_metadata(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BuildError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return parse_metadata(text, str(path))


def set_metadata(text: str, overrides: dict, source: str) -> str:
    """``text`` with the ``[general]`` fields of ``overrides`` replaced (one-line values;
    a field not yet there is appended).  Comments and order are kept."""
    lines = text.splitlines()
    done = set()
    for key, value in overrides.items():
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", key):
            raise BuildError(f"--set {key}=...: not a metadata field name")
        if "\n" in value or "\r" in value or not value.strip():
            raise BuildError(f"--set {key}=...: the value must be one non-empty line")
    out = []
    in_general = False
    for line in lines:
        m = re.match(r"\s*\[(.+)\]\s*$", line)
        if m:
            if in_general:
                out += [f"{k}={v}" for k, v in overrides.items() if k not in done]
                done |= set(overrides)
            in_general = m.group(1).strip() == "general"
            out.append(line)
            continue
        k = line.split("=", 1)[0].strip() if "=" in line and not line[:1].isspace() else None
        if in_general and k in overrides:
            out.append(f"{k}={overrides[k]}")
            done.add(k)
            continue
        if (
            in_general
            and k is None
            and line[:1].isspace()
            and out
            and out[-1].split("=", 1)[0].strip() in overrides
        ):
            continue  # continuation line of a replaced multi-line value
        out.append(line)
    if in_general:
        out += [f"{k}={v}" for k, v in overrides.items() if k not in done]
    new = "\n".join(out) + "\n"
    parse_metadata(new, source)
    return new


def placeholder_fields(meta: dict) -> list:
    """The fields of ``meta`` that still hold a placeholder (see :data:`PLACEHOLDERS`)."""
    return [k for k, bad in PLACEHOLDERS.items() if any(b in meta.get(k, "").lower() for b in bad)]


def core_version(root: Path = ROOT) -> str:
    text = (root / CORE / "_version.py").read_text(encoding="utf-8")
    m = re.search(r"__version__\s*=\s*['\"]([^'\"]+)['\"]", text)
    if not m:
        raise BuildError(f"{root / CORE / '_version.py'}: no __version__")
    return m.group(1)


def tracked_files(root: Path = ROOT) -> list:
    """The files git tracks under ``pushbroom_qgis/`` and ``pbsensor/`` (relative POSIX
    paths, sorted), that exist in the working tree.  Untracked and ignored files are
    never listed: only these go into the zip."""
    try:
        res = subprocess.run(
            ["git", "-C", str(root), "ls-files", "-z", "--cached", "--", PLUGIN, CORE],
            capture_output=True,
            check=False,
        )
    except OSError as exc:
        raise BuildError(
            f"git: cannot run it ({exc.strerror or exc}); the build lists the files git tracks"
        ) from None
    if res.returncode != 0:
        first = res.stderr.decode("utf-8", "replace").strip().splitlines()[:1]
        raise BuildError(
            f"{root}: not a git checkout ({first[0] if first else 'git ls-files failed'}); "
            "the zip is built from the files git tracks"
        )
    names = [n for n in res.stdout.decode("utf-8").split("\0") if n]
    return sorted(n for n in names if (root / n).is_file())


def _wanted(rel: str) -> bool:
    parts = rel.split("/")
    return not (
        rel.endswith(EXCLUDE_SUFFIXES)
        or any(p.startswith(".") or p == "__pycache__" for p in parts)
    )


def entries(root: Path = ROOT, overrides: dict | None = None) -> list:
    """``(archive name, bytes)`` of every file of the zip, sorted."""
    meta_path = root / "metadata.txt"
    read_metadata(meta_path)  # one-line error when unreadable or incomplete
    text = meta_path.read_text(encoding="utf-8")
    if overrides:
        text = set_metadata(text, overrides, str(meta_path))
    meta = parse_metadata(text, str(meta_path))
    version = core_version(root)
    if meta["version"] != version:
        raise BuildError(
            f"{meta_path}: field 'version' is {meta['version']}, but pbsensor is "
            f"{version}; keep them equal"
        )
    out = {}
    for rel in tracked_files(root):
        if not _wanted(rel):
            continue
        top, _sep, sub = rel.partition("/")
        if top == PLUGIN:
            if sub.split("/")[0] == VENDOR and sub.count("/") > 1:
                continue  # the core goes there from pbsensor/ below, never a stale copy
            out[rel] = (root / rel).read_bytes()
        elif top == CORE and not any(sub == e or sub.startswith(e + "/") for e in CORE_EXCLUDE):
            out[f"{PLUGIN}/{VENDOR}/{CORE}/{sub}"] = (root / rel).read_bytes()
    out[f"{PLUGIN}/metadata.txt"] = text.encode("utf-8")
    lic = root / "LICENSE"
    out[f"{PLUGIN}/LICENSE"] = lic.read_bytes() if lic.exists() else MIT.encode()
    icon = f"{PLUGIN}/{meta['icon'].lstrip('./')}"
    if icon not in out:
        raise BuildError(f"{meta_path}: icon '{meta['icon']}' is not in {PLUGIN}/ (tracked)")
    for need in (f"{PLUGIN}/__init__.py", f"{PLUGIN}/{VENDOR}/__init__.py"):
        if need not in out:
            raise BuildError(f"{root}: {need} is not tracked by git")
    if f"{PLUGIN}/{VENDOR}/{CORE}/__init__.py" not in out:
        raise BuildError(f"{root / CORE}: no tracked __init__.py")
    return sorted(out.items())


def build(
    output_dir: Path = ROOT / "dist",
    *,
    root: Path = ROOT,
    overrides: dict | None = None,
    release: bool = False,
) -> Path:
    """Write ``pushbroom_qgis-<version>.zip`` into ``output_dir``; returns its path."""
    items = entries(root, overrides)
    meta = parse_metadata(dict(items)[f"{PLUGIN}/metadata.txt"].decode("utf-8"), "metadata.txt")
    if release:
        bad = placeholder_fields(meta)
        if bad:
            raise BuildError(
                f"--release: {', '.join(bad)} still hold placeholder values "
                f"({', '.join(meta[k] for k in bad)}); give the real ones with --set KEY=VALUE"
            )
    version = meta["version"]
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    target = output_dir / f"{PLUGIN}-{version}.zip"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=output_dir)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            dirs = set()
            for name, _ in items:
                parts = name.split("/")[:-1]
                dirs |= {"/".join(parts[: k + 1]) + "/" for k in range(len(parts))}
            for d in sorted(dirs):  # explicit folder entries (first entry: the plugin folder)
                zi = zipfile.ZipInfo(d, DATE)
                zi.external_attr = (0o40755 << 16) | 0x10
                zf.writestr(zi, b"")
            for name, data in items:
                zi = zipfile.ZipInfo(name, DATE)
                zi.compress_type = zipfile.ZIP_DEFLATED
                zi.external_attr = 0o100644 << 16
                zf.writestr(zi, data)
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return target


def check_entries(zf: zipfile.ZipFile, source: str) -> list:
    """The entry names of ``zf``, after refusing (BuildError) any entry that is absolute,
    has a drive or a backslash, a ``..`` or ``.`` part, is a symbolic link, or lies outside
    the ``pushbroom_qgis/`` folder: extracting it could write anywhere."""
    names = []
    for info in zf.infolist():
        n = info.filename
        p = PurePosixPath(n)
        mode = (info.external_attr >> 16) & 0o170000
        why = None
        if n.startswith("/") or p.is_absolute():
            why = "an absolute path"
        elif "\\" in n or re.match(r"^[A-Za-z]:", n):
            why = "a Windows path"
        elif any(part in ("..", ".") for part in n.rstrip("/").split("/")):
            why = "a '..' or '.' component"
        elif mode == 0o120000:
            why = "a symbolic link"
        elif p.parts[:1] != (PLUGIN,):
            why = f"outside the {PLUGIN}/ folder"
        if why:
            raise BuildError(f"{source}: entry {n!r} is {why}; refusing to extract")
        names.append(n)
    if not names:
        raise BuildError(f"{source}: empty archive")
    return names


def install(zip_path: Path, plugins_dir: Path) -> Path:
    """Unpack the zip into a QGIS plugins folder, as the Plugin Manager does, after
    :func:`check_entries`; the old ``pushbroom_qgis/`` is replaced only once the new one is
    completely unpacked (beside it, then renamed)."""
    plugins_dir = Path(plugins_dir)
    plugins_dir.mkdir(parents=True, exist_ok=True)
    dest = plugins_dir / PLUGIN
    try:
        zf = zipfile.ZipFile(zip_path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise BuildError(f"{zip_path}: not a zip file ({exc})") from None
    with zf:
        check_entries(zf, str(zip_path))
        staging = Path(tempfile.mkdtemp(prefix=f".{PLUGIN}.", dir=plugins_dir))
        try:
            for info in zf.infolist():
                target = staging / info.filename
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            old = None
            if dest.exists() or dest.is_symlink():
                old = plugins_dir / f".{PLUGIN}.old-{os.getpid()}"
                os.replace(dest, old)
            os.replace(staging / PLUGIN, dest)
            if old is not None:
                shutil.rmtree(old) if old.is_dir() and not old.is_symlink() else old.unlink()
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return dest


# ------------------------------------------------------------------ translations
TS_PATH = f"{PLUGIN}/i18n/{PLUGIN}.ts"
#: translation context of the module-level ``tr()`` of a plugin module (default: ui.tr's)
TR_CONTEXTS = {"processing_provider.py": "PushbroomProcessing"}
DEFAULT_TR_CONTEXT = "PushbroomSensor"


def _python_messages(path: Path, rel: str):
    """``(context, text)`` of every ``self.tr("...")``, ``tr("...")`` and
    ``tr_noop("...")`` with a literal text in a plugin module."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    module_ctx = TR_CONTEXTS.get(Path(rel).name, DEFAULT_TR_CONTEXT)

    def visit(node, cls):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                visit(child, child.name)
                continue
            if isinstance(child, ast.Call) and child.args:
                f, a = child.func, child.args[0]
                lit = isinstance(a, ast.Constant) and isinstance(a.value, str)
                if lit and isinstance(f, ast.Attribute) and f.attr == "tr" and cls:
                    if isinstance(f.value, ast.Name) and f.value.id == "self":
                        out.append((cls, a.value))
                elif lit and isinstance(f, ast.Name) and f.id in ("tr", "tr_noop"):
                    out.append((module_ctx, a.value))
            visit(child, cls)

    visit(tree, None)
    return out


def _ui_messages(path: Path):
    """``(context, text)`` of the translatable strings of a Designer file (context: its
    form's name, as ``uic`` translates them)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    top = root.find("widget")
    ctx = top.get("name") if top is not None else path.stem
    return [
        (ctx, el.text)
        for el in root.iter("string")
        if el.text and el.text.strip() and el.get("notr") != "true"
    ]


def ts_text(root: Path = ROOT) -> str:
    """The Qt Linguist template (``.ts``) of every translatable string of the plugin:
    its ``.py`` (tracked by git) and ``.ui`` files; sorted contexts, messages in order of
    first appearance, no locations (stable under edits elsewhere)."""
    from xml.sax.saxutils import escape

    msgs: dict = {}
    for rel in tracked_files(root):
        if not rel.startswith(f"{PLUGIN}/") or f"/{VENDOR}/" in rel:
            continue
        path = root / rel
        found = (
            _python_messages(path, rel)
            if rel.endswith(".py")
            else _ui_messages(path)
            if rel.endswith(".ui")
            else []
        )
        for ctx, text in found:
            msgs.setdefault(ctx, [])
            if text not in msgs[ctx]:
                msgs[ctx].append(text)
    out = ['<?xml version="1.0" encoding="utf-8"?>', "<!DOCTYPE TS>", '<TS version="2.1">']
    for ctx in sorted(msgs):
        out += ["<context>", f"    <name>{escape(ctx)}</name>"]
        for text in msgs[ctx]:
            out += [
                "    <message>",
                f"        <source>{escape(text)}</source>",
                '        <translation type="unfinished"></translation>',
                "    </message>",
            ]
        out.append("</context>")
    out.append("</TS>")
    return "\n".join(out) + "\n"


def update_ts(root: Path = ROOT) -> Path:
    path = root / TS_PATH
    path.parent.mkdir(parents=True, exist_ok=True)
    text = ts_text(root)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def _key_value(text: str):
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Build the pushbroom_qgis plugin zip.")
    ap.add_argument(
        "-o", "--output", default=str(ROOT / "dist"), help="folder of the zip (default: dist/)"
    )
    ap.add_argument(
        "--install",
        metavar="PLUGINS_DIR",
        help="also unpack it into this QGIS plugins folder, e.g. "
        "~/.local/share/QGIS/QGIS3/profiles/default/python/plugins",
    )
    ap.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        type=_key_value,
        action="append",
        default=[],
        help="override a metadata.txt field in the zip (repeatable), e.g. "
        "--set repository=https://host/you/pbsensor",
    )
    ap.add_argument(
        "--release",
        action="store_true",
        help="refuse to build while e-mail/repository/tracker/homepage are placeholders",
    )
    ap.add_argument(
        "--update-ts",
        action="store_true",
        help=f"write the translation template {TS_PATH} from the plugin's tr() strings "
        "and .ui files, and do nothing else",
    )
    ap.add_argument("--root", default=str(ROOT), help=argparse.SUPPRESS)  # another checkout (tests)
    args = ap.parse_args(argv)
    if args.update_ts:
        try:
            print(update_ts(Path(args.root)))
        except (BuildError, OSError, SyntaxError) as exc:
            print(f"Error: {exc}", file=sys.stderr)
            return 2
        return 0
    try:
        path = build(
            Path(args.output),
            root=Path(args.root),
            overrides=dict(args.overrides),
            release=args.release,
        )
        print(path)
        if args.install:
            print(install(path, Path(args.install).expanduser()))
    except BuildError as exc:
        print(f"Error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"Error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
