"""Scene-JSON loaders of the platforms, the attitudes and the Earth models.

Each loader is ``from_dict(d, ctx[, earth])``: ``d`` is the JSON object, ``ctx`` the
parsing context of :mod:`pbsensor.io.scene` (its ``fail(field, message)`` raises a
:class:`~pbsensor.errors.SceneError` naming the file and the field).  They are
registered by name in :data:`pbsensor.io.scene.EARTH_MODELS`, ``PLATFORM_MODELS`` and
``ATTITUDE_MODELS``.

:func:`product_model_from_dict` and :func:`product_model_to_dict` read and write the
``"model"`` object of a version-2 scene document: a
:class:`~pbsensor.sensor.product_model.ProductModel`, each component by its own
``to_dict()`` and loader.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Optional

import numpy as np

from .._limits import ALTITUDE_MAX_M, ALTITUDE_MIN_M, EARTH_POLAR_RADIUS_M, MIN_ORBIT_SPEED_M_S
from ..attitude.orbit_attitude import OrbitAttitude
from ..attitude.orbital_ypr import orbital_ypr_from_dict
from ..attitude.polynomial import PolynomialAttitude
from ..attitude.quaternion import quaternion_attitude_from_dict
from ..errors import EphemerisError, PbsensorError
from ..geodesy.wgs84 import WGS84Earth
from ..platforms import (
    FRAME_CONVENTIONS,
    PolynomialPlatform,
    StateVectorEphemeris,
    UCLKeplerPlatform,
)
from ..sensor.corrections import RayCorrections
from ..sensor.line_of_sight import line_of_sight_from_dict
from ..sensor.line_timing import line_timing_from_dict
from ..sensor.product_model import ProductModel
from .sigmas import validate_sigma

__all__ = [
    "ephemeris_from_dict",
    "kepler_from_dict",
    "polynomial_from_dict",
    "earth_from_dict",
    "attitude_from_dict",
    "product_model_from_dict",
    "product_model_to_dict",
    "PRODUCT_ATTITUDE_MODELS",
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


# ---------------------------------------------------------------- product models (v2)
#: attitude models of a product: name -> from_dict(d, platform)
PRODUCT_ATTITUDE_MODELS: dict = {
    "quaternions": lambda d, platform: quaternion_attitude_from_dict(d),
    "polynomial_quaternions": lambda d, platform: quaternion_attitude_from_dict(d),
    "orbital_ypr": orbital_ypr_from_dict,
}

_PRODUCT_MODEL_KEYS = (
    "type",
    "camera",
    "platform",
    "attitude",
    "timing",
    "earth",
    "corrections",
    "attitude_correction",
    "name",
)


class _Prefixed:
    """A parsing context whose field names are moved under ``prefix`` (the platform
    loaders name their fields ``orbit.*``; in a version-2 document they live under
    ``model.platform``)."""

    def __init__(self, ctx, old, new):
        self._ctx, self._old, self._new = ctx, old, new

    def fail(self, field, message):
        f = field or ""
        if f == self._old or f.startswith(self._old + "."):
            f = self._new + f[len(self._old) :]
        self._ctx.fail(f, message)

    def __getattr__(self, name):
        # the context's helpers (number, check_keys, ...) report through self.fail
        attr = getattr(type(self._ctx), name, None)
        if callable(attr):
            return functools.partial(attr, self)
        return getattr(self._ctx, name)


def _component(ctx, field_, build, *args):
    """``build(*args)``, a refusal of the component's own constructor (ValueError,
    KeyError, TypeError) becoming a SceneError naming the field."""
    try:
        return build(*args)
    except PbsensorError:
        raise
    except KeyError as exc:
        ctx.fail(field_, f"missing key {exc.args[0]!r}")
    except (ValueError, TypeError) as exc:
        ctx.fail(field_, str(exc))


def _model_name(d, ctx, field_, known):
    name = d.get("model")
    if not (isinstance(name, str) and name in known):
        ctx.fail(f"{field_}.model", f"unknown model {name!r}; expected one of {', '.join(known)}")
    return name


def product_model_from_dict(
    d: dict, ctx: Any, n_rows: int, epoch_utc: Optional[str] = None
) -> ProductModel:
    """The :class:`ProductModel` of a version-2 ``"model"`` object."""
    ctx.check_keys(d, _PRODUCT_MODEL_KEYS, "model")
    if d.get("type", "product") != "product":
        ctx.fail("model.type", f"unknown model type {d.get('type')!r}; expected 'product'")
    earth_d = ctx.obj(d, "earth", "model", required=False)
    earth = earth_from_dict(earth_d, _Prefixed(ctx, "earth", "model.earth")) if earth_d else None
    earth = earth if earth is not None else WGS84Earth()

    plat_d = ctx.obj(d, "platform", "model")
    pctx = _Prefixed(ctx, "orbit", "model.platform")
    if plat_d.get("model") != "state_vectors":
        ctx.fail(
            "model.platform.model",
            f"unknown product platform {plat_d.get('model')!r}; expected 'state_vectors'",
        )
    platform = ephemeris_from_dict(plat_d, pctx, earth)

    cam_d = ctx.obj(d, "camera", "model")
    camera = _component(ctx, "model.camera", line_of_sight_from_dict, cam_d)
    tim_d = ctx.obj(d, "timing", "model")
    timing = _component(ctx, "model.timing", line_timing_from_dict, tim_d)
    att_d = ctx.obj(d, "attitude", "model")
    kind = _model_name(att_d, ctx, "model.attitude", sorted(PRODUCT_ATTITUDE_MODELS))
    attitude = _component(ctx, "model.attitude", PRODUCT_ATTITUDE_MODELS[kind], att_d, platform)

    cor_d = ctx.obj(d, "corrections", "model", required=False) or {}
    ctx.check_keys(cor_d, ("aberration", "refraction"), "model.corrections")
    flags = {}
    for key in ("aberration", "refraction"):
        v = cor_d.get(key, False)
        if not isinstance(v, bool):
            ctx.fail(f"model.corrections.{key}", "expected true or false")
        flags[key] = v
    corrections = RayCorrections(flags["aberration"], flags["refraction"])

    corr = None
    corr_d = d.get("attitude_correction")
    if corr_d is not None:
        if not isinstance(corr_d, dict):
            ctx.fail("model.attitude_correction", "expected an object or null")
        ctx.check_keys(corr_d, ("roll", "pitch", "yaw"), "model.attitude_correction")
        roll, pitch, yaw = (
            tuple(ctx.coeffs(corr_d, k, "model.attitude_correction")) if k in corr_d else (0.0,)
            for k in ("roll", "pitch", "yaw")
        )
        corr = PolynomialAttitude(roll, pitch, yaw)
    name = d.get("name", "")
    if not isinstance(name, str):
        ctx.fail("model.name", "expected a string")
    return _component(
        ctx,
        "model",
        lambda: ProductModel(
            camera,
            platform,
            attitude,
            timing,
            n_rows,
            earth=earth,
            corrections=corrections,
            attitude_correction=corr,
            epoch_utc=epoch_utc,
            name=name,
        ),
    )


def product_model_to_dict(model: ProductModel) -> dict:
    """The version-2 ``"model"`` object of a :class:`ProductModel` (every component by
    its own ``to_dict()``; floats are written with ``repr``, so they reload exactly)."""
    cor = model.corrections
    d = {
        "type": "product",
        "camera": model.camera.to_dict(),
        "platform": model.platform.to_dict(),
        "attitude": model.attitude.to_dict(),
        "timing": model.timing.to_dict(),
        "earth": model.earth.to_dict(),
        "corrections": {"aberration": bool(cor.aberration), "refraction": bool(cor.refraction)},
        "attitude_correction": (
            None if model.attitude_correction is None else model.attitude_correction.to_dict()
        ),
    }
    if getattr(model, "name", ""):
        d["name"] = model.name
    return d
