"""Scene-JSON loaders of the platforms, the attitudes and the Earth models.

Each loader is ``from_dict(d, ctx[, earth])``: ``d`` is the JSON object, ``ctx`` the
parsing context of :mod:`pbsensor.io.scene` (its ``fail(field, message)`` raises a
:class:`~pbsensor.errors.SceneError` naming the file and the field).  They are
registered by name in :data:`pbsensor.io.scene.EARTH_MODELS`, ``PLATFORM_MODELS`` and
``ATTITUDE_MODELS``.
"""

from __future__ import annotations

import math

import numpy as np

from .._limits import ALTITUDE_MAX_M, ALTITUDE_MIN_M, EARTH_POLAR_RADIUS_M, MIN_ORBIT_SPEED_M_S
from ..attitude.orbit_attitude import OrbitAttitude
from ..errors import EphemerisError
from ..geodesy.wgs84 import WGS84Earth
from ..platforms import (
    FRAME_CONVENTIONS,
    PolynomialPlatform,
    StateVectorEphemeris,
    UCLKeplerPlatform,
)
from .sigmas import validate_sigma

__all__ = [
    "ephemeris_from_dict",
    "kepler_from_dict",
    "polynomial_from_dict",
    "earth_from_dict",
    "attitude_from_dict",
]


# ---------------------------------------------------------------------- scene loaders
def _frame_opts(d, ctx):
    out = {}
    if "frame" in d:
        if d["frame"] not in FRAME_CONVENTIONS:
            ctx.fail(
                "orbit.frame", f"expected one of {', '.join(FRAME_CONVENTIONS)}, got {d['frame']!r}"
            )
        out["frame"] = d["frame"]
    if "inertial_velocity" in d:
        if not isinstance(d["inertial_velocity"], bool):
            ctx.fail("orbit.inertial_velocity", "expected true or false")
        out["inertial_velocity"] = d["inertial_velocity"]
    return out


def _vector(d, key, ctx, n=3):
    field_ = f"orbit.{key}"
    if key not in d:
        ctx.fail(field_, f"missing; expected a list of {n} numbers")
    v = d[key]
    if (
        not isinstance(v, list)
        or len(v) != n
        or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
    ):
        ctx.fail(field_, f"expected a list of {n} finite numbers, got {str(v)[:60]}")
    return [float(x) for x in v]


def _rows(d, key, ctx, n=None):
    field_ = f"orbit.{key}"
    if key not in d:
        ctx.fail(field_, "missing; expected a list of [x, y, z] rows")
    v = d[key]
    if not isinstance(v, list) or (n is not None and len(v) != n):
        ctx.fail(field_, f"expected a list of {n if n is not None else 'n'} rows")
    out = []
    for k, row in enumerate(v):
        if (
            not isinstance(row, list)
            or not row
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in row
            )
        ):
            ctx.fail(f"{field_}[{k}]", f"expected a list of finite numbers, got {str(row)[:60]}")
        out.append([float(x) for x in row])
    return out


def _check_state(position, velocity, ctx, pos_field, vel_field):
    """A satellite state: at least :data:`~pbsensor._limits.ALTITUDE_MIN_M` above a
    sphere of the Earth's polar radius, at most the farthest altitude, and moving."""
    r = math.sqrt(sum(x * x for x in position))
    v = math.sqrt(sum(x * x for x in velocity))
    if not EARTH_POLAR_RADIUS_M + ALTITUDE_MIN_M <= r <= EARTH_POLAR_RADIUS_M + ALTITUDE_MAX_M:
        ctx.fail(
            pos_field,
            f"a satellite {r:.6g} m from the Earth's centre; expected an orbit "
            f"({ALTITUDE_MIN_M:g} m to {ALTITUDE_MAX_M:g} m above the Earth)",
        )
    if not v >= MIN_ORBIT_SPEED_M_S:
        ctx.fail(vel_field, f"a speed of {v:.6g} m/s; a satellite moves (> 100 m/s)")


def _sigma(d, ctx):
    if "sigma" not in d:
        return {}
    return {"sigma": validate_sigma(d["sigma"], lambda m: ctx.fail("orbit.sigma", m))}


def ephemeris_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "state_vectors", ...}``."""
    ctx.check_keys(
        d,
        (
            "model",
            "times_s",
            "positions_m",
            "velocities_m_s",
            "interpolation",
            "n_points",
            "extrapolate",
            "frame",
            "inertial_velocity",
        ),
        "orbit",
    )
    times = d.get("times_s")
    if not isinstance(times, list) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in times
    ):
        ctx.fail("orbit.times_s", "expected a list of sample times (s from row 0)")
    pos = _rows(d, "positions_m", ctx, len(times))
    vel = _rows(d, "velocities_m_s", ctx, len(times))
    kw = _frame_opts(d, ctx)
    if "interpolation" in d:
        kw["method"] = d["interpolation"]
    if "n_points" in d:
        kw["n_points"] = ctx.number(d, "n_points", "orbit", positive=True)
    if "extrapolate" in d:
        if not isinstance(d["extrapolate"], bool):
            ctx.fail("orbit.extrapolate", "expected true or false")
        kw["extrapolate"] = d["extrapolate"]
    names: dict[str | None, str] = {
        "times": "times_s",
        "positions": "positions_m",
        "velocities": "velocities_m_s",
        "interpolation": "interpolation",
        "n_points": "n_points",
    }
    try:
        return StateVectorEphemeris(times, pos, vel, **kw)
    except EphemerisError as exc:
        ctx.fail(f"orbit.{names.get(exc.field, exc.field or 'times_s')}", exc.message)


def kepler_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "ucl_kepler", ...}``."""
    ctx.check_keys(
        d,
        ("model", "position_m", "velocity_m_s", "t0_s", "frame", "inertial_velocity", "sigma"),
        "orbit",
    )
    x0 = _vector(d, "position_m", ctx)
    v0 = _vector(d, "velocity_m_s", ctx)
    _check_state(x0, v0, ctx, "orbit.position_m", "orbit.velocity_m_s")
    t0 = ctx.number(d, "t0_s", "orbit", default=0.0)
    kw = _frame_opts(d, ctx)
    kw.update(_sigma(d, ctx))
    try:
        return UCLKeplerPlatform(x0, v0, t0, **kw)
    except EphemerisError as exc:
        ctx.fail("orbit.position_m", exc.message)


def polynomial_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "polynomial", ...}``."""
    ctx.check_keys(
        d,
        ("model", "position_m", "velocity_m_s", "t_ref_s", "frame", "inertial_velocity", "sigma"),
        "orbit",
    )
    pos = _rows(d, "position_m", ctx, 3)
    vel = _rows(d, "velocity_m_s", ctx, 3)
    for key, rows in (("position_m", pos), ("velocity_m_s", vel)):
        if len({len(r) for r in rows}) != 1:
            ctx.fail(
                f"orbit.{key}", "the x, y and z rows must have the same number of coefficients"
            )
    _check_state(
        [r[0] for r in pos],
        [r[0] for r in vel],
        ctx,
        "orbit.position_m[*][0]",
        "orbit.velocity_m_s[*][0]",
    )
    t_ref = ctx.number(d, "t_ref_s", "orbit", default=0.0)
    kw = _frame_opts(d, ctx)
    kw.update(_sigma(d, ctx))
    return PolynomialPlatform(pos, vel, t_ref, **kw)


def earth_from_dict(d, ctx):
    """Scene loader for ``{"model": "wgs84", ...}`` (every field optional)."""
    ctx.check_keys(
        d, ("model", "semi_major_axis_m", "inverse_flattening", "mu", "omega_rad_s", "j2"), "earth"
    )
    ref = WGS84Earth()
    vals = {
        k: ctx.number(d, k, "earth", positive=True, default=getattr(ref, k))
        for k in ("semi_major_axis_m", "inverse_flattening", "mu", "omega_rad_s")
    }
    vals["j2"] = ctx.number(d, "j2", "earth", default=ref.j2)
    if vals["inverse_flattening"] <= 1.0:
        ctx.fail("earth.inverse_flattening", "expected a number > 1")
    return WGS84Earth(**vals)


def attitude_from_dict(d, ctx):
    """Scene loader for ``{"model": "orbit_attitude", ...}``."""
    ctx.check_keys(
        d, ("model", "roll", "pitch", "yaw", "order", "axes", "boresight", "sigma"), "attitude"
    )
    vals = {k: ctx.coeffs(d, k, "attitude") for k in ("roll", "pitch", "yaw")}
    for key in ("order", "axes"):
        if key in d:
            v = d[key]
            if not (isinstance(v, str) and len(v) == 3 and sorted(v) == ["x", "y", "z"]):
                ctx.fail(f"attitude.{key}", f"expected a permutation of 'xyz', got {v!r}")
            vals[key] = v
    if "boresight" in d:
        b = d["boresight"]
        if (
            not isinstance(b, list)
            or len(b) != 3
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
                for x in b
            )
        ):
            ctx.fail("attitude.boresight", "expected three finite angles [bX, bY, bZ] (rad)")
        vals["boresight"] = tuple(float(x) for x in b)
    if "sigma" in d:
        vals["sigma"] = validate_sigma(d["sigma"], lambda m: ctx.fail("attitude.sigma", m))
    return OrbitAttitude(**vals)
