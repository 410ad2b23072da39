"""What the plugin's actions need beyond the pbsensor core: the optional third-party
modules (shapely, scipy, qpsolvers/OSQP), whether this Python has them in a usable
version, and how to install them on this platform.  No Qt here.

The pbsensor core itself is not probed: the plugin zip vendors the core it was built
with (``_vendor/pbsensor``), so the plugin imports its functions directly.  ``import
pbsensor`` needs neither shapely nor scipy (pbsensor imports them inside the functions
that use them), so every action is offered, and one that lacks a module says what to
install (:func:`action_problem`).
"""

from __future__ import annotations

import importlib.util

#: Core dependencies of pbsensor, checked at plugin load (numpy and pyproj come with
#: QGIS; scipy does not on Debian: see :data:`ACTION_MODULES`).  shapely is not needed
#: by the plugin at all.
REQUIRED_MODULES = ("numpy", "pyproj", "scipy")
#: Optional: the OSQP solver behind the attitude QP (a scipy fallback exists).
QP_MODULES = ("qpsolvers", "osqp")
#: What each action needs beyond numpy (checked at load and before each action).
ACTION_MODULES = {
    # the polygon is built as a QgsGeometry from pbsensor's GeoJSON (no shapely), the
    # DEM layer read through QGIS and passed to pbsensor as a grid sampler (no rasterio)
    "footprint": (),
    "footprint_dem": (),
    "refine_global": ("scipy",),  # scipy.optimize.least_squares
    "refine_bundle": ("scipy",),  # scipy.stats.chi2 (the chi-square test)
}
#: Oldest version pbsensor supports, where it matters.
MIN_VERSIONS = {"shapely": (2, 0), "scipy": (1, 10)}
#: Debian/Ubuntu packages: module -> (package, first Debian / Ubuntu release whose
#: package is recent enough for pbsensor).  qpsolvers and osqp are not in Debian.
APT_PACKAGES = {
    "scipy": ("python3-scipy", 12, 23.04),
    "shapely": ("python3-shapely", 13, 24.04),  # Debian 12 has 1.8.5
    "pyproj": ("python3-pyproj", 11, 20.04),
}
#: pip requirement of a module (with its version floor).
PIP_NAMES = {"shapely": "shapely>=2", "scipy": "scipy>=1.10"}


def module_available(name: str) -> bool:
    """True if ``name`` can be imported (without importing it)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def missing_modules(names) -> list:
    """The modules of ``names`` that cannot be imported."""
    return [n for n in names if not module_available(n)]


def _version_tuple(text):
    out = []
    for part in str(text).split(".")[:2]:
        digits = "".join(ch for ch in part if ch.isdigit())
        out.append(int(digits) if digits else 0)
    return tuple(out)


def module_problem(name: str):
    """Why ``name`` cannot be used (not found / too old), or None when it is usable."""
    if not module_available(name):
        return "not found"
    floor = MIN_VERSIONS.get(name)
    if floor is None:
        return None
    try:
        from importlib.metadata import PackageNotFoundError, version

        have = version(name)
    except (ImportError, PackageNotFoundError):  # no metadata: trust the import
        return None
    if _version_tuple(have) < floor:
        return f"version {have} found, pbsensor needs >= {'.'.join(map(str, floor))}"
    return None


def unusable_modules(names) -> dict:
    """module -> problem, for the modules of ``names`` that cannot be used."""
    out = {}
    for n in names:
        p = module_problem(n)
        if p is not None:
            out[n] = p
    return out


def os_release(path="/etc/os-release") -> dict:
    """``/etc/os-release`` as a dict (empty when there is none)."""
    out = {}
    try:
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                k, sep, v = line.strip().partition("=")
                if sep:
                    out[k] = v.strip().strip('"')
    except OSError:
        pass
    return out


def _release_number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return 0.0


def install_hint(packages, system=None, release=None) -> str:
    """How a QGIS user installs ``packages`` into the Python that QGIS runs, for this
    platform (``system``: ``sys.platform`` value; ``release``: ``/etc/os-release``)."""
    import sys

    system = sys.platform if system is None else system
    pkgs = list(dict.fromkeys(packages))
    optional = [p for p in pkgs if p in QP_MODULES]
    tail = (
        " (optional: without them the built-in solver is used)"
        if optional and len(optional) == len(pkgs)
        else ""
    )
    pip = " ".join(f'"{PIP_NAMES[p]}"' if p in PIP_NAMES else p for p in pkgs)
    if system.startswith("win"):
        return (
            f"Install: in the OSGeo4W Shell run: python -m pip install {pip}{tail}; "
            "then restart QGIS."
        )
    if system == "darwin":
        return (
            "Install: in Terminal run: /Applications/QGIS.app/Contents/MacOS/bin/python3 -m "
            f"pip install --user {pip}{tail}; then restart QGIS."
        )
    rel = os_release() if release is None else release
    ids = {rel.get("ID", "")} | set(rel.get("ID_LIKE", "").split())
    if ids & {"debian", "ubuntu"}:
        dist = "ubuntu" if "ubuntu" in ids else "debian"
        num = _release_number(rel.get("VERSION_ID"))
        apt, piped = [], []
        for p in pkgs:
            entry = APT_PACKAGES.get(p)
            ok = entry is not None and num >= (entry[1] if dist == "debian" else entry[2])
            (apt if ok else piped).append(p)
        parts = []
        debs = [APT_PACKAGES[p][0] for p in apt]
        if piped and not module_available("pip"):
            debs.append("python3-pip")
        if debs:
            parts.append("sudo apt install " + " ".join(debs))
        if piped:
            names = " ".join(f'"{PIP_NAMES[p]}"' if p in PIP_NAMES else p for p in piped)
            why = [p for p in piped if p in APT_PACKAGES]
            note = (
                f" ({', '.join(why)}: the {rel.get('PRETTY_NAME', dist)} package is too old)"
                if why
                else ""
            )
            parts.append(f"python3 -m pip install --user --break-system-packages {names}{note}")
        return "Install: " + "; ".join(parts) + f"{tail}; then restart QGIS."
    return (
        f"Install: python3 -m pip install --user {pip} (with the python3 that QGIS "
        f"runs){tail}; then restart QGIS."
    )


def action_problem(key: str):
    """Why an action cannot run here (one line with the install hint), or None."""
    bad = unusable_modules(ACTION_MODULES.get(key, ()))
    if not bad:
        return None
    what = ", ".join(f"{m} ({p})" for m, p in bad.items())
    return f"needs {what}. " + install_hint(list(bad))


def qp_status() -> tuple:
    """``(ok, message)`` about the OSQP solver used by the attitude QP."""
    miss = missing_modules(QP_MODULES)
    if not miss:
        return True, "QP solver: OSQP (via qpsolvers)."
    return False, (
        "QP solver: qpsolvers/OSQP not found, the built-in (scipy fallback) "
        "solver is used. " + install_hint(miss)
    )


def methods() -> list:
    """The refinement methods of the core: ``pbsensor.refine.core.METHODS`` (pointwise,
    global) and the bundle adjustment; the modules they need are checked by
    :func:`method_problem`."""
    # pbsensor: imported when the Refine dialog opens, not when QGIS starts
    from ._vendor.pbsensor.refine.core import METHODS

    return [*METHODS, "bundle"]


def method_problem(method: str):
    """Why a refinement method cannot run in this Python (with the hint), or None."""
    return action_problem(f"refine_{method}")


def bundle_platform_problem(scene):
    """Why the bundle adjustment cannot adjust ``scene``'s platform, or None.

    Supported: Modified UCL Kepler and polynomial platforms, and state vectors (replaced
    by the Kepler platform of the sample at or before row 0, as ``pbsensor bundle``
    does)."""
    from ._vendor.pbsensor.platforms import (
        PolynomialPlatform,
        StateVectorEphemeris,
        UCLKeplerPlatform,
    )

    if getattr(scene.model, "instrument", None) is None:
        return (
            "the scene is a vendor product's model (its own attitude and line of sight): "
            "the bundle adjustment needs the IPOL model; refine its attitude instead"
        )
    orbit = scene.model.orbit
    if isinstance(orbit, (UCLKeplerPlatform, PolynomialPlatform, StateVectorEphemeris)):
        if not all(hasattr(scene.model.attitude, k) for k in ("roll", "pitch", "yaw")):
            return "the attitude model has no roll/pitch/yaw polynomials to adjust"
        return None
    return (
        f"the scene's platform is a {type(orbit).__name__}: the bundle adjustment "
        "(Rodrigues & Machado 2019) needs a UCL Kepler, polynomial or state-vector "
        "platform: load a scene file whose orbit is one of these (in Scene…)"
    )
