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

import math
from dataclasses import dataclass
from typing import Any, Optional, cast

import numpy as np

__all__ = [
    "RayCorrections",
    "CorrectionField",
    "ray_corrections_from_dict",
    "LIGHT_SPEED_M_S",
    "EARTH_ROTATION_RAD_S",
    "saastamoinen_k",
    "ground_factor",
]

LIGHT_SPEED_M_S = 299792458.0
EARTH_ROTATION_RAD_S = 2.0 * np.pi / 86164.0905
_P2_BASE = 0.8540
_FIELD_BLOCK = 1 << 15  # points per block of CorrectionField.evaluate_into (float32 rows)
_F32_EPS = 2.0**-24  # float32 unit roundoff (CorrectionField.evaluate_into)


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


def _schedule(mono):
    """The operations forming the monomials ``mono`` (rows 3.. of the scratch, in that
    order; the intermediate powers and pairs they need after them): ``(op, dst, a,
    b)`` with op 0 ``W[dst] = W[a] W[b]``, 1, 2, 3 the scaled row, column, height."""
    slot = {m: 3 + q for q, m in enumerate(mono)}
    nxt = [3 + len(mono)]
    done: dict = {}
    ops: list = []

    def get(m):
        if m in done:
            return done[m]
        if m in slot:
            dst = slot[m]
        else:
            dst = nxt[0]
            nxt[0] += 1
        i, j, k = m
        if m == (1, 0, 0):
            ops.append((1, dst, 0, 0))
        elif m == (0, 1, 0):
            ops.append((2, dst, 0, 0))
        elif m == (0, 0, 1):
            ops.append((3, dst, 0, 0))
        else:
            if k and (i or j):
                a, b = get((i, j, 0)), get((0, 0, k))
            elif k:
                a, b = get((0, 0, k - 1)), get((0, 0, 1))
            elif i and j:
                a, b = get((i, 0, 0)), get((0, j, 0))
            elif j:
                a, b = get((0, j - 1, 0)), get((0, 1, 0))
            else:
                a, b = get((i - 1, 0, 0)), get((1, 0, 0))
            ops.append((0, dst, a, b))
        done[m] = dst
        return dst

    for m in mono:
        get(m)
    return tuple(ops)


class CorrectionField:
    """The ray corrections tabulated as offsets of the camera's chart ratios.

    A corrected ray of pixel (row, col) at ground height ``h`` is ``e_z + (a + da)
    e_along + (b + db) e_across`` where ``a, b`` are the camera's ratios of ``col`` and
    ``(da, db)(row, col, h)`` (rad, tens of µrad) is smooth: the field holds both as
    polynomials in the scaled variables ``x, y, z`` in [-1, 1] of a box ``[r0, r1] x
    [c0, c1] x [h0, h1]``, fitted by least squares on a Chebyshev grid of exact values,
    pruned of the terms whose sum stays below ``prune`` (rad; ``|x^i y^j z^k| <= 1`` in
    the box, so that is a bound) and checked against exact values at the box's corners,
    edges and random points (:attr:`error_rad`, the largest difference seen).  Points
    outside the box are the caller's to evaluate exactly (:meth:`inside`).

    :meth:`evaluate_into` sums the monomials in float32 (half the memory traffic, twice
    the SIMD width): the offsets are tens of µrad and the monomials lie in [-1, 1], so
    the rounding stays below :attr:`rounding_rad` (~1e-12 rad, a worst case ~50x the
    errors seen), part of :attr:`bound_rad`; the constant term and the ``lin_b`` term
    (the camera's own ratio, 1e-2 rad) are added in float64.

    A third polynomial, optional, in metres (:attr:`terms_h`): the height offset ``dh``
    such that the corrected ray meets the *raised ellipsoid* of semi-axes ``(a + h +
    dh, b + h + dh)`` at the point of geodetic height ``h`` (a few mm per km of ``h``):
    ``localize`` then intersects that quadric alone, without the height step of
    :meth:`~pbsensor.geodesy.wgs84.WGS84Earth.intersect`.  It shares the monomials;
    its bound is :attr:`bound_h_m`.

    Parameters
    ----------
    box : ((r0, r1), (c0, c1), (h0, h1))
    terms_a, terms_b : sequences of ``(i, j, k, coefficient)``
    error_rad : float
        Largest difference from the exact offsets found at the check points.
    terms_h : sequence of ``(i, j, k, coefficient)``, optional
        The height offset (m); ``error_h_m``, ``slack_h_m`` as for the offsets.
    """

    def __init__(
        self,
        box,
        terms_a,
        terms_b,
        error_rad=np.nan,
        slack_rad=0.0,
        terms_h=None,
        error_h_m=np.nan,
        slack_h_m=0.0,
    ):
        self.box = tuple((float(lo), float(hi)) for lo, hi in box)
        self._mid = np.array([0.5 * (lo + hi) for lo, hi in self.box])
        self._inv = np.array([2.0 / (hi - lo) for lo, hi in self.box])
        self.terms_a = tuple((int(i), int(j), int(k), float(c)) for i, j, k, c in terms_a)
        self.terms_b = tuple((int(i), int(j), int(k), float(c)) for i, j, k, c in terms_b)
        self.terms_h: Optional[tuple] = None
        if terms_h is not None:
            self.terms_h = tuple((int(i), int(j), int(k), float(c)) for i, j, k, c in terms_h)
        self.error_rad = float(error_rad)
        self.slack_rad = float(slack_rad)
        self.error_h_m = float(error_h_m)
        self.slack_h_m = float(slack_h_m)
        every = self.terms_a + self.terms_b + (self.terms_h or ())
        pairs = sorted({(i, j) for i, j, _, _ in every})
        self._pairs = pairs
        self._kmax = max([k for _, _, k, _ in every] + [0])
        self._cm: Optional[np.ndarray] = None
        self._lip: Optional[float] = None
        self._plans: dict = {}
        self.rounding_rad = max(self._rounding_bound(t) for t in (self.terms_a, self.terms_b))
        self.rounding_h_m = self._rounding_bound(self.terms_h) if self.terms_h else 0.0
        #: a bound on |dh| over the box (m): the sum of the coefficients' sizes
        self.h_offset_max_m = sum(abs(c) for *_, c in self.terms_h) if self.terms_h else 0.0

    @property
    def has_height(self) -> bool:
        """Whether the field holds the height offset (:attr:`terms_h`)."""
        return self.terms_h is not None

    @property
    def bound_h_m(self) -> float:
        """The height offset's stated bound (m), as :attr:`bound_rad`."""
        return self.error_h_m + self.slack_h_m + self.rounding_h_m

    def _rounding_bound(self, terms: tuple) -> float:
        """A bound on the float32 rounding of :meth:`evaluate_into` for the output of
        ``terms`` (its unit).

        The scaled variables are rounded to float32 (3 roundings each: |error| <= 3 eps,
        they lie in [-1, 1]), a monomial of degree D is then off by <= (4 D - 1) eps
        (relative), its coefficient and the product by 2 eps more, and a sum of P terms
        adds (P - 1) eps of the sum of their sizes: ``eps sum |c| (4 D + P)`` over the
        non-constant terms (the constant is added in float64).  Re-expanding the height
        polynomials on a sub-range (``z = zm + zr t``, ``|zm| + |zr| <= 1``) raises no
        degree and no sum of the coefficients' sizes; its monomials are those
        ``x^i y^j t^q`` with ``q <= k`` of a term ``x^i y^j z^k``: P counts them (the
        other outputs' monomials have a zero coefficient here: exact)."""
        kmax: dict = {}
        for i, j, k, _ in terms:
            kmax[(i, j)] = max(kmax.get((i, j), 0), k)
        P = sum(k + 1 for k in kmax.values()) - (1 if (0, 0) in kmax else 0)
        s = sum(abs(c) * (4 * (i + j + k) + P) for i, j, k, c in terms if i or j or k)
        return s * _F32_EPS

    def lipschitz(self):
        """Bounds on ``|d(da, db)/d row|`` and ``|d(da, db)/d col|`` over the box
        (rad per row, per column: ``|x^i| <= 1`` there)."""
        out = []
        for axis in (0, 1):
            b = max(
                sum(abs(c) * (t[axis]) for *t, c in terms) for terms in (self.terms_a, self.terms_b)
            )
            out.append(b * self._inv[axis])
        return out[0], out[1]

    @property
    def lipschitz_max(self) -> float:
        """``max(lipschitz())`` (rad per row or column), computed once."""
        v = self._lip
        if v is None:
            v = max(self.lipschitz())
            self._lip = v
        return v

    @property
    def n_terms(self) -> int:
        return len(self.terms_a) + len(self.terms_b) + len(self.terms_h or ())

    @classmethod
    def fit(cls, exact, box, degrees, prune, n_check=4000, seed=0, prune_h=0.0, degrees_h=None):
        """Fit ``exact(rows, cols, h) -> (da, db)`` or ``(da, db, dh)`` (the height
        offset, m, of degrees ``degrees_h`` <= ``degrees``, pruned with ``prune_h``)
        over ``box`` with ``degrees`` = ``(row, col, h)`` polynomial degrees; see the
        class notes."""
        nodes = [np.cos(np.pi * (np.arange(d + 3) + 0.5) / (d + 3))[::-1] for d in degrees]
        grid = [g.ravel() for g in np.meshgrid(*nodes, indexing="ij")]
        pts = [0.5 * ((hi - lo) * g + lo + hi) for g, (lo, hi) in zip(grid, box)]
        values = exact(*pts)
        shape = tuple(x.size for x in nodes)
        dh_deg = tuple(
            min(d, e) for d, e in zip(degrees, degrees if degrees_h is None else degrees_h)
        )
        terms = []
        for v, budget, deg in zip(values, (prune, prune, prune_h), (degrees, degrees, dh_deg)):
            # the least squares of a tensor grid: the Kronecker product of the 1-D ones
            P = [np.linalg.pinv(np.vander(x, d + 1, increasing=True)) for x, d in zip(nodes, deg)]
            ijk = [
                (i, j, k)
                for i in range(deg[0] + 1)
                for j in range(deg[1] + 1)
                for k in range(deg[2] + 1)
            ]
            coef = np.einsum("ia,jb,kc,abc->ijk", *P, v.reshape(shape)).ravel()
            order = np.argsort(np.abs(coef))
            dropped = np.cumsum(np.abs(coef[order]))
            keep = np.sort(order[dropped > budget])
            terms.append([ijk[t] + (coef[t],) for t in keep])
        with_h = len(values) > 2
        field = cls(
            box,
            terms[0],
            terms[1],
            slack_rad=prune,
            terms_h=terms[2] if with_h else None,
            slack_h_m=prune_h if with_h else 0.0,
        )
        # check: the corners, the midpoints of edges and faces, and random points
        q = np.array([0.0, 0.5, 1.0])
        corners = [g.ravel() for g in np.meshgrid(q, q, q, indexing="ij")]
        rng = np.random.default_rng(seed)
        unit = [np.concatenate([cq, rng.random(n_check)]) for cq in corners]
        cp = [lo + (hi - lo) * u for u, (lo, hi) in zip(unit, box)]
        ex = exact(*cp)
        got = field(*cp, reduce=False, with_h=with_h)
        field.error_rad = float(max(np.abs(got[0] - ex[0]).max(), np.abs(got[1] - ex[1]).max()))
        if with_h:
            field.error_h_m = float(np.abs(got[2] - ex[2]).max())
        return field

    def inside(self, rows, cols, h):
        (r0, r1), (c0, c1), (h0, h1) = self.box
        return (rows >= r0) & (rows <= r1) & (cols >= c0) & (cols <= c1) & (h >= h0) & (h <= h1)

    def clip(self, rows, cols, h):
        """The points moved onto the box (to evaluate the field anywhere, bounded)."""
        (r0, r1), (c0, c1), (h0, h1) = self.box
        return np.clip(rows, r0, r1), np.clip(cols, c0, c1), np.clip(h, h0, h1)

    def all_inside(self, rows: np.ndarray, cols: np.ndarray, h: Any) -> bool:
        (r0, r1), (c0, c1), (h0, h1) = self.box
        h = np.asarray(h, dtype=float)
        return bool(
            rows.min() >= r0
            and rows.max() <= r1
            and cols.min() >= c0
            and cols.max() <= c1
            and h.min() >= h0
            and h.max() <= h1
        )

    def _outputs(self) -> tuple:
        """The terms of every output: (a, b) or (a, b, h)."""
        return (self.terms_a, self.terms_b) + ((self.terms_h,) if self.terms_h else ())

    def _matrix(self):
        """``(n (K + 1), P)`` coefficients (n = 2 or 3 outputs): row ``t (K + 1) + k``
        holds those of ``z^k`` of output ``t`` (a, b, h) for the monomial pairs
        ``self._pairs``."""
        Cm = self._cm
        if Cm is None:
            K = self._kmax
            pos = {p: q for q, p in enumerate(self._pairs)}
            outs = self._outputs()
            Cm = np.zeros((len(outs) * (K + 1), len(self._pairs)))
            for t, terms in enumerate(outs):
                for i, j, k, c in terms:
                    Cm[t * (K + 1) + k, pos[(i, j)]] += c
            self._cm = Cm
        return Cm

    @property
    def bound_rad(self) -> float:
        """The stated bound: :attr:`error_rad` plus what an evaluation may drop and its
        float32 rounding (:attr:`rounding_rad`)."""
        return self.error_rad + self.slack_rad + self.rounding_rad

    def _plan(
        self, zm: float, zr: float, slack: Optional[float] = None, with_h: bool = False
    ) -> tuple:
        """The polynomial for heights ``z = zm + zr t`` (``|t| <= 1``): ``(K, mono,
        C32, c0, need, ops)``, the monomials ``x^i y^j t^k`` (``mono``, without the
        constant), their coefficients ``C32`` (float32, n x len(mono), n = 2, or 3
        ``with_h``) and the constants ``c0`` (float64, n), every coefficient whose share
        of the bound is not needed dropped: the smallest ones first while their sum
        stays below :attr:`slack_rad` (``|t^k x^i y^j| <= 1`` in the box, so that is a
        bound; the height offset's below :attr:`slack_h_m`).  ``slack`` (rad): another
        budget for the offsets' dropped coefficients (a coarser polynomial, bound
        ``error_rad + slack + rounding_rad``)."""
        slack = self.slack_rad if slack is None else float(slack)
        with_h = bool(with_h and self.terms_h is not None)
        key = (zm, zr, slack, with_h)
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        K = self._kmax
        P = len(self._pairs)
        nt = 3 if with_h else 2
        B = np.zeros((K + 1, K + 1))
        for k in range(K + 1):
            for j in range(k + 1):
                B[k, j] = math.comb(k, j) * zm ** (k - j) * zr**j
        Cfull = self._matrix().reshape(-1, K + 1, P)[:nt]
        Ct = np.einsum("tkp,kj->tjp", Cfull, B)
        for rows_t, budget in ((slice(0, 2), slack), (slice(2, 3), self.slack_h_m)):
            part = Ct[rows_t]  # a view: pruned in place
            if part.size == 0:
                continue
            flat = np.abs(part).ravel()
            order = np.argsort(flat, kind="stable")
            drop = order[np.cumsum(flat[order]) <= budget]
            part.reshape(-1)[drop] = 0.0
        used = np.abs(Ct).sum(axis=0) > 0  # (K + 1, P)
        mono = [
            (i, j, k)
            for q, (i, j) in enumerate(self._pairs)
            for k in range(K + 1)
            if used[k, q] and (i, j, k) != (0, 0, 0)
        ]
        pos = {p: q for q, p in enumerate(self._pairs)}
        Cm = np.zeros((nt, len(mono) + 1))
        for m, (i, j, k) in enumerate(mono):
            Cm[:, m] = Ct[:, k, pos[(i, j)]]
        if (0, 0) in pos:
            Cm[:, -1] = Ct[:, 0, pos[(0, 0)]]
        Kt = max([k for _, _, k in mono] + [0])
        # the monomials evaluate_into forms on the way (powers, pairs): the rows it needs
        seen = set(mono)
        stack = list(mono)
        while stack:
            i, j, k = stack.pop()
            if k and (i or j):
                deps = [(i, j, 0), (0, 0, k)]
            elif k > 1:
                deps = [(0, 0, k - 1), (0, 0, 1)]
            elif i and j:
                deps = [(i, 0, 0), (0, j, 0)]
            elif j > 1:
                deps = [(0, j - 1, 0), (0, 1, 0)]
            elif i > 1:
                deps = [(i - 1, 0, 0), (1, 0, 0)]
            else:
                deps = []
            for dep in deps:
                if dep not in seen:
                    seen.add(dep)
                    stack.append(dep)
        C32 = np.ascontiguousarray(Cm[:, :-1], dtype=np.float32)
        c0 = tuple(float(v) for v in Cm[:, -1])
        # rows: 3 + the monomials and their helpers + the sums (float64 rows, each used
        # as a float32 row of the same length: the first half of its bytes)
        plan = (Kt, mono, C32, c0, 3 + len(seen) + nt, _schedule(mono))
        if len(self._plans) > 64:
            self._plans.clear()
        self._plans[key] = plan
        return plan

    def evaluate_into(
        self,
        rows,
        cols,
        h,
        out_a,
        out_b,
        work,
        *,
        slack=None,
        h_range=None,
        lin_b=None,
        out_h=None,
    ):
        """``(da, db)`` of 1-D points of the box into ``out_a``, ``out_b`` (the same
        reduction of the height polynomials as :meth:`__call__`), in the scratch
        ``work(k, m)`` (a callable giving ``k`` float64 rows of ``m`` values, used as
        float32 rows); ``h`` an array like ``rows`` or a scalar, ``h_range`` its (min,
        max) if known.  ``slack`` (rad, default :attr:`slack_rad`): what the dropped
        coefficients may sum to (a larger one gives a cheaper, coarser evaluation:
        error up to ``error_rad + slack + rounding_rad``).  The monomials ``x^i y^j
        t^k`` in use are formed once each in float32 and summed in one pass (one
        einsum).  ``lin_b = (b0, b1)``: ``b0 + b1 cols`` added to ``out_b`` in float64
        (never dropped).  ``out_h``: receives the height offset (m; the field must
        have it, :attr:`has_height`)."""
        hh = np.asarray(h, dtype=float)
        if h_range is None:
            h_range = (float(hh.min()), float(hh.max())) if hh.size else (0.0, 0.0)
        zm, zr = self._height_frame(h_range)
        if out_h is not None and self.terms_h is None:
            raise ValueError("this CorrectionField holds no height offset")
        plan = self._plan(zm, zr, slack, with_h=out_h is not None)
        need = plan[4]
        lb = None if lin_b is None else (float(lin_b[0]), float(lin_b[1]))
        n = rows.shape[0]
        block = _FIELD_BLOCK
        if n > block:  # blocks whose monomials stay in the cache
            W = work(need, block)
            for lo in range(0, n, block):
                sl = slice(lo, min(n, lo + block))
                self._evaluate_block(
                    rows[sl],
                    cols[sl],
                    hh if hh.ndim == 0 else hh[sl],
                    out_a[sl],
                    out_b[sl],
                    W[:, : sl.stop - sl.start],
                    zm,
                    zr,
                    plan,
                    lb,
                    None if out_h is None else out_h[sl],
                )
            return out_a, out_b
        self._evaluate_block(rows, cols, hh, out_a, out_b, work(need, n), zm, zr, plan, lb, out_h)
        return out_a, out_b

    def _height_frame(self, h_range):
        """``(zm, zr)``: the normalised heights of ``h_range`` as ``zm + zr t``,
        ``|t| <= 1`` (``zr = 0`` for one height), the frame of :meth:`_plan`."""
        zl = (h_range[0] - self._mid[2]) * self._inv[2]
        zh = (h_range[1] - self._mid[2]) * self._inv[2]
        if h_range[0] == h_range[1]:
            return zl, 0.0
        return 0.5 * (zl + zh), 0.5 * (zh - zl)

    def compiled_plan(self, h_range, with_h=False, slack=None):
        """What the compiled kernel (``_kernels_numba.field_eval``) takes for heights in
        ``h_range``: ``(mono, C, c0, prm)``, the monomials of :meth:`_plan` (an int64
        ``(m, 3)`` array of ``(i, j, k)``), their coefficients (float64, ``(2 or 3, m)``,
        the float32 values of the plan), the constants and the normalisation ``(mid_r,
        inv_r, mid_c, inv_c, h_off, h_scale)`` of :meth:`evaluate_into`.  Cached with
        the plan; ``slack`` as there."""
        zm, zr = self._height_frame(h_range)
        with_h = bool(with_h and self.terms_h is not None)
        key = ("compiled", zm, zr, with_h, slack)
        got = self._plans.get(key)
        if got is None:
            _, mono, C32, c0, _, _ = self._plan(zm, zr, slack, with_h=with_h)
            M = np.array(mono, dtype=np.int64).reshape(-1, 3)
            C = np.ascontiguousarray(C32, dtype=np.float64).reshape(len(c0), -1)
            h_off = float(self._mid[2] + zm / self._inv[2])
            h_scale = float(self._inv[2] / zr) if zr != 0.0 else 0.0
            prm = np.array([self._mid[0], self._inv[0], self._mid[1], self._inv[1], h_off, h_scale])
            got = (M, C, np.array(c0, dtype=float), prm)
            self._plans[key] = got
        return got

    def _evaluate_block(self, rows, cols, hh, out_a, out_b, W, zm, zr, plan, lin_b, out_h):
        _, mono, C32, c0, _, ops = plan
        n = rows.shape[0]
        W = W.view(np.float32)  # each row: 2 n float32 values, the first n used
        nm = len(mono)
        # Python floats: float32 arithmetic on the float32 rows (NumPy 1.x and 2.x alike)
        mid_r, inv_r = float(self._mid[0]), float(self._inv[0])
        mid_c, inv_c = float(self._mid[1]), float(self._inv[1])
        for op, dst, s1, s2 in ops:  # the monomials (_schedule)
            o = W[dst, :n]
            if op == 0:
                np.multiply(W[s1, :n], W[s2, :n], out=o)
            elif op == 1:
                np.subtract(rows, mid_r, out=o)
                o *= inv_r
            elif op == 2:
                np.subtract(cols, mid_c, out=o)
                o *= inv_c
            else:
                np.subtract(hh, float(self._mid[2] + zm / self._inv[2]), out=o)
                o *= float(self._inv[2] / zr)
        if nm:
            Q = W[3 + len(ops) : 3 + len(ops) + len(c0), :n]  # after every monomial
            np.einsum("qp,pn->qn", C32, W[3 : 3 + nm, :n], out=Q)  # no BLAS: one pass
            np.add(Q[0], c0[0], out=out_a, dtype=np.float64)
            if lin_b is not None:
                np.multiply(cols, lin_b[1], out=out_b)
                out_b += Q[1]
                out_b += c0[1] + lin_b[0]
            else:
                np.add(Q[1], c0[1], out=out_b, dtype=np.float64)
            if out_h is not None:
                np.add(Q[2], c0[2], out=out_h, dtype=np.float64)
        else:
            out_a[...] = c0[0]
            if lin_b is not None:
                np.multiply(cols, lin_b[1], out=out_b)
                out_b += c0[1] + lin_b[0]
            else:
                out_b[...] = c0[1]
            if out_h is not None:
                out_h[...] = c0[2]

    def __call__(self, rows, cols, h, *, reduce=True, with_h=False):
        """``(da, db)`` at points of the box (rad, arrays like ``rows``); ``with_h``:
        ``(da, db, dh)``, the height offset (m) too.

        The height polynomials are re-expanded in the local variable ``t`` of the
        heights at hand (``z = zm + zr t``, ``|t| <= 1``) and the smallest coefficients
        dropped while their sum stays below :attr:`slack_rad` (a bound: ``|t^k x^i
        y^j| <= 1``): a set of points of one height, or of a few hundred metres, needs
        one to three powers instead of the box's five to seven, and fewer monomials
        (:meth:`evaluate_into`; ``reduce=False``: every term, Horner in z).
        """
        rows = np.asarray(rows, dtype=float)
        n = rows.shape
        if reduce:
            r = rows.ravel()
            c = np.broadcast_to(np.asarray(cols, dtype=float), n).ravel()
            hh = np.asarray(h, dtype=float)
            if hh.size > 1:
                hh = np.broadcast_to(hh, n).ravel()
            oa, ob = np.empty(r.size), np.empty(r.size)
            oh = np.empty(r.size) if with_h else None
            self.evaluate_into(r, c, hh, oa, ob, lambda k, m: np.empty((k, m)), out_h=oh)
            if with_h:
                return oa.reshape(n), ob.reshape(n), cast(np.ndarray, oh).reshape(n)
            return oa.reshape(n), ob.reshape(n)
        if with_h and self.terms_h is None:
            raise ValueError("this CorrectionField holds no height offset")
        x = (rows - self._mid[0]).ravel()
        x *= self._inv[0]
        y = np.broadcast_to(np.asarray(cols, dtype=float), n).ravel() - self._mid[1]
        y *= self._inv[1]
        h = np.asarray(h, dtype=float)
        const_h = h.size == 1 or bool(h.ndim and h.min() == h.max())
        # the monomials x^i y^j of the pairs in use, one row each
        M = np.empty((len(self._pairs), x.size))
        xp = [None, x]
        yp = [None, y]
        for _ in range(2, max([i for i, _ in self._pairs] + [0]) + 1):
            xp.append(xp[-1] * x)
        for _ in range(2, max([j for _, j in self._pairs] + [0]) + 1):
            yp.append(yp[-1] * y)
        for q, (i, j) in enumerate(self._pairs):
            if i and j:
                np.multiply(xp[i], yp[j], out=M[q])
            elif i or j:
                M[q] = xp[i] if i else yp[j]
            else:
                M[q] = 1.0
        K = self._kmax
        P = len(self._pairs)
        nt = 3 if with_h else 2
        Cm = self._matrix()[: nt * (K + 1)]
        if const_h:
            zm = (float(h.flat[0]) - self._mid[2]) * self._inv[2]
            zr = 0.0
        else:
            z = np.broadcast_to(h, n).ravel() - self._mid[2]
            z *= self._inv[2]
            zl, zh = float(z.min()), float(z.max())
            zm, zr = 0.5 * (zl + zh), 0.5 * (zh - zl)
        if reduce or const_h:
            # z^k = sum_j C(k, j) zm^(k - j) zr^j t^j
            B = np.zeros((K + 1, K + 1))
            for k in range(K + 1):
                for j in range(k + 1):
                    B[k, j] = math.comb(k, j) * zm ** (k - j) * zr**j
            Ct = np.einsum("tkp,kj->tjp", Cm.reshape(nt, K + 1, P), B)
            tail = np.cumsum(np.abs(Ct).sum(axis=2)[:, ::-1], axis=1)[:, ::-1].max(axis=0)
            Kt = K
            while Kt > 0 and tail[Kt] <= 0.0:
                Kt -= 1
            Cm = Ct[:, : Kt + 1].reshape(nt * (Kt + 1), P)
            K = Kt
            if K > 0:
                z -= zm
                z *= 1.0 / zr
        Q = np.einsum("qp,pn->qn", Cm, M)  # no BLAS: one pass over M
        out = []
        for t in range(nt):
            acc = Q[t * (K + 1) + K]
            for k in range(K - 1, -1, -1):  # Horner in z (or t)
                acc *= z
                acc += Q[t * (K + 1) + k]
            out.append(acc.reshape(n))
        return tuple(out)
