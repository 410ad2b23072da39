"""Access to the pbsensor core from the plugin: which APIs exist, which optional
dependencies are missing and how to install them.  No Qt here.

The plugin is built against APIs that land one by one (footprint, refinement, RPC
export); each action is enabled once :func:`api` finds its function.
"""

from __future__ import annotations

import importlib
import importlib.util

#: Core dependencies of pbsensor (the plugin cannot work without them).
REQUIRED_MODULES = ("numpy", "scipy", "pyproj", "shapely")
#: Optional: the OSQP solver behind the attitude QP (a scipy fallback exists).
QP_MODULES = ("qpsolvers", "osqp")

#: public name -> modules to look in (first the package namespace).
_API = {
    "footprint": ("pbsensor", "pbsensor.footprint", "pbsensor.products"),
    "refine_attitude": ("pbsensor", "pbsensor.refine"),
    "read_gcps": ("pbsensor.gcps",),
    "write_gcps": ("pbsensor.gcps",),
    "GcpSet": ("pbsensor.gcps", "pbsensor"),
    "fit_rpc": ("pbsensor", "pbsensor.rpc"),
}


def module_available(name: str) -> bool:
    """True if ``name`` can be imported (without importing it)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def missing_modules(names) -> list:
    """The modules of ``names`` that cannot be imported."""
    return [n for n in names if not module_available(n)]


def api(name: str):
    """The pbsensor function or class ``name``, or None if this pbsensor lacks it."""
    for mod_name in _API.get(name, ("pbsensor",)):
        if not module_available(mod_name):
            continue
        try:
            mod = importlib.import_module(mod_name)
        except ImportError:
            continue
        obj = getattr(mod, name, None)
        if obj is not None and not isinstance(obj, type(importlib)):
            return obj
    return None


def module(name: str):
    """Import ``pbsensor.<name>`` if it exists, else None."""
    full = f"pbsensor.{name}"
    if not module_available(full):
        return None
    return importlib.import_module(full)


def install_hint(packages) -> str:
    """How a QGIS user installs ``packages`` into the Python that QGIS runs."""
    pk = " ".join(packages)
    return (f"Install {pk} into the Python that QGIS uses, then restart QGIS: on Windows "
            f"open the OSGeo4W Shell and run 'python -m pip install {pk}'; on Linux or "
            f"macOS run 'python3 -m pip install --user {pk}' (the python3 QGIS runs).")


def qp_status() -> tuple:
    """``(ok, message)`` about the OSQP solver used by the attitude QP."""
    miss = missing_modules(QP_MODULES)
    if not miss:
        return True, "QP solver: OSQP (via qpsolvers)."
    return False, ("QP solver: qpsolvers/OSQP not found, the pointwise refinement uses the "
                   "scipy fallback. " + install_hint(miss))


def methods() -> list:
    """Refinement methods available in this pbsensor (subset of pointwise/global/bundle)."""
    if api("refine_attitude") is None:
        return []
    mod = module("refine.core")
    return list(getattr(mod, "METHODS", ("pointwise", "global")))
