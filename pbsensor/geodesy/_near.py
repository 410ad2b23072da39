"""Trigonometry near a reference angle, for batches of points around a scene centre.

A batch of image points covers a few tenths of a degree; measured from the scene
centre, every angle is small, where arctan, sin and cos are short power series (a
handful of multiply-adds instead of a transcendental function each).  The reference
angle's own sine and cosine are scalars.  The series below stop where the next term is
below 1e-18 of the angle, for offsets up to :data:`MAX_OFFSET_RAD`; callers check the
offsets and fall back to the direct functions beyond (or for NaN input).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

__all__ = [
    "MAX_OFFSET_RAD",
    "atan_small",
    "tan_small",
    "sincos_small",
    "add_angle",
    "small_bound",
    "turn_to_meridian",
    "near_angles",
]

#: Largest offset (rad, about 2.9 degrees) the series are used for.
MAX_OFFSET_RAD = 0.05

# arctan t = t (1 - t^2/3 + t^4/5 - ...), to t^13: next term t^15/15 < 3e-21
_ATAN = [(-1.0) ** k / (2 * k + 1) for k in range(7)]
# tan x = x (1 + x^2/3 + 2 x^4/15 + ...), to x^15: next term < 1e-24 x
_TAN = [1.0, 1 / 3, 2 / 15, 17 / 315, 62 / 2835, 1382 / 155925, 21844 / 6081075, 929569 / 638512875]
# sin x = x (1 - x^2/3! + ...), to x^11: next x^13/13! < 2e-28
_SIN = [(-1.0) ** k / math.factorial(2 * k + 1) for k in range(6)]
# cos x = 1 - x^2/2! + ..., to x^12: next x^14/14! < 1e-29
_COS = [(-1.0) ** k / math.factorial(2 * k) for k in range(7)]


# a series is cut where its next term is below this fraction of the result (2^-60, a
# sixteenth of the last bit of a double)
_CUT = 2.0**-60


def _terms(coefs, bound, power0):
    """How many of ``coefs`` (of ``x^(power0 + 2k)``) a series needs for ``|x| <=
    bound``: the first term left out is below ``_CUT`` of the leading term (all of
    them for ``bound`` None)."""
    if bound is None or not bound > 0.0:
        return len(coefs) if bound is None else 1
    lead = abs(coefs[0])
    for k in range(1, len(coefs)):
        if abs(coefs[k]) * bound ** (2 * k) <= _CUT * lead:
            return k
    return len(coefs)


def _horner_u(coefs, u, out):
    """``sum coefs[k] u^k`` into ``out``."""
    np.multiply(u, coefs[-1], out=out)
    for c in coefs[-2:0:-1]:
        out += c
        out *= u
    out += coefs[0]
    return out


def _odd_series(coefs, t, out, u, bound):
    """``t sum coefs[k] t^2k`` into ``out``, cut by :func:`_terms` for ``|t| <=
    bound`` (``u``: a scratch array)."""
    k = _terms(coefs, bound, 1)
    if k == 1:
        np.copyto(out, t)
        return out
    np.multiply(t, t, out=u)
    _horner_u(coefs[:k], u, out)
    out *= t
    return out


def atan_small(t, out, u, bound=None):
    """arctan(t) for |t| <= MAX_OFFSET_RAD (``u``: a scratch array).  ``bound``: a
    bound on ``|t|`` (:func:`small_bound`) that shortens the series to the terms
    that still count (e.g. 4 of 7 for the 0.3 deg of a scene)."""
    return _odd_series(_ATAN, t, out, u, bound)


def tan_small(t, out, u, bound=None):
    """tan(t) for |t| <= MAX_OFFSET_RAD (``u``: a scratch array; ``bound`` as for
    :func:`atan_small`: 2 of 8 terms for the 1e-5 rad of a detector's step)."""
    return _odd_series(_TAN, t, out, u, bound)


def sincos_small(x, sin_out, cos_out, u, bound=None):
    """sin(x), cos(x) for |x| <= MAX_OFFSET_RAD (``u``: a scratch array; ``bound`` as
    for :func:`atan_small`)."""
    np.multiply(x, x, out=u)
    ks, kc = _terms(_SIN, bound, 1), _terms(_COS, bound, 0)
    if ks == 1:
        np.copyto(sin_out, x)
    else:
        _horner_u(_SIN[:ks], u, sin_out)
        sin_out *= x
    if kc == 1:
        cos_out.fill(1.0)
    else:
        _horner_u(_COS[:kc], u, cos_out)
    return sin_out, cos_out


def small_bound(a: np.ndarray, limit: float = MAX_OFFSET_RAD) -> Optional[float]:
    """``max |a|`` when every value of ``a`` is finite and within ``±limit`` (0.0 for
    an empty array), else None."""
    if a.size == 0:
        return 0.0
    hi, lo = float(a.max()), float(a.min())
    if hi <= limit and lo >= -limit:
        return max(hi, -lo)
    return None


def small(a: np.ndarray, limit: float = MAX_OFFSET_RAD) -> bool:
    """True when every value of ``a`` is finite and within ``±limit``."""
    return small_bound(a, limit) is not None


def turn_to_meridian(
    x: np.ndarray,
    y: np.ndarray,
    lon0_deg: float,
    along: np.ndarray,
    across: np.ndarray,
    rho: np.ndarray,
    u: np.ndarray,
) -> bool:
    """Earth-fixed ``x, y`` turned by ``-lon0_deg`` about the polar axis, into
    ``along`` (towards the reference meridian) and ``across`` (east of it), and
    ``rho = hypot(x, y)``; ``u``: a scratch array.  True when every point lies on the
    reference's side of the axis (``along > 0``), where ``across / along`` is the
    tangent of the longitude offset."""
    add_angle(x, y, -math.radians(lon0_deg), along, across, u)  # (x, y) turned by -lon0
    np.multiply(x, x, out=rho)
    np.multiply(y, y, out=u)
    rho += u
    np.sqrt(rho, out=rho)
    return bool(along.size == 0 or along.min() > 0)


def near_angles(
    lon_deg: np.ndarray, lat_deg: np.ndarray, lon0_deg: float, lat0_deg: float, work: list
) -> Optional[tuple]:
    """For points near (``lon0_deg``, ``lat0_deg``): ``(sin dlon, cos dlon, cos lat,
    sin lat)``, ``dlon`` the longitude offset, by the series of the offsets turned by
    the reference's scalar sine and cosine; one of the two offsets beyond
    :data:`MAX_OFFSET_RAD` (or NaN) takes sin and cos of that offset directly (a long
    scene: a strip near a pole spans many degrees of longitude), None when both do
    (the caller then takes the direct formula).  ``work``: seven arrays like
    ``lon_deg`` (the results are four of them; the last, ``work[6]``, is free scratch
    after)."""
    dx, sx, cx, dy, sy, cy, u = work
    np.subtract(lon_deg, lon0_deg, out=dx)
    dx *= math.pi / 180.0
    np.subtract(lat_deg, lat0_deg, out=dy)
    dy *= math.pi / 180.0
    bx, by = small_bound(dx), small_bound(dy)
    if bx is None and by is None:
        return None
    for d, s_, c_, bound in ((dx, sx, cx, bx), (dy, sy, cy, by)):
        if bound is None:
            np.sin(d, out=s_)
            np.cos(d, out=c_)
        else:
            sincos_small(d, s_, c_, u, bound)
    cos_lat, sin_lat = dy, dx  # the offsets are no longer needed
    add_angle(cy, sy, math.radians(lat0_deg), cos_lat, sin_lat, u)
    return sx, cx, cos_lat, sin_lat


def add_angle(c, s, angle0_rad, cos_out, sin_out, tmp):
    """``cos`` and ``sin`` of ``angle0 + d`` from ``c = cos d``, ``s = sin d`` (arrays)
    and the scalar ``angle0_rad``, into ``cos_out``, ``sin_out`` (``tmp``: scratch like
    them): ``cos d cos a0 - sin d sin a0`` and ``sin d cos a0 + cos d sin a0``."""
    c0, s0 = math.cos(angle0_rad), math.sin(angle0_rad)
    np.multiply(c, c0, out=cos_out)
    np.multiply(s, s0, out=tmp)
    cos_out -= tmp
    np.multiply(s, c0, out=sin_out)
    np.multiply(c, s0, out=tmp)
    sin_out += tmp
