"""Ray corrections of real products: velocity aberration and atmospheric refraction.

Both act on the unit line of sight ``d`` leaving the camera centre ``S`` (ECEF) —
the *observed* direction, from the attitude and the camera — and give the geometric
direction of the ground point (ASP applies both for WorldView; formulas after VW's
``OrbitalCorrections``):

* **refraction** (Saastamoinen), applied first: the ray turns toward the nadir ``n =
  -S/|S|`` by ``dalpha = K tan(alpha)``, ``alpha`` the off-nadir angle
  (``cos alpha = n . d``) and, with ``H`` the camera's and ``h`` the ground's height
  above the ellipsoid in km::

      K = [2335 / (H - h) (1 - 0.02257 h)^5.256 - 0.8540^(H - 11) (82.2 - 521 / (H - h))] 1e-6

  The rotation in the plane (d, n) is written without trigonometry: ``d' = d (cos
  dalpha - s cos alpha) + s n`` with ``s = sin(dalpha) / sin(alpha) = K / cos(alpha)
  (1 - dalpha^2 / 6)`` and ``cos dalpha = 1 - dalpha^2 / 2 + dalpha^4 / 24`` (exact to
  1e-20 rad for the micro-radian angles involved).
* **velocity aberration**: ``d'' = d' - v_perp / c`` with ``v = V - rho (omega_E x d')``
  (the satellite's velocity relative to the ground point, in the inertial sense: V is
  Earth-fixed, the Earth turns at ``omega_E = 2 pi / 86164.0905 s``), ``v_perp`` its
  part orthogonal to ``d'``, ``rho`` the range to the ground.  ``rho`` comes from the
  sphere of radius ``R_loc + h`` (``R_loc = |S| - H``, the Earth's radius under the
  satellite): its effect is ``omega_E rho / c`` ~ 0.2 µrad, so kilometres of error in
  ``rho`` do not matter, and it keeps the correction a closed form.

:meth:`RayCorrections.apply` is the forward map (observed -> geometric, not
normalised); :meth:`RayCorrections.invert` solves for the observed direction of a
geometric one by a fixed point (the correction's derivative is ~ v/c = 2.5e-5, so
each iteration gains ~5 digits).

>>> import numpy as np
>>> c = RayCorrections(aberration=True, refraction=False)
>>> S = np.array([[7.0e6], [0.0], [0.0]]); V = np.array([[0.0], [7.5e3], [0.0]])
>>> d = np.array([[-1.0], [0.0], [0.0]])
>>> g = c.apply(S, V, np.array([621.863]), np.array([6378137.0]), np.array([1.0]), d, 0.0)
>>> ang = float(np.arctan2(-g[1, 0], -g[0, 0]))    # v / c, v = V + rho omega_E
>>> rho = 7.0e6 - 6378137.0
>>> round(ang * 299792458.0 / (7.5e3 + rho * 2 * np.pi / 86164.0905), 9)
1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "RayCorrections",
    "ray_corrections_from_dict",
    "LIGHT_SPEED_M_S",
    "EARTH_ROTATION_RAD_S",
    "saastamoinen_k",
    "ground_factor",
]

LIGHT_SPEED_M_S = 299792458.0
EARTH_ROTATION_RAD_S = 2.0 * np.pi / 86164.0905
_P2_BASE = 0.8540


def ground_factor(h_km):
    """``(1 - 0.02257 h)^5.256`` of Saastamoinen's ``K`` (h in km; depends on the
    ground height only, so callers compute it once per point)."""
    return np.power(1.0 - 0.02257 * np.asarray(h_km, dtype=float), 5.256)


def saastamoinen_k(H_km, h_km, p2=None, B=None):
    """Saastamoinen's ``K`` (rad) for camera height ``H_km`` and ground height ``h_km``;
    ``p2 = 0.8540^(H - 11)`` (the model tabulates it per row) and ``B =
    ground_factor(h_km)`` may be given."""
    H_km = np.asarray(H_km, dtype=float)
    h_km = np.asarray(h_km, dtype=float)
    if p2 is None:
        p2 = np.power(_P2_BASE, H_km - 11.0)
    if B is None:
        B = ground_factor(h_km)
    inv = 1.0 / (H_km - h_km)
    return (2335.0 * inv * B - p2 * (82.2 - 521.0 * inv)) * 1e-6


@dataclass(frozen=True)
class RayCorrections:
    """Which ray corrections the model applies (both off by default).

    Parameters
    ----------
    aberration : bool
        Velocity aberration (with the Earth-rotation term).
    refraction : bool
        Saastamoinen atmospheric refraction.
    """

    aberration: bool = False
    refraction: bool = False

    def __post_init__(self):
        object.__setattr__(self, "aberration", bool(self.aberration))
        object.__setattr__(self, "refraction", bool(self.refraction))

    @property
    def any(self) -> bool:
        return self.aberration or self.refraction

    def prepare(self, S, V, H_km, R_loc, p2, h, B=None):
        """The per-point quantities of :meth:`apply` that do not depend on the ray
        direction (nadir, ``K``, ``|S|^2``, the sphere radius), computed once for the
        iterations of :meth:`invert`."""
        h = np.asarray(h, dtype=float)
        s2 = S[0] * S[0] + S[1] * S[1] + S[2] * S[2]
        nadir = K = R2 = None
        if self.refraction:
            inv_s = -1.0 / np.sqrt(s2)
            nadir = (S[0] * inv_s, S[1] * inv_s, S[2] * inv_s)
            K = saastamoinen_k(H_km, h * 1e-3, p2, B)
        if self.aberration:
            R = R_loc + h
            R2 = R * R - s2
        return (S, V, nadir, K, R2)

    def apply(self, S, V, H_km, R_loc, p2, d, h, B=None):
        """Geometric directions ``(3, n)`` (not normalised) of the observed unit ``d``.

        ``S``, ``V``, ``d``: ``(3, n)``; ``H_km`` (camera height), ``R_loc`` (Earth
        radius under the camera, m), ``p2`` (``0.854^(H - 11)``) and ``h`` (ground
        height, m): ``(n,)`` or scalars; ``B`` = :func:`ground_factor` of ``h`` (km)
        if known.
        """
        return self.apply_prepared(self.prepare(S, V, H_km, R_loc, p2, h, B), d)

    def apply_prepared(self, prep, d):
        """:meth:`apply` with the quantities of :meth:`prepare`."""
        S, V, nadir, K, R2 = prep
        d0, d1, d2 = d[0], d[1], d[2]
        if self.refraction:
            n0, n1, n2 = nadir
            cos_a = n0 * d0
            cos_a += n1 * d1
            cos_a += n2 * d2
            kc = K / cos_a
            da2 = kc * kc - K * K  # (K tan alpha)^2
            s = kc * (1.0 - da2 / 6.0)
            w = 1.0 - da2 * (0.5 - da2 / 24.0) - s * cos_a
            d0, d1, d2 = d0 * w + s * n0, d1 * w + s * n1, d2 * w + s * n2
        if self.aberration:
            b = S[0] * d0
            b += S[1] * d1
            b += S[2] * d2
            disc = b * b + R2
            rho = -b - np.sqrt(np.maximum(disc, 0.0))
            rw = rho * EARTH_ROTATION_RAD_S
            k = 1.0 / LIGHT_SPEED_M_S
            v0 = V[0] + rw * d1
            v1 = V[1] - rw * d0
            v2 = V[2]
            vd = v0 * d0 + v1 * d1 + v2 * d2
            vd *= k
            g = 1.0 + vd  # d - (v - (v.d) d) / c = d (1 + v.d / c) - v / c
            out = np.empty((3,) + np.shape(g))
            for o, dk, vk in zip(out, (d0, d1, d2), (v0, v1, v2)):
                np.multiply(dk, g, out=o)
                o -= vk * k
            return out
        return np.stack([d0, d1, d2]) if isinstance(d0, np.ndarray) else np.array([d0, d1, d2])

    def invert(self, S, V, H_km, R_loc, p2, g, h, *, start=None, n_iter=2, B=None):
        """Observed unit directions whose :meth:`apply` is along the unit ``g``.

        Fixed point ``d <- normalize(d + g - normalize(apply(d)))`` from ``start``
        (default ``g``); ``n_iter`` = 2 reaches 1e-14 rad from ``g`` itself.
        """
        prep = self.prepare(S, V, H_km, R_loc, p2, h, B)
        d = np.array(g if start is None else start, dtype=float)
        for _ in range(n_iter):
            F = self.apply_prepared(prep, d)
            F /= np.sqrt((F * F).sum(axis=0))
            d += g
            d -= F
            d /= np.sqrt((d * d).sum(axis=0))
        return d

    def to_dict(self) -> dict:
        return {"aberration": self.aberration, "refraction": self.refraction}


def ray_corrections_from_dict(d: dict) -> RayCorrections:
    return RayCorrections(bool(d.get("aberration", False)), bool(d.get("refraction", False)))
