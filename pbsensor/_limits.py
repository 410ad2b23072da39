"""Input limits and strict number parsing, in one place (base layer: every reader uses it).

Physical limits (an input past them is an error, never a result):

================================  ====================  ===================================
quantity                          limit                 why
================================  ====================  ===================================
ground height ``h``               -12 000 .. 100 000 m  the deepest ocean trench is
                                                        -10 935 m (geoid lows -106 m); the
                                                        Kármán line (100 km) is where the
                                                        "ground" ends; below the Earth's
                                                        centre would give points 5-13° off
latitude                          -90 .. 90°            (no tolerance)
longitude                         -360 .. 360°          both -180..180 and 0..360 spellings
orbit altitude                    80 km .. 100 000 km   no orbit below 80 km; far past GEO
line period ``dwell_time_s``      1e-7 .. 10 s          10 MHz line rate .. 0.1 Hz
scene rows ``n_rows``             1 .. 2^31 - 1         32-bit row index of GDAL and numpy
scene duration                    <= 21 600 s (6 h)     more than 3 orbits of any LEO
================================  ====================  ===================================

Resource limits (the machine, not the physics; each can be raised for a legitimate large
job with the environment variable named, e.g. ``PBSENSOR_MAX_GRID_NODES=200000000``):

================================  ==========  ==============================
quantity                          default     environment variable
================================  ==========  ==============================
grid nodes (geoloc, RPC fit)      20 000 000  ``PBSENSOR_MAX_GRID_NODES``
guidance samples ``n_samples``    100 000     ``PBSENSOR_MAX_GUIDANCE_SAMPLES``
simulator trials                  100 000     ``PBSENSOR_MAX_TRIALS``
simulator GCPs per trial          10 000      ``PBSENSOR_MAX_GCPS``
correction polynomial degree      20          (none: a higher degree is ill-conditioned)
================================  ==========  ==============================

Text limits: JSON nesting 64 levels, integers of at most 30 digits, number texts of at
most 64 characters, CSV fields of at most 1 MiB.  Numbers are strict: a number is
``[+-]digits[.digits][e[+-]digits]`` (no ``1_000``, no ``12.5 degrees north``, no
``nan``/``inf`` words); in JSON a number must be a JSON number, never a string.

>>> parse_number("12.5", path="g.csv", record=1, field="lat")
12.5
>>> try:
...     parse_number("1_000", path="g.csv", record=1, field="lat")
... except InputError as exc:
...     print(exc)
g.csv, record 1, field 'lat': expected a number, got '1_000'
"""

from __future__ import annotations

import json
import math
import os
import re
from typing import Any, Optional, Type

import numpy as np

from .errors import InputError, LimitError

__all__ = [
    "H_MIN_M",
    "H_MAX_M",
    "MAX_ROWS",
    "MAX_DURATION_S",
    "MAX_DEGREE",
    "MAX_JSON_DEPTH",
    "MAX_INT_DIGITS",
    "MAX_CSV_FIELD",
    "parse_number",
    "loads_json",
    "check_height",
    "check_height_range",
    "check_lon_lat",
    "check_scene_size",
    "INSTRUMENT_LIMITS",
    "instrument_problem",
    "resource_limit",
    "check_resource",
]

H_MIN_M = -12_000.0
H_MAX_M = 100_000.0
LAT_MAX_DEG = 90.0
LON_MAX_DEG = 360.0
ALTITUDE_MIN_M = 80_000.0
ALTITUDE_MAX_M = 1.0e8
EARTH_POLAR_RADIUS_M = 6_356_752.0
MIN_ORBIT_SPEED_M_S = 100.0
DWELL_MIN_S = 1.0e-7
DWELL_MAX_S = 10.0
MAX_ROWS = 2**31 - 1
MAX_DURATION_S = 21_600.0
MAX_DEGREE = 20
MIN_BUNDLE_GCPS = 3
MAX_JSON_DEPTH = 64
MAX_INT_DIGITS = 30
MAX_NUMBER_CHARS = 64
MAX_CSV_FIELD = 1 << 20
FOCAL_MIN_M = 1.0e-3
FOCAL_MAX_M = 200.0
PIXEL_MIN_M = 1.0e-7
PIXEL_MAX_M = 1.0e-3
MAX_COLS = 1 << 20
#: reweighting iterations of an RPC fit (the default is 6; it converges in 3 to 5)
MAX_RPC_ITERATIONS = 100

#: the instrument values a scene may have: name -> (lowest, highest, why); see
#: :func:`instrument_problem`
INSTRUMENT_LIMITS = {
    "focal_length_m": (
        FOCAL_MIN_M,
        FOCAL_MAX_M,
        "from a 1 mm phone-camera lens to past the longest space telescope (JWST, 131 m)",
    ),
    "pixel_size_m": (
        PIXEL_MIN_M,
        PIXEL_MAX_M,
        "a detector pitch from 0.1 um (below any light wavelength) to 1 mm "
        "(thermal detectors are 15-50 um)",
    ),
    "dwell_time_s": (DWELL_MIN_S, DWELL_MAX_S, "a 10 MHz to 0.1 Hz line rate"),
    "n_cols": (
        1,
        MAX_COLS,
        "2^20 detectors; the widest line arrays in orbit have about 60 000",
    ),
}

#: resource limits: name -> (default, environment variable)
RESOURCES = {
    "grid nodes": (20_000_000, "PBSENSOR_MAX_GRID_NODES"),
    "guidance samples": (100_000, "PBSENSOR_MAX_GUIDANCE_SAMPLES"),
    "trials": (100_000, "PBSENSOR_MAX_TRIALS"),
    "GCPs per trial": (10_000, "PBSENSOR_MAX_GCPS"),
    # rows x cols x height layers of an RPC fit grid (the default is 21 x 21 x 7 =
    # 3087); 500 000 points make a 156 MB design matrix, and as many again to check it
    "RPC fit points": (500_000, "PBSENSOR_MAX_RPC_FIT_POINTS"),
}

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")


def parse_number(
    value: Any,
    *,
    path: Any = None,
    record: Any = None,
    field: Optional[str] = None,
    text_ok: bool = True,
    error: Type[InputError] = InputError,
) -> float:
    """A finite float from a number or (when ``text_ok``) a strict number text.

    ``bool`` is never a number; a ``str`` is refused when ``text_ok`` is false (a
    JSON string is never a number).  Raises ``error`` naming the file, record and field.
    """

    def fail(msg: str) -> None:
        raise error(msg, path=path, record=record, field=field)

    if isinstance(value, bool):
        fail(f"expected a finite number, got {json.dumps(value)}")
    if isinstance(value, int):
        if abs(value) >= 10**MAX_INT_DIGITS:
            fail(f"integer of more than {MAX_INT_DIGITS} digits; expected a number")
        return float(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            fail(f"expected a finite number, got {value!r}")
        return value
    if not isinstance(value, str) or not text_ok:
        shown = repr(value[:40]) if isinstance(value, str) else repr(value)[:40]
        fail(f"expected a finite number, got {shown}")
    text = value.strip()
    if text == "":
        fail("empty value; expected a number")
    if len(text) > MAX_NUMBER_CHARS:
        fail(f"a number text of {len(text)} characters (more than {MAX_NUMBER_CHARS})")
    if text.lower().lstrip("+-") in ("nan", "inf", "infinity"):
        fail(f"expected a finite number, got {text!r}")
    if not _NUMBER.fullmatch(text):
        fail(f"expected a number, got {text[:40]!r}")
    v = float(text)
    if not math.isfinite(v):
        fail(f"expected a finite number, got {text!r}")
    return v


def _parse_int(text: str) -> int:
    digits = len(text.lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {digits} digits (more than {MAX_INT_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters (more than {MAX_NUMBER_CHARS})")
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"{text} is not a finite number")
    return v


def _parse_constant(text: str) -> float:
    raise ValueError(f"{text} is not a number (JSON has no NaN or Infinity)")


def _no_duplicates(pairs: Any) -> dict:
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"key {k!r} appears twice in one object")
        out[k] = v
    return out


def _depth(doc: Any) -> int:
    """Nesting depth of a parsed JSON document (iterative: no recursion)."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, (dict, list)):
            deepest = max(deepest, d)
            if d > MAX_JSON_DEPTH:
                return d
            stack.extend((c, d + 1) for c in (node.values() if isinstance(node, dict) else node))
    return deepest


def loads_json(
    text: str, *, path: Any = None, error: Type[InputError] = InputError, what: str = "JSON"
) -> Any:
    """``json.loads`` with the limits: nesting, integer digits, finite numbers, no NaN,
    no duplicate key; raises ``error`` (one line, naming ``path``)."""

    # a cheap pre-check, before the C parser recurses: brackets in a row
    if re.search(r"[\[{](?:\s*[\[{]){%d}" % MAX_JSON_DEPTH, text):
        raise LimitError(f"not valid {what}: nested deeper than {MAX_JSON_DEPTH} levels", path=path)
    try:
        doc = json.loads(
            text,
            parse_int=_parse_int,
            parse_float=_parse_float,
            parse_constant=_parse_constant,
            object_pairs_hook=_no_duplicates,
        )
    except json.JSONDecodeError as exc:
        raise error(
            f"not valid {what}: {exc.msg} at line {exc.lineno} column {exc.colno}", path=path
        ) from None
    except RecursionError:
        raise LimitError(
            f"not valid {what}: nested deeper than {MAX_JSON_DEPTH} levels", path=path
        ) from None
    except ValueError as exc:
        raise error(f"not valid {what}: {exc}", path=path) from None
    if _depth(doc) > MAX_JSON_DEPTH:
        raise LimitError(f"not valid {what}: nested deeper than {MAX_JSON_DEPTH} levels", path=path)
    return doc


def check_height(
    h: Any,
    *,
    path: Any = None,
    record: Any = None,
    field: Optional[str] = "h",
    records: Any = None,
    error: Type[InputError] = LimitError,
) -> None:
    """Refuse heights outside [:data:`H_MIN_M`, :data:`H_MAX_M`] (and non-finite ones);
    ``h`` is a number or an array (the first bad element is named, 1-based)."""
    a = np.atleast_1d(np.asarray(h, dtype=float))
    bad = np.flatnonzero(~((a >= H_MIN_M) & (a <= H_MAX_M)))
    if bad.size:
        k = int(bad[0])
        if records is not None:
            rec = records[k]
        else:
            rec = record if record is not None or np.ndim(h) == 0 else k + 1
        raise error(
            f"height {float(a[k])!r} m is outside [{H_MIN_M:g}, {H_MAX_M:g}] m "
            "(below the deepest trench, or above 100 km: not a ground point)",
            path=path,
            record=rec,
            field=field,
        )


def check_height_range(
    lo: float, hi: float, *, reference: Optional[float] = None, path: Any = None
) -> None:
    """A height range inside the height limits that contains ``reference`` (the scene's
    reference height) when given."""
    for h in (lo, hi):
        check_height(h, path=path, field="height range")
    if reference is not None and not lo <= reference <= hi:
        raise LimitError(
            f"the height range [{lo:g}, {hi:g}] m does not contain the scene's reference "
            f"height {reference:g} m",
            path=path,
            field="height range",
        )


def check_lon_lat(
    lon: Any,
    lat: Any,
    *,
    path: Any = None,
    fields: Any = ("lon", "lat"),
    records: Any = None,
    error: Type[InputError] = LimitError,
) -> None:
    """Refuse a latitude outside [-90, 90] or a longitude outside [-360, 360] degrees."""
    for a, lim, name in ((lat, LAT_MAX_DEG, fields[1]), (lon, LON_MAX_DEG, fields[0])):
        arr = np.atleast_1d(np.asarray(a, dtype=float))
        bad = np.flatnonzero(~(np.abs(arr) <= lim))
        if bad.size:
            k = int(bad[0])
            raise error(
                f"{float(arr[k])!r} is outside [-{lim:g}, {lim:g}] degrees",
                path=path,
                record=(records[k] if records is not None else k + 1),
                field=name,
            )


def check_scene_size(
    n_rows: int,
    dwell_time_s: float,
    duration_s: Optional[float] = None,
    *,
    path: Any = None,
    error: Type[InputError] = LimitError,
) -> None:
    """A scene lasting at most :data:`MAX_DURATION_S` of at most :data:`MAX_ROWS` rows."""
    duration = n_rows * dwell_time_s if duration_s is None else duration_s
    if duration > MAX_DURATION_S:
        raise error(
            f"a scene of {duration:.6g} s is longer than {MAX_DURATION_S:g} s (6 hours, "
            "more than 3 orbits); split it into scenes",
            path=path,
            field="duration_s" if duration_s is not None else "n_rows",
        )
    if n_rows > MAX_ROWS:
        raise error(
            f"{n_rows} rows is more than 2^31 - 1 (the 32-bit row index of GDAL and numpy)",
            path=path,
            field="n_rows",
        )


def instrument_problem(name: str, value: float) -> Optional[str]:
    """What is wrong with an instrument value (:data:`INSTRUMENT_LIMITS` ``[name]``),
    or None.  Scene loaders and the sensor classes refuse a focal length, pixel size,
    line period or column count that no camera in orbit can have: such a scene would
    only give absurd points, or arrays too large to allocate, later.

    >>> print(instrument_problem("pixel_size_m", 1.0e-12))  # doctest: +NORMALIZE_WHITESPACE
    expected a pixel size in [1e-07, 0.001] m (a detector pitch from 0.1 um (below any
    light wavelength) to 1 mm (thermal detectors are 15-50 um)), got 1e-12
    >>> instrument_problem("n_cols", 12000) is None
    True
    """
    lo, hi, why = INSTRUMENT_LIMITS[name]
    if lo <= value <= hi:
        return None
    what, unit = {
        "focal_length_m": ("a focal length", " m"),
        "pixel_size_m": ("a pixel size", " m"),
        "dwell_time_s": ("a line period", " s"),
        "n_cols": ("a number of columns", ""),
    }[name]
    return f"expected {what} in [{lo:.10g}, {hi:.10g}]{unit} ({why}), got {value:.6g}"


def resource_limit(name: str) -> int:
    """The limit :data:`RESOURCES` ``[name]``, or its environment override."""
    default, env = RESOURCES[name]
    text = os.environ.get(env)
    if text and text.strip().isdigit():
        return int(text.strip())
    return default


def check_resource(name: str, value: Any, *, path: Any = None, field: Optional[str] = None) -> None:
    """Refuse ``value`` above :func:`resource_limit` ``(name)``, before any allocation;
    the message names the limit and how to raise it."""
    limit = resource_limit(name)
    if not value <= limit:
        env = RESOURCES[name][1]
        raise LimitError(
            f"{value:.6g} {name} is more than the limit of {limit} (set {env} to go past "
            "it on a machine with the memory and time for it)",
            path=path,
            field=field,
        )
