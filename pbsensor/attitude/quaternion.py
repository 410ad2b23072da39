"""Attitude from quaternions: body -> Earth-fixed (ECEF) rotations of real products.

* :class:`QuaternionAttitude` — sampled quaternions (WorldView ``ATT``, DIMAP V2
  ``Quaternion_List``), **scalar first** ``(w, x, y, z)`` (readers reorder: WorldView's
  q4 and DIMAP's Q0 are the scalars).  Samples are normalised and their signs aligned
  (``q`` and ``-q`` are the same rotation; each sample takes the sign nearer its
  predecessor), then interpolated component-wise by Lagrange polynomials on
  ``n_points`` samples (default 8, windows clamped at the ends, uneven sample times
  allowed) and normalised, as CSM does for linescan cameras.  ``interpolation="linear"``
  is the two-point case.  Outside the sample span: NaN.
* :class:`PolynomialQuaternionAttitude` — Pléiades 1A/1B ``Polynomial_Quaternions``:
  ``q_k(t) = sum_n coefs[k][n] ((t - offset_s) / scale_s)^n`` (``k`` in w, x, y, z
  order), normalised.

Both give ``matrix(t)`` (``t.shape + (3, 3)``, body -> ECEF), ``time_range_s``,
``breakpoints_s`` (times where the interpolant is not smooth: the model's row table
aligns its cells there) and ``to_dict()``; :func:`quaternion_attitude_from_dict` reads
either back.

>>> import numpy as np
>>> q = np.array([[np.cos(0.1), 0, 0, np.sin(0.1)]] * 8)   # 0.2 rad about z
>>> att = QuaternionAttitude(np.arange(8.0), q)
>>> R = att.matrix(3.5)
>>> round(float(np.arctan2(R[1, 0], R[0, 0])), 12)
0.2
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

__all__ = [
    "QuaternionAttitude",
    "PolynomialQuaternionAttitude",
    "quaternion_to_matrix",
    "lagrange_weights",
    "quaternion_attitude_from_dict",
]


def quaternion_to_matrix(q):
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (w, x, y, z).

    ``R v`` rotates ``v`` by the quaternion: ``q v q*`` (Hamilton convention).
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[..., 0, 1] = 2.0 * (x * y - w * z)
    R[..., 0, 2] = 2.0 * (x * z + w * y)
    R[..., 1, 0] = 2.0 * (x * y + w * z)
    R[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[..., 1, 2] = 2.0 * (y * z - w * x)
    R[..., 2, 0] = 2.0 * (x * z - w * y)
    R[..., 2, 1] = 2.0 * (y * z + w * x)
    R[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


def lagrange_weights(T, t, w):
    """Lagrange interpolation on ``w`` consecutive samples of the increasing times ``T``.

    The window of a time is the ``w`` samples centred on its interval, clamped at the
    ends (so a time near the first sample uses the first ``w``).  Returns ``(idx,
    L)``: sample indices ``(m, w)`` and weights ``(m, w)`` with ``sum_j L[:, j] f(T[idx[:,
    j]])`` the interpolated value.  Exact for polynomials of degree ``w - 1``, with any
    (uneven) spacing.
    """
    T = np.asarray(T, dtype=float)
    tf = np.asarray(t, dtype=float).ravel()
    n = T.size
    i = np.clip(np.searchsorted(T, tf, side="right") - 1, 0, n - 2)
    k0 = np.clip(i - (w // 2 - 1), 0, n - w)
    idx = k0[:, None] + np.arange(w)[None, :]
    tc = T[idx]
    mid = tc.mean(axis=1, keepdims=True)
    scale = np.maximum((tc[:, -1:] - tc[:, :1]) / 2.0, 1e-300)
    x = ((tf[:, None] - mid) / scale)[:, 0]
    xn = (tc - mid) / scale
    L = np.ones_like(xn)
    for j in range(w):
        for k in range(w):
            if k != j:
                L[:, j] *= (x - xn[:, k]) / (xn[:, j] - xn[:, k])
    return idx, L


def _times(times, name):
    t = np.asarray(times, dtype=float).ravel()
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: non-finite time at sample {int(np.argmax(~np.isfinite(t))) + 1}")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise ValueError(f"{name}: times must be strictly increasing (sample {k + 2})")
    return t


@dataclass(frozen=True)
class QuaternionAttitude:
    """Sampled body -> ECEF quaternions, scalar first, interpolated (module notes).

    Parameters
    ----------
    times_s : sequence of float, shape (n,)
        Strictly increasing sample times (s, scene time axis).
    quaternions_wxyz : array_like, shape (n, 4)
        Quaternions ``(w, x, y, z)``; any norm (normalised), any sign (aligned).
    interpolation : {"lagrange", "linear"}
    n_points : int
        Samples per Lagrange window (default 8: degree 7; ``min(8, n)`` if fewer).
    """

    times_s: Tuple[float, ...]
    quaternions_wxyz: Tuple[Tuple[float, float, float, float], ...]
    interpolation: str = "lagrange"
    n_points: Optional[int] = None
    _arr: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        t = _times(self.times_s, "QuaternionAttitude")
        q = np.asarray(self.quaternions_wxyz, dtype=float)
        if q.shape != (t.size, 4):
            raise ValueError(
                f"QuaternionAttitude: quaternions must have shape ({t.size}, 4), got {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            k = int(np.argmax(~np.all(np.isfinite(q), axis=1)))
            raise ValueError(f"QuaternionAttitude: non-finite quaternion at sample {k + 1}")
        nrm = np.linalg.norm(q, axis=1)
        if np.any(nrm < 1e-6):
            raise ValueError("QuaternionAttitude: zero quaternion")
        q = q / nrm[:, None]
        for k in range(1, q.shape[0]):  # align signs on the predecessor
            if np.dot(q[k], q[k - 1]) < 0:
                q[k] = -q[k]
        if self.interpolation not in ("lagrange", "linear"):
            raise ValueError(
                "QuaternionAttitude.interpolation must be 'lagrange' or 'linear', got "
                f"{self.interpolation!r}"
            )
        w = 2 if self.interpolation == "linear" else self.n_points
        if w is None:
            w = min(8, t.size)
        if int(w) != w or w < 2 or w > t.size:
            raise ValueError(
                f"QuaternionAttitude.n_points must be an integer in [2, {t.size}], got {w!r}"
            )
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))
        object.__setattr__(self, "quaternions_wxyz", tuple(tuple(float(x) for x in r) for r in q))
        object.__setattr__(self, "n_points", int(w))
        object.__setattr__(self, "_arr", (t, q))

    @property
    def time_range_s(self) -> Tuple[float, float]:
        return self.times_s[0], self.times_s[-1]

    @property
    def breakpoints_s(self):
        return self.times_s

    def quaternion(self, t):
        """Interpolated unit quaternions ``t.shape + (4,)`` (NaN outside the samples)."""
        T, Q = self._arr
        t = np.asarray(t, dtype=float)
        idx, L = lagrange_weights(T, t, int(self.n_points or 8))
        q = np.einsum("mj,mjk->mk", L, Q[idx])
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        tf = t.ravel()
        out = ~((tf >= T[0]) & (tf <= T[-1]))
        if out.any():
            q[out] = np.nan
        return q.reshape(t.shape + (4,))

    def matrix(self, t):
        """Body -> ECEF rotations ``t.shape + (3, 3)`` (NaN outside the samples)."""
        return quaternion_to_matrix(self.quaternion(t))

    def to_dict(self) -> dict:
        return {
            "model": "quaternions",
            "times_s": list(self.times_s),
            "quaternions_wxyz": [list(r) for r in self.quaternions_wxyz],
            "interpolation": self.interpolation,
            "n_points": self.n_points,
        }


@dataclass(frozen=True)
class PolynomialQuaternionAttitude:
    """Pléiades 1A/1B polynomial quaternions (body -> ECEF), normalised.

    Parameters
    ----------
    offset_s, scale_s : float
        ``u = (t - offset_s) / scale_s`` (``offset_s`` on the scene time axis).
    coefs : array_like, shape (4, deg + 1)
        Rows w, x, y, z; coefficients in increasing powers of ``u``.
    valid_range_s : (float, float), optional
        Where the polynomials are valid (NaN outside); default unbounded.
    """

    offset_s: float
    scale_s: float
    coefs: Tuple[Tuple[float, ...], ...]
    valid_range_s: Optional[Tuple[float, float]] = None

    def __post_init__(self):
        c = np.asarray(self.coefs, dtype=float)
        if c.ndim != 2 or c.shape[0] != 4 or c.shape[1] < 1:
            raise ValueError(
                f"PolynomialQuaternionAttitude.coefs must have shape (4, deg + 1), got {c.shape}"
            )
        if not np.all(np.isfinite(c)):
            raise ValueError("PolynomialQuaternionAttitude.coefs must be finite")
        off, sc = float(self.offset_s), float(self.scale_s)
        if not (np.isfinite(off) and np.isfinite(sc) and sc != 0.0):
            raise ValueError("PolynomialQuaternionAttitude: offset and non-zero scale needed")
        object.__setattr__(self, "offset_s", off)
        object.__setattr__(self, "scale_s", sc)
        object.__setattr__(self, "coefs", tuple(tuple(float(x) for x in r) for r in c))
        if self.valid_range_s is not None:
            a, b = (float(x) for x in self.valid_range_s)
            if not (np.isfinite(a) and np.isfinite(b) and b > a):
                raise ValueError("PolynomialQuaternionAttitude.valid_range_s must be (t0, t1)")
            object.__setattr__(self, "valid_range_s", (a, b))

    @property
    def time_range_s(self) -> Tuple[float, float]:
        if self.valid_range_s is None:
            return (-np.inf, np.inf)
        return self.valid_range_s

    @property
    def breakpoints_s(self):
        return ()

    def quaternion(self, t):
        t = np.asarray(t, dtype=float)
        u = (t - self.offset_s) / self.scale_s
        c = np.asarray(self.coefs)
        q = np.zeros(t.shape + (4,))
        for k in range(4):
            acc = np.full(t.shape, c[k, -1])
            for a in c[k, -2::-1]:
                acc = acc * u + a
            q[..., k] = acc
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        if self.valid_range_s is not None:
            out = ~((t >= self.valid_range_s[0]) & (t <= self.valid_range_s[1]))
            q[out] = np.nan
        return q

    def matrix(self, t):
        return quaternion_to_matrix(self.quaternion(t))

    def to_dict(self) -> dict:
        d = {
            "model": "polynomial_quaternions",
            "offset_s": self.offset_s,
            "scale_s": self.scale_s,
            "coefs": [list(r) for r in self.coefs],
        }
        if self.valid_range_s is not None:
            d["valid_range_s"] = list(self.valid_range_s)
        return d


def quaternion_attitude_from_dict(
    d: dict,
) -> "QuaternionAttitude | PolynomialQuaternionAttitude":
    """The attitude a ``to_dict()`` describes (``"quaternions"`` or
    ``"polynomial_quaternions"``)."""
    kind = d.get("model")
    if kind == "quaternions":
        return QuaternionAttitude(
            tuple(d["times_s"]),
            tuple(tuple(r) for r in d["quaternions_wxyz"]),
            interpolation=d.get("interpolation", "lagrange"),
            n_points=d.get("n_points"),
        )
    if kind == "polynomial_quaternions":
        vr = d.get("valid_range_s")
        return PolynomialQuaternionAttitude(
            d["offset_s"],
            d["scale_s"],
            tuple(tuple(r) for r in d["coefs"]),
            None if vr is None else tuple(vr),
        )
    raise ValueError(f"unknown quaternion attitude model {kind!r}")
