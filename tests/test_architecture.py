"""The package's layers, checked on its source (docs/design.md, "Layers").

Every module belongs to a layer; a module imports only from layers below its own, or
from its own package.  The check reads every import statement of every module with
``ast`` (module level, ``if`` blocks and function bodies alike), so an in-function
import cannot hide a cycle or an upward dependency.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import sys
from pathlib import Path

import pytest
from _shared import importable

import pbsensor

PKG = Path(pbsensor.__file__).parent

#: Layer of each top-level module or subpackage of pbsensor, lowest first.  A module
#: may import a module of a lower layer, or one of its own group (same subpackage, or
#: the base modules among themselves); nothing else.
LAYERS = {
    "_version": 0,
    "errors": 0,
    "enums": 0,
    "_batch": 0,
    "_validate": 0,
    "_limits": 0,
    "_parallel": 0,
    "geodesy": 1,
    "attitude": 2,
    "platforms": 2,
    "sensor": 3,
    "readers": 4,
    "io": 5,
    "gis": 6,
    "refine": 7,
    "catalog": 8,
    "cli": 9,
    "__init__": 10,
    "__main__": 10,
}
BASE = {"_version", "errors", "enums", "_batch", "_validate", "_limits", "_parallel"}

#: Third-party stacks that may be imported inside a function (optional or heavy); every
#: such import carries a one-line reason (a comment on its line or just above it).
OPTIONAL_STACKS = {
    "scipy",
    "shapely",
    "pyproj",
    "rasterio",
    "osgeo",
    "qpsolvers",
    "osqp",
    "matplotlib",
    "qgis",
    "PyQt5",
    "dask",
    "distributed",
    "pystac",
    "zarr",
    "numba",
}


def _modules():
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        out[name] = path
    return out


MODULES = _modules()


def _group(name: str) -> str:
    parts = name.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(module: str, node) -> list:
    """The pbsensor modules an import statement loads (``from .x import y`` loads
    ``.x.y`` when that is a module)."""
    path = MODULES[module]
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "pbsensor"]
    src = _resolve(module, path.name == "__init__.py", node)
    if src.split(".")[0] != "pbsensor":
        return []
    out = [src]
    for a in node.names:
        if f"{src}.{a.name}" in MODULES:
            out.append(f"{src}.{a.name}")
    return out


def _imports():
    """(module, line, target, in_function) for every pbsensor-internal import."""
    rows = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        in_fn = set()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                in_fn.update(id(n) for n in ast.walk(fn))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for tgt in _targets(name, node):
                    rows.append((name, node.lineno, tgt, id(node) in in_fn))
    return rows


IMPORTS = _imports()


def test_every_module_has_a_layer():
    missing = sorted({_group(m) for m in MODULES} - set(LAYERS))
    assert not missing, f"modules or packages without a layer in LAYERS: {missing}"


def test_no_upward_or_sideways_import():
    bad = []
    for mod, line, tgt, _ in IMPORTS:
        a, b = _group(mod), _group(tgt)
        if tgt == "pbsensor" and mod != "pbsensor":
            bad.append(f"{MODULES[mod]}:{line}: imports the top-level package")
            continue
        same = a == b or (a in BASE and b in BASE)
        if not same and not LAYERS[b] < LAYERS[a]:
            bad.append(f"{MODULES[mod]}:{line}: {mod} (layer {a}) imports {tgt} (layer {b})")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = {m: set() for m in MODULES}
    for mod, _, tgt, _ in IMPORTS:
        if tgt in graph and tgt != mod:
            graph[mod].add(tgt)
    # Tarjan's strongly connected components
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10000))
    for v in graph:
        if v not in index:
            visit(v)
    # a package importing its own submodules is not a cycle unless they import it back
    assert not sccs, f"import cycles: {sccs}"


def test_internal_imports_are_at_module_level():
    bad = [f"{MODULES[m]}:{line}: {t}" for m, line, t, fn in IMPORTS if fn]
    assert not bad, "in-function imports of pbsensor modules:\n" + "\n".join(bad)


def test_in_function_imports_are_optional_stacks_with_a_reason():
    bad = []
    for path in MODULES.values():
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        tree = ast.parse(text)
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if not isinstance(node, (ast.Import, ast.ImportFrom)):
                    continue
                if isinstance(node, ast.ImportFrom) and node.level:
                    continue  # internal: reported by the test above
                top = (
                    node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                ).split(".")[0]
                if top == "pbsensor":
                    continue
                where = f"{path}:{node.lineno}"
                if top not in OPTIONAL_STACKS:
                    bad.append(f"{where}: {top} imported in a function (move it to the top)")
                    continue
                k = node.lineno - 1
                while (
                    k > 0
                    and "#" not in lines[k]
                    and lines[k - 1].lstrip().startswith(("import ", "from "))
                ):
                    k -= 1
                if "#" not in lines[k] and not lines[k - 1].lstrip().startswith("#"):
                    bad.append(f"{where}: {top} imported in a function without a reason")
    assert not bad, "\n".join(bad)


def _packages():
    return ["pbsensor"] + [
        i.name for i in pkgutil.walk_packages(pbsensor.__path__, "pbsensor.") if i.ispkg
    ]


@pytest.mark.parametrize("pkg_name", _packages())
def test_no_name_shadows_a_submodule(pkg_name):
    """``pbsensor.footprint`` may be a function only because no module has that name:
    a package never binds a submodule's name to something else."""
    pkg = importlib.import_module(pkg_name)
    for info in pkgutil.iter_modules(pkg.__path__):
        if not importable(f"{pkg_name}.{info.name}"):
            continue
        sub = importlib.import_module(f"{pkg_name}.{info.name}")
        assert getattr(pkg, info.name) is sub, f"{pkg_name}.{info.name} is not the module"


def test_public_names_of_the_top_level_package():
    """Every public name of 0.1's ``pbsensor/__init__.py`` is still there."""
    names = [
        "__version__",
        "SphericalEarth",
        "WGS84Earth",
        "Status",
        "Instrument",
        "PRESETS",
        "CircularOrbit",
        "StateVectorEphemeris",
        "UCLKeplerPlatform",
        "PolynomialPlatform",
        "PolynomialAttitude",
        "OrbitAttitude",
        "guidance",
        "PushbroomModel",
        "Transformer",
        "Scene",
        "load_scene",
        "save_scene",
        "RPC",
        "FitReport",
        "fit_rpc",
        "footprint",
        "GcpSet",
        "read_gcps",
        "refine_attitude",
        "Refinement",
        "PbsensorError",
        "InputError",
        "SceneError",
        "GcpError",
        "RpcError",
        "ProjectionError",
    ]
    missing = [n for n in names if not hasattr(pbsensor, n)]
    assert not missing
    assert set(names) <= set(pbsensor.__all__)


def test_every_exception_class_lives_in_errors():
    import pbsensor.errors as errors

    for name in MODULES:
        if not importable(name):
            continue
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if (
                isinstance(obj, type)
                and issubclass(obj, BaseException)
                and obj.__module__.startswith("pbsensor")
            ):
                assert obj.__module__ == "pbsensor.errors", f"{name}.{attr}"
                assert getattr(errors, obj.__name__) is obj


def test_bad_options_are_pbsensor_errors_and_value_errors():
    """The options dataclasses refuse a bad argument with one error class that the CLI
    turns into one line (PbsensorError) and that old callers still catch (ValueError)."""
    from pbsensor.errors import OptionError
    from pbsensor.gis.options import RpcFitOptions
    from pbsensor.refine.options import RefineOptions, SimulationOptions

    for make in (
        lambda: RefineOptions(n_constraints=10),
        lambda: SimulationOptions(trials=0),
        lambda: RpcFitOptions(n_layers=2),
    ):
        with pytest.raises(OptionError) as info:
            make()
        assert isinstance(info.value, pbsensor.PbsensorError)
        assert isinstance(info.value, ValueError)
    with pytest.raises(OptionError, match="n_constraints"):
        pbsensor.refine_attitude("demo", "missing.csv", n_constraints=10)
