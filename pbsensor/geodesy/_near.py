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

import numpy as np

__all__ = [
    "MAX_OFFSET_RAD",
    "atan_small",
    "sincos_small",
    "atan_small_upto",
    "sincos_small_upto",
    "max_abs",
]

#: Largest offset (rad, about 2.9 degrees) the series are used for.
MAX_OFFSET_RAD = 0.05

# arctan t = t (1 - t^2/3 + t^4/5 - ...), to t^13: next term t^15/15 < 3e-21
_ATAN = [(-1.0) ** k / (2 * k + 1) for k in range(7)]
# sin x = x (1 - x^2/3! + ...), to x^11: next x^13/13! < 2e-28
_SIN = [(-1.0) ** k / math.factorial(2 * k + 1) for k in range(6)]
# cos x = 1 - x^2/2! + ..., to x^12: next x^14/14! < 1e-29
_COS = [(-1.0) ** k / math.factorial(2 * k) for k in range(7)]


def _horner_u(coefs, u, out):
    """``sum coefs[k] u^k`` into ``out``."""
    np.multiply(u, coefs[-1], out=out)
    for c in coefs[-2:0:-1]:
        out += c
        out *= u
    out += coefs[0]
    return out


def atan_small(t, out, u):
    """arctan(t) for |t| <= MAX_OFFSET_RAD (``u``: a scratch array)."""
    np.multiply(t, t, out=u)
    _horner_u(_ATAN, u, out)
    out *= t
    return out


def sincos_small(x, sin_out, cos_out, u):
    """sin(x), cos(x) for |x| <= MAX_OFFSET_RAD (``u``: a scratch array)."""
    np.multiply(x, x, out=u)
    _horner_u(_SIN, u, sin_out)
    sin_out *= x
    _horner_u(_COS, u, cos_out)
    return sin_out, cos_out


def small(a: np.ndarray, limit: float = MAX_OFFSET_RAD) -> bool:
    """True when every value of ``a`` is finite and within ``±limit``."""
    return bool(a.size == 0 or (a.max() <= limit and a.min() >= -limit))


def max_abs(a: np.ndarray) -> float:
    """``max |a|`` (NaN if ``a`` holds one; 0 when empty): the bound for the ``*_upto``
    series below."""
    if a.size == 0:
        return 0.0
    return float(max(a.max(), -a.min()))


def _n_terms(coefs, xmax):
    """How many terms of the series ``sum coefs[k] x^(2k)`` keep the first one left out
    below 1e-18 (relative) for ``|x| <= xmax``."""
    x2 = xmax * xmax
    for m in range(1, len(coefs)):
        if abs(coefs[m]) * x2**m < 1e-18:
            return m
    return len(coefs)


def atan_small_upto(t, out, u, tmax):
    """:func:`atan_small` for ``|t| <= tmax`` (<= MAX_OFFSET_RAD): the series cut as
    soon as the next term is below 1e-18 of the angle (4 terms instead of 7 for the
    ~0.002 rad of a scene)."""
    np.multiply(t, t, out=u)
    m = _n_terms(_ATAN, tmax)
    if m == 1:
        np.copyto(out, t)
        return out
    _horner_u(_ATAN[:m], u, out)
    out *= t
    return out


def sincos_small_upto(x, sin_out, cos_out, u, xmax):
    """:func:`sincos_small` for ``|x| <= xmax`` (<= MAX_OFFSET_RAD), each series cut as
    soon as its next term is below 1e-18 (relative)."""
    np.multiply(x, x, out=u)
    ms = _n_terms(_SIN, xmax)
    mc = _n_terms(_COS, xmax)
    if ms == 1:
        np.copyto(sin_out, x)
    else:
        _horner_u(_SIN[:ms], u, sin_out)
        sin_out *= x
    if mc == 1:
        cos_out[...] = 1.0
    else:
        _horner_u(_COS[:mc], u, cos_out)
    return sin_out, cos_out
