"""Compiled chunk kernels (optional: numba, the ``fast`` extra) for
:class:`~pbsensor.sensor.model.PushbroomModel` on the sphere (``localize``,
``project``) and :class:`~pbsensor.sensor.product_model.ProductModel` on WGS 84
(``localize``, ``project``); the kernels themselves are in
:mod:`pbsensor.sensor._kernels_numba`.

Why: the numpy chunk kernels run ~100 array operations per chunk, and numpy releases
the GIL only inside each of them.  On two threads, every operation ends with a GIL
handoff, and the arrays of a chunk (65536 points, a few MB) stream through the caches
the cores share: the numpy threads get 75-85 % of what two independent processes get
(``benchmarks/bench_model.py`` measures both in the same run).  A compiled kernel does
a whole chunk without the GIL, in blocks of points whose intermediates stay in L1, its
branch-free passes vectorized by the compiler: the threads then scale like independent
processes, and one thread is faster too.

The kernels evaluate the numpy path's formulas: the row table's quadratic cells, the
intersection (sphere; WGS 84 raised ellipsoid and closed-form height step), the
closed-form root of the view-plane quadratic per cell, the first-guess polynomial, the
near-reference series for the angles.  Results agree with the numpy path to ~1e-12 deg
and ~1e-8 px with the same statuses (``tests/test_compiled.py``).  Points a kernel does
not handle (rows outside the row table; on WGS 84 grazing rays, heights above 12.5
km, points outside the correction field's box and inputs not finite) come back flagged
:data:`FALLBACK` and the caller runs the numpy path on them, point by point.

``PBSENSOR_JIT=0`` (or ``off``, ``false``, ``no``) turns the kernels off; without numba
they are off.  Each kernel is compiled on its first call (1-4 s; a product's localize
~15 s, a projection 20-30 s) and cached on disk by numba; a new process loads the
kernels it calls from the cache (~0.1 s each) after importing numba (~1 s); a call of
fewer than :data:`MIN_POINTS` points does not import numba while no larger call has.
A kernel that fails to compile raises on that first call (numba's error): the suite
compiles every kernel.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import threading
import warnings
from typing import Any, Optional

import numpy as np

__all__ = ["ENV_VAR", "FALLBACK", "kernels", "reference_array"]

#: The environment variable that turns the compiled kernels off (``0``).
ENV_VAR = "PBSENSOR_JIT"
#: Status code of a point the kernel left to the numpy path (never returned to users).
FALLBACK = 127
#: How the product kernels find a row's cell in the row table: even cells (the floor
#: of the row in steps), near-even ones (every edge less than a mean step from that
#: grid: the grid's cell or a neighbour), any (a lookup table of bins finer than the
#: smallest cell: its cell or the next)
LOC_UNIFORM, LOC_NEAR, LOC_LUT = 0, 1, 2

_OFF = ("0", "off", "false", "no")
_lock = threading.Lock()
_built: dict = {}


def enabled() -> bool:
    """Whether the environment allows the compiled kernels (``PBSENSOR_JIT``)."""
    return os.environ.get(ENV_VAR, "").strip().lower() not in _OFF


#: A call of fewer points does not load numba (~1 s to import): the numpy path answers
#: it in ~10-20 ms.  Once loaded (by a larger call), every call takes the kernels.
MIN_POINTS = 1 << 16


def kernels(n: Optional[int] = None) -> Optional[Any]:
    """The compiled kernels (the module :mod:`pbsensor.sensor._kernels_numba`), or
    None: turned off by ``PBSENSOR_JIT=0``, numba not installed (or failing to
    import, which is reported once as a warning), or not loaded yet and the call of
    ``n`` points (None: load) smaller than :data:`MIN_POINTS`."""
    if not enabled():
        return None
    if "k" not in _built:
        if n is not None and n < MIN_POINTS:
            return None
        with _lock:
            if "k" not in _built:
                _built["k"] = _build()
    return _built["k"]


def reference_array(cache: dict) -> Any:
    """The near reference of a model (``cache["near"]``: (lon0_deg, lat0_deg) or None,
    :func:`pbsensor.sensor.model.near_reference`) as the kernels take it:
    ``(lon0_deg, lat0_deg, cos lon0, sin lon0, cos lat0, sin lat0, 1)``, zeros when
    there is none (also while ``near_reference`` localizes the centre itself, and for
    a scene on the antimeridian: the kernels then take atan2, sin and cos).  Cached
    in ``cache`` with the reference it was made from."""
    near = cache.get("near")
    got = cache.get("compiled_ref")
    if got is None or got[0] != near:
        ref = np.zeros(7)
        # the kernels' series reach NEAR = 0.05 rad from the reference: none within
        # twice that of the antimeridian, so that the longitudes stay in [-180, 180]
        # (as the numpy path's near series, pbsensor.geodesy._near)
        if near is not None and abs(near[0]) < 180.0 - 2.0 * np.degrees(0.05):
            lo0, la0 = np.radians(near[0]), np.radians(near[1])
            ref[:] = (near[0], near[1], np.cos(lo0), np.sin(lo0), np.cos(la0), np.sin(la0), 1)
        got = (near, ref)
        cache["compiled_ref"] = got
    return got[1]


def _build() -> Optional[Any]:
    try:
        # optional accelerator (the `fast` extra); the numpy path needs nothing
        import numba  # noqa: F401
    except ImportError:
        return None
    name = f"{__package__}._kernels_numba"
    if importlib.util.find_spec(name) is None:  # a core without it (the QGIS plugin's)
        return None
    try:
        # by name, not by an import statement: the module imports numba at its top, and
        # only this call (never `import pbsensor`) may load it; it compiles the kernels
        # or loads them from numba's cache
        return importlib.import_module(name)
    except Exception as exc:  # a numba that cannot compile here: numpy path, said once
        warnings.warn(
            f"pbsensor: the compiled kernels are not available ({exc}); using the numpy "
            f"path (set {ENV_VAR}=0 to silence)",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
