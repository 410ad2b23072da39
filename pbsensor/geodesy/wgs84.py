"""The WGS84 ellipsoid as an Earth model (Popescu, with its errata fixed).

:class:`WGS84Earth` has the methods of :class:`pbsensor.SphericalEarth`, so
``PushbroomModel``, the ``Transformer`` and everything built on them work unchanged.

* ``intersect(S, d, h)``: first intersection of rays with the surface at geodetic height
  ``h``.  For ``h = 0`` it is Popescu's quadratic ``A u^2 + 2 B u + C = 0`` (exact); for
  ``h != 0`` the offset surface is not an ellipsoid: the ray meets the ellipsoid of
  semi-axes ``(a + h, b + h)`` (one quadratic), whose height there differs from h by a
  closed-form ``delta`` (<= 1.4e-6 |h|), and one Newton step with its second-order term
  lands on the surface (|h| <= 12.5 km; float64 floor ~3e-9 m in height, tested against
  an extended-precision reference).  Higher surfaces and grazing rays: Newton iterations
  on the ray parameter with the exact derivative ``d h / d u = n . d`` (``n`` =
  geodetic normal) until the error bound of the last step is below 1e-10 m.
* ``surface_lonlat_deg(X, h)``: the latitude of a point known to lie at height h from the
  raised ellipsoid's normal and one step of ``tan(lat) = Z (N + h) / (U (N (1 - e^2) +
  h))`` (exact to < 1e-12 degree up to 120 km); one arctan each for longitude and
  latitude (arctan2 costs two).  The kernels work in per-thread scratch buffers.
* Geodetic conversion: :func:`geodetic_from_cartesian` (Bowring's start plus two
  fixed-point refinements) is exact to ~1e-14 degree against the closed-form forward
  conversion and agrees with pyproj (PROJ's ``cart`` inverse,
  :meth:`WGS84Earth.to_geodetic_pyproj`) to < 1e-9 degree for heights up to 100 km
  (tested).  Above that PROJ itself drifts (5e-8 degree at 1000 km), so
  :meth:`WGS84Earth.to_geodetic` uses the exact routine; it is also faster.
* Popescu's closing formula ``B = (1 - e^2)^-1 arctan(Z / U)`` is not the geodetic
  latitude (docs/design.md, "Errata"); on the ellipsoid surface ``tan B = Z / ((1 - e^2) U)``.
  :func:`popescu_latitude_deg` evaluates the printed formula so tests can show its error
  (about 0.1 degree at mid-latitudes).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..enums import Status
from ._near import (
    MAX_OFFSET_RAD,
    add_angle,
    atan_small,
    near_angles,
    small_bound,
    turn_to_meridian,
)
from .sphere import enu_basis

__all__ = ["WGS84Earth", "geodetic_from_cartesian", "popescu_latitude_deg"]

_NEWTON_TOL_M = 1e-10  # bound on the error left after the last Newton step
_FAST_H_M = 1.0e4  # |h| up to which Bowring's formula alone is exact enough (up())
_NEWTON_MAX_ITER = 12
_ONE_STEP_H_M = 12.5e3  # |h| up to which intersect's closed-form step is exact
_SECOND_ORDER_MAX_M = 1e-7  # beyond: that step's second-order term is not trusted
_ONE_FIXED_POINT_H_M = 1.2e5  # |h| up to which surface_lonlat_deg's one step is exact
_DEG = 180.0 / np.pi
_RAD = np.pi / 180.0


def geodetic_from_cartesian(
    X: ArrayLike, a: float, e2: float, n_refine: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact geodetic (lon, lat) in radians and height (m) of Earth-fixed points.

    Bowring's (1976) formula gives the start; two refinements of
    ``tan(lat) = Z / (p (1 - e^2 N / (N + h)))`` bring it to machine precision for any
    point outside a few km of the Earth's centre.

    Parameters
    ----------
    X : ndarray, shape (3, ...)
        Earth-fixed Cartesian coordinates (m).
    a : float
        Semi-major axis (m).
    e2 : float
        First eccentricity squared.
    n_refine : int
        Fixed-point refinements after Bowring's formula (2: exact to ~1e-14 degree
        anywhere above a few km from the centre; 0: Bowring alone, exact to < 1e-11
        degree and < 1e-8 m for |h| <= 10 km, used by the hot path).

    Returns
    -------
    lon, lat, h : ndarray
        Radians, radians, metres above the ellipsoid.

    Examples
    --------
    >>> import numpy as np
    >>> e = WGS84Earth()
    >>> X = e.to_cartesian(10.0, 45.0, 1000.0)
    >>> lon, lat, h = geodetic_from_cartesian(X, e.semi_major_axis_m, e.e2)
    >>> round(float(np.degrees(lat)), 9), round(float(h), 6)
    (45.0, 1000.0)
    """
    X = np.asarray(X, dtype=float)
    x, y, z = X[0], X[1], X[2]
    b = a * np.sqrt(1.0 - e2)
    ep2 = e2 / (1.0 - e2)
    p = np.hypot(x, y)
    u = np.arctan2(a * z, b * p)
    su, cu = np.sin(u), np.cos(u)
    lat = np.arctan2(z + ep2 * b * su**3, p - e2 * a * cu**3)
    for _ in range(n_refine):
        s = np.sin(lat)
        c = np.cos(lat)
        N = a / np.sqrt(1.0 - e2 * s * s)
        h = p * c + z * s - a * np.sqrt(1.0 - e2 * s * s)
        lat = np.arctan2(z, p * (1.0 - e2 * N / (N + h)))
    s = np.sin(lat)
    h = p * np.cos(lat) + z * s - a * np.sqrt(1.0 - e2 * s * s)
    lon = np.arctan2(y, x)
    return lon, lat, h


def _bowring_sin_cos(X, a, e2):
    """Bowring's (1976) geodetic latitude without trigonometric functions.

    Returns ``(p, num, den, h)`` with ``p = hypot(x, y)``, ``lat = arctan2(num, den)``
    and the height ``h``; ``sin(lat) = num / hypot(num, den)`` and the geodetic normal is
    ``(cos(lat) x / p, cos(lat) y / p, sin(lat))``.  The same numbers as
    :func:`geodetic_from_cartesian` with ``n_refine=0`` (sin and cos of Bowring's
    parametric latitude come from its tangent), at a fraction of the cost: the hot path
    of :meth:`WGS84Earth.intersect` needs only the height and the normal.
    """
    x, y, z = X[0], X[1], X[2]
    b = a * np.sqrt(1.0 - e2)
    ep2 = e2 / (1.0 - e2)
    p = np.sqrt(x * x + y * y)  # (hypot is 2.5x slower; no overflow at Earth scales)
    az, bp = a * z, b * p
    t = np.sqrt(az * az + bp * bp)
    su, cu = az / t, bp / t
    num = z + ep2 * b * su * su * su
    den = p - e2 * a * cu * cu * cu
    r = np.sqrt(num * num + den * den)
    sl, cl = num / r, den / r
    h = p * cl + z * sl - a * np.sqrt(1.0 - e2 * sl * sl)
    return p, num, den, h


def popescu_latitude_deg(X, e2=None):
    """Popescu's printed closing formula ``B = (1 - e^2)^-1 arctan(Z / U)`` (degrees).

    Kept only to show that it is not the geodetic latitude (docs/design.md, "Errata"): compare
    with :meth:`WGS84Earth.to_geodetic`.  On the ellipsoid surface the exact relation is
    ``tan B = Z / ((1 - e^2) U)``.

    Examples
    --------
    >>> e = WGS84Earth()
    >>> X = e.to_cartesian(0.0, 45.0, 0.0)
    >>> round(float(popescu_latitude_deg(X)) - 45.0, 2)   # about 0.1 degree off
    0.11
    """
    if e2 is None:
        e2 = WGS84Earth().e2
    X = np.asarray(X, dtype=float)
    U = np.hypot(X[0], X[1])
    return np.degrees(np.arctan(X[2] / U) / (1.0 - e2))


_POOL = threading.local()


def _scratch(k, shape):
    """``k`` scratch float arrays of ``shape``, reused between calls (per thread).

    The kernels below run on chunks of ~16k points; fresh temporaries of that size cost
    their page faults (~2 ns per element each, more than the arithmetic), so they work
    in buffers that stay allocated.  Never returned to callers.
    """
    m = math.prod(shape)
    buf = getattr(_POOL, "buf", None)
    if buf is None or buf.shape[0] < k or buf.shape[1] < m:
        rows = k if buf is None else max(k, buf.shape[0])
        cols = m if buf is None else max(m, buf.shape[1])
        buf = np.empty((rows, cols))
        _POOL.buf = buf
    return [buf[j, :m].reshape(shape) for j in range(k)]


@functools.lru_cache(maxsize=8)
def _pyproj_transformers(a, inv_f):
    """(geocentric -> geographic, geographic -> geocentric) pyproj transformers."""
    # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
    from pyproj import CRS, Transformer

    ell = f"+a={a!r} +rf={inv_f!r}"
    geocent = CRS.from_proj4(f"+proj=geocent {ell} +units=m +no_defs")
    geog = CRS.from_proj4(f"+proj=longlat {ell} +no_defs")
    fwd = Transformer.from_crs(geocent, geog, always_xy=True)
    inv = Transformer.from_crs(geog, geocent, always_xy=True)
    return fwd, inv


def _raised_normal_sin2(wz, ia, ib, s2, g2, t, c2):
    """``sin^2`` of the latitude of the raised ellipsoid's normal (into ``s2``) and the
    normal's squared norm ``|g|^2`` (into ``g2``) at the points whose scaled position
    (a unit vector, the ellipsoid ``(1 / ia, 1 / ib)`` made a sphere) has the z
    component ``wz``: ``|g|^2 = ia^2 + wz^2 (ib^2 - ia^2)``, ``g_z^2 = wz^2 ib^2``.
    ``ia``, ``ib`` arrays or scalars; ``t``, ``c2`` scratch."""
    np.multiply(wz, wz, out=s2)
    if np.ndim(ia) == 0:
        np.multiply(s2, ib * ib - ia * ia, out=g2)
        g2 += ia * ia
        s2 *= ib * ib
    else:
        np.multiply(ib, ib, out=t)
        np.multiply(ia, ia, out=g2)
        np.subtract(t, g2, out=c2)
        c2 *= s2
        g2 += c2  # |g|^2
        s2 *= t  # g_z^2
    s2 /= g2


@dataclass(frozen=True)
class WGS84Earth:
    """The WGS84 reference ellipsoid, rotating uniformly.

    Parameters
    ----------
    semi_major_axis_m : float
        Equatorial radius ``a`` (default 6378137 m).
    inverse_flattening : float
        ``1 / f`` (default 298.257223563).
    mu : float
        Geocentric gravitational constant GM (default 3.986004418e14 m^3/s^2; Rodrigues
        & Machado use the older 3.986005e14 of WGS84 G1150).
    omega_rad_s : float
        Rotation rate (default 7.292115e-5 rad/s).
    j2 : float
        Second zonal harmonic (only for sun-synchronous inclinations).

    Examples
    --------
    >>> e = WGS84Earth()
    >>> X = e.to_cartesian(30.0, 45.0, 100.0)
    >>> [round(float(v), 6) for v in e.to_geodetic(X)]
    [30.0, 45.0, 100.0]
    >>> round(e.semi_minor_axis_m, 4)
    6356752.3142
    """

    semi_major_axis_m: float = 6378137.0
    inverse_flattening: float = 298.257223563
    mu: float = 3.986004418e14
    omega_rad_s: float = 7.292115e-5
    j2: float = 1.08262668e-3

    def __post_init__(self):
        for name in ("semi_major_axis_m", "inverse_flattening", "mu", "omega_rad_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"WGS84Earth.{name} must be a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.inverse_flattening <= 1.0:
            raise ValueError("WGS84Earth.inverse_flattening must be > 1")

    # -- constants -------------------------------------------------------------
    @property
    def flattening(self) -> float:
        return 1.0 / self.inverse_flattening

    @property
    def e2(self) -> float:
        """First eccentricity squared ``(a^2 - b^2) / a^2``."""
        f = self.flattening
        return f * (2.0 - f)

    @property
    def semi_minor_axis_m(self) -> float:
        return self.semi_major_axis_m * (1.0 - self.flattening)

    @property
    def rotation_rate(self) -> float:
        """Earth rotation rate (rad/s)."""
        return self.omega_rad_s

    @property
    def sidereal_day_s(self) -> float:
        return 2.0 * np.pi / self.omega_rad_s

    @property
    def reference_radius_m(self) -> float:
        """Equatorial radius (used to place circular orbits and by guidance)."""
        return self.semi_major_axis_m

    # -- geometry (component-first arrays) -------------------------------------
    @property
    def _r_min(self) -> float:
        """Smallest radius of curvature of the ellipsoid (meridian, at the equator)."""
        return self.semi_major_axis_m * (1.0 - self.e2)

    def _quadratic(self, S, d, A, B):
        """Smallest root of |(S + u d) / (A, A, B)| = 1 and its discriminant."""
        ia2 = 1.0 / (A * A)
        ib2 = 1.0 / (B * B)
        qa = (d[0] * d[0] + d[1] * d[1]) * ia2 + d[2] * d[2] * ib2
        qb = (S[0] * d[0] + S[1] * d[1]) * ia2 + S[2] * d[2] * ib2
        qc = (S[0] * S[0] + S[1] * S[1]) * ia2 + S[2] * S[2] * ib2 - 1.0
        disc = qb * qb - qa * qc
        with np.errstate(invalid="ignore"):
            u = (-qb - np.sqrt(disc)) / qa
        return u, disc

    def intersect(self, S, d, h, *, out=None, work=None, h_range=None, sin2_out=None, raised=False):
        """First intersection of the rays ``S + u d`` (u > 0) with the surface at height h.

        Closed form near the surface (``|h| <= 12.5 km``): the ray meets the raised
        ellipsoid of semi-axes ``(a + h, b + h)`` (one quadratic, its near root in the
        stable form ``qc / (-qb + sqrt(disc))``); that point's geodetic height is
        ``h + delta`` with (``phi`` the latitude of the raised ellipsoid's normal there)

            delta = -2 h (a - b)^2 cos^2(phi) sin^2(phi) / ((Q + P) (T + P + h)),
            P = sqrt(a^2 c^2 + b^2 s^2), Q = a c^2 + b s^2, T = sqrt(A^2 c^2 + B^2 s^2)

        (``h0 = T - P`` is the difference of the two support functions; written as above
        it has no cancellation; ``|delta| <= 1.4e-6 |h|``), exact up to
        ``(M + h) dphi^2 / 2`` where ``dphi <= 4.4e-13 |h| / m`` is the angle between
        that normal and the geodetic one (< 1e-10 m at 12.5 km).  One Newton step along the ray
        with its second-order term (``h'' = (|d|^2 - (n.d)^2) / (P + h)``, the curvature
        known to ~0.7 %; left out when its bound is below 1e-11 m for every ray) then lands
        on the surface at height h to < 1e-9 m.  Points
        where that second-order term exceeds 1e-7 m (grazing rays) and surfaces higher
        than 12.5 km go on with the iterative Newton refinement (exact normal and
        height, see the module notes).  ``h = 0``: the quadratic alone is exact.

        Parameters
        ----------
        S, d : array_like, shape (3, n)
            Ray origins and directions (Earth-fixed, metres; ``d`` need not be unit);
            any sequence of three arrays.
        h : ndarray, shape (n,) or scalar
            Geodetic height above the ellipsoid (m).
        out : sequence of three arrays, optional
            Where to write X (may be ``S`` itself).
        work : sequence of arrays, optional
            Fourteen scratch arrays like ``d[0]`` (fewer: ignored, as for
            :class:`SphericalEarth`'s five; the kernel then uses its own).
        h_range : (float, float), optional
            ``(min, max)`` of ``h`` when the caller knows them (saves two passes).
        sin2_out : ndarray, optional
            Receives ``sin^2`` of the latitude of the raised ellipsoid's normal at the
            intersections (the one :meth:`surface_lonlat_deg` starts from, to ~1e-9
            relative: taken 2 cm or less away) when the closed-form step ran for every
            point; the result is then ``(X, status, filled)``.
        raised : bool
            Intersect the raised ellipsoid ``(a + h, b + h)`` itself (the quadratic
            alone, no height step): for a caller whose ``h`` is already the raised
            height of the point it wants (the correction field's height offset added).

        Returns
        -------
        X : ndarray, shape (3, n), or ``out``
            Intersection points (NaN where there is none).
        status : ndarray of int8, shape (n,)
            ``Status.OK``, ``MISSED_EARTH``, ``BEHIND_SENSOR`` or ``NOT_CONVERGED``.

        Examples
        --------
        >>> import numpy as np
        >>> e = WGS84Earth()
        >>> S = np.array([[7.0e6], [0.0], [1.0e5]])
        >>> d = np.array([[-1.0], [0.0], [0.0]])
        >>> X, st = e.intersect(S, d, 500.0)
        >>> round(float(e.to_geodetic(X)[2][0]), 6), int(st[0])
        (500.0, 0)
        """
        a, b = self.semi_major_axis_m, self.semi_minor_axis_m
        filled = False  # sin2_out written
        Sx, Sy, Sz = (np.asarray(S[k], dtype=float) for k in range(3))
        dx, dy, dz = (np.asarray(d[k], dtype=float) for k in range(3))
        shape = np.broadcast(Sx, dx).shape
        if work is not None and len(work) >= 14 and all(np.shape(x) == shape for x in work[:14]):
            w = list(work[:14])  # the caller's rows (warm in the caches)
        else:
            w = _scratch(14, shape)
        hh = np.asarray(h, dtype=float)
        if h_range is not None and hh.size:
            uniform = hh.ndim == 0 or h_range[0] == h_range[1]
        else:
            uniform = hh.size == 0 or hh.ndim == 0 or bool(hh.min() == hh.max())
        if uniform:  # scalars: no per-point divisions
            hv: Any = float(hh.flat[0]) if hh.size else 0.0
            ia: Any = 1.0 / (a + hv)
            ib: Any = 1.0 / (b + hv)
            h_max = abs(hv)
        else:
            hv = hh if hh.shape == shape else np.broadcast_to(hh, shape)
            ia = np.add(hv, a, out=w[12])
            np.divide(1.0, ia, out=ia)
            ib = np.add(hv, b, out=w[13])
            np.divide(1.0, ib, out=ib)
            if h_range is not None:
                h_max = max(abs(float(h_range[0])), abs(float(h_range[1])))
            else:
                h_max = float(np.abs(hh).max())
        # the ray where the raised ellipsoid (a + h, b + h) is the unit sphere
        px, py, pz = (np.multiply(v, s, out=o) for v, s, o in zip((Sx, Sy, Sz), (ia, ia, ib), w))
        qx, qy, qz = (
            np.multiply(v, s, out=o) for v, s, o in zip((dx, dy, dz), (ia, ia, ib), w[3:])
        )
        t, qa, qb, qc = w[6:10]
        np.multiply(qx, qx, out=qa)
        qa += np.multiply(qy, qy, out=t)
        qa += np.multiply(qz, qz, out=t)
        np.multiply(px, qx, out=qb)
        qb += np.multiply(py, qy, out=t)
        qb += np.multiply(pz, qz, out=t)
        np.multiply(px, px, out=qc)
        qc += np.multiply(py, py, out=t)
        qc += np.multiply(pz, pz, out=t)
        qc -= 1.0
        disc = np.multiply(qb, qb, out=w[10])
        disc -= np.multiply(qa, qc, out=t)
        status = np.zeros(shape, dtype=np.int8)
        if disc.size and not disc.min() >= 0:
            miss = ~(disc >= 0)
            status[miss] = Status.MISSED_EARTH
            disc[miss] = np.nan
        u = np.sqrt(disc, out=disc)
        u -= qb
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(qc, u, out=u)  # the near root, (-qb - sqrt(disc)) / qa
        if raised:  # the raised ellipsoid itself: sin^2 of its normal if asked
            if sin2_out is not None:
                wz = w[0]
                np.multiply(qz, u, out=wz)
                wz += pz  # the scaled point's z (a unit vector)
                _raised_normal_sin2(wz, ia, ib, sin2_out, w[1], t, w[3])
                filled = True
        elif h_max > 0.0:
            if h_max <= _ONE_STEP_H_M:
                far = self._height_step_near(
                    u,
                    (px, py, pz),
                    (qx, qy, qz),
                    (dx, dy, dz),
                    hv,
                    ia,
                    ib,
                    qa,
                    qb,
                    # rows dead by then (px, py, qx, qy, qc, t; ia, ib once squared):
                    # fewer cold rows for the caches
                    [w[0], w[1], w[3], w[4], w[9], w[6], w[12], w[13], w[11]],
                    h_max,
                    sin2_out,
                )
            else:
                far = np.ones(shape, dtype=bool)
            far &= status == 0
            if far.any():
                self._newton(Sx, Sy, Sz, dx, dy, dz, hv, u, far, status)
            else:
                filled = sin2_out is not None and h_max <= _ONE_STEP_H_M
        if u.size and not u.min() > 0:
            status[(status == 0) & ~(u > 0)] = Status.BEHIND_SENSOR
            u[status != 0] = np.nan
        if out is None:
            out = np.empty((3,) + shape)
        for Sk, dk, ok in ((Sx, dx, out[0]), (Sy, dy, out[1]), (Sz, dz, out[2])):
            np.multiply(dk, u, out=t)
            np.add(Sk, t, out=ok)
        if sin2_out is not None:
            return out, status, filled
        return out, status

    def _height_step_near(self, u, p, q, d, h, ia, ib, qa, qb, w, h_max, sin2_out=None):
        """Move ``u`` (in place) from the raised ellipsoid onto the surface at height h
        (:meth:`intersect`: one Newton step ``-delta / (n . d)`` with its second-order
        term); True where that term is too large to trust (grazing rays).  ``p``,
        ``q``: the scaled ray; ``w``: 9 scratch arrays.

        On the raised ellipsoid the scaled point ``w`` is a unit vector, so ``|g|^2 =
        ia^2 + w_z^2 (ib^2 - ia^2)`` and ``g . d = w . q = qb + u qa`` (``qa``, ``qb``:
        the quadratic's coefficients) need only ``w_z``; the second-order term is left
        out when its bound ``|d|^3 delta^2 / (2 (b - |h|) |n.d|^3)`` (with ``|delta| <=
        1.4e-6 |h|``) is below 1e-11 m for every point.  ``sin2_out``, if given,
        receives ``sin^2`` of the latitude of the raised ellipsoid's normal."""
        a, b, e2 = self.semi_major_axis_m, self.semi_minor_axis_m, self.e2
        pz, qz, (dx, dy, dz) = p[2], q[2], d
        wz, gd, s2, c2, g2, P, T, Q, t = w
        np.multiply(qz, u, out=wz)
        wz += pz
        np.multiply(qa, u, out=gd)
        gd += qb  # g . d
        _raised_normal_sin2(wz, ia, ib, s2, g2, t, c2)  # sin^2(phi), |g|^2
        if sin2_out is not None:
            np.copyto(sin2_out, s2)
        np.subtract(1.0, s2, out=c2)  # cos^2(phi)
        np.sqrt(g2, out=g2)
        nd = np.divide(gd, g2, out=gd)  # n . d
        np.multiply(s2, -e2, out=P)
        P += 1.0
        np.sqrt(P, out=P)
        P *= a  # P = a sqrt(1 - e^2 s^2)
        np.multiply(s2, b - a, out=Q)
        Q += a  # a c^2 + b s^2
        # T = sqrt(P^2 + 2 h Q + h^2) = P + h Q / P + h^2 (P^2 - Q^2) / (2 P^3) + ...,
        # and (P^2 - Q^2) / (2 P^3) < 2.3e-13 / m: dropped, T is off by < 4e-5 m at
        # 12.5 km, the denominator below by < 3e-12 (relative), delta by < 1e-13 m
        np.divide(Q, P, out=T)
        T *= h
        T += h
        T += P
        T += P  # T + P + h
        Q += P  # Q + P
        Q *= T  # the denominator
        delta = np.multiply(c2, s2, out=c2)
        k = -2.0 * (a - b) ** 2
        delta *= k * h if np.ndim(h) == 0 else np.multiply(h, k, out=T)
        delta /= Q
        step = np.divide(delta, nd, out=delta)
        np.negative(step, out=step)  # Newton: -delta / (n.d)
        nd_lo, nd_hi = (float(nd.min()), float(nd.max())) if nd.size else (1.0, 1.0)
        nd_min = -nd_hi if nd_hi < 0 else (nd_lo if nd_lo > 0 else 0.0)
        # |d|^2 <= qa (a + |h|)^2 (q is d scaled by 1 / (a + h) and 1 / (b + h))
        d2_max = float(qa.max()) * (a + h_max) ** 2 if qa.size else 0.0
        bound = np.inf  # (grazing rays, NaN: the per-point term)
        if nd_min > 0 and h_max < b:
            bound = d2_max**1.5 * (1.4e-6 * h_max) ** 2 / (2.0 * (b - h_max) * nd_min**3)
        if bound <= 1e-11:
            u += step
            return np.zeros(u.shape, dtype=bool)
        d2 = T
        np.multiply(dx, dx, out=d2)
        d2 += np.multiply(dy, dy, out=t)
        d2 += np.multiply(dz, dz, out=t)
        curv = np.multiply(nd, nd, out=s2)
        np.subtract(d2, curv, out=curv)
        P += h
        curv /= P  # h'' along the ray
        curv /= nd
        curv *= step
        curv *= step
        curv *= 0.5  # h'' step^2 / (2 h')
        step -= curv
        u += step
        np.abs(curv, out=curv)
        np.sqrt(d2, out=d2)
        curv *= d2
        return ~(curv <= _SECOND_ORDER_MAX_M)

    def _newton(self, Sx, Sy, Sz, dx, dy, dz, h, u, sel, status):
        """Newton refinement of ``u`` (in place) where ``sel``: exact normal and height
        at every step, until the next step's error bound is below 1e-10 m."""
        a, e2 = self.semi_major_axis_m, self.e2
        idx = np.flatnonzero(sel)
        Si = np.stack([Sx.ravel()[idx], Sy.ravel()[idx], Sz.ravel()[idx]])
        di = np.stack([dx.ravel()[idx], dy.ravel()[idx], dz.ravel()[idx]])
        hi = np.broadcast_to(np.asarray(h, dtype=float), sel.shape).ravel()[idx]
        uf = u.reshape(-1)
        ui = uf[idx]
        dn = np.sqrt((di * di).sum(axis=0))
        conv = np.zeros(idx.size, dtype=bool)
        act = np.arange(idx.size)
        for _ in range(_NEWTON_MAX_ITER):
            Sa, da, ha, ua, dna = Si[:, act], di[:, act], hi[act], ui[act], dn[act]
            Xa = Sa + ua * da
            lon, lat, hg = geodetic_from_cartesian(Xa, a, e2, 2)
            cl = np.cos(lat)
            nd = cl * np.cos(lon) * da[0] + cl * np.sin(lon) * da[1] + np.sin(lat) * da[2]
            with np.errstate(divide="ignore", invalid="ignore"):
                step = (hg - ha) / nd
            ua = ua - step
            # Newton's error after this step is at most h''/(2 h') step^2, and along a
            # ray h'' <= |d|^2 / R_min while h' = n.d
            moved = np.abs(step) * dna
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = moved * moved * dna / (2.0 * self._r_min * np.abs(nd))
            done = (moved < _NEWTON_TOL_M) | (bound < _NEWTON_TOL_M)
            ui[act] = ua
            conv[act[done]] = True
            act = act[~done & np.isfinite(step)]
            if act.size == 0:
                break
        uf[idx] = ui
        st = status.reshape(-1)
        st[idx[~conv]] = Status.NOT_CONVERGED

    def surface_lonlat_deg(self, X, h, *, out=None, work=None):
        """Longitude and latitude (degrees) of points known to lie at height ``h``.

        ``h == 0``: ``tan(lat) = Z / ((1 - e^2) U)`` (closed form).  ``|h| <= 120 km``:
        the latitude of the normal of the raised ellipsoid ``(a + h, b + h)`` through the
        point (within ``4.4e-13 |h| / m`` rad of the geodetic one) and one step of the
        exact relation ``tan(lat) = Z (N + h) / (U (N (1 - e^2) + h))``, whose only
        unknown ``N(lat)`` varies slowly: the step contracts the error by
        ``~e^4 h sin^2 cos^2 / N`` (< 2e-7), leaving < 1e-14 rad.  Higher: the general
        conversion.  Longitude ``sign(Y) (90° - arctan(X / |Y|))``: one arctan, no
        arctan2 (which costs two).
        """
        X0, X1, X2 = (np.asarray(X[k], dtype=float) for k in range(3))
        shape = np.broadcast(X0, X1, X2).shape
        if out is None:
            out = (np.empty(shape), np.empty(shape))
        lon, lat = out
        p, t, s2, num = _scratch(4, shape)
        np.multiply(X0, X0, out=p)
        p += np.multiply(X1, X1, out=t)
        np.sqrt(p, out=p)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._lon_deg(X0, X1, p, lon, t)
            hh = np.asarray(h, dtype=float)
            h_max = float(np.abs(hh).max()) if hh.size else 0.0
            if h_max == 0.0:
                np.multiply(X2, 1.0 / (1.0 - self.e2), out=num)
            elif h_max <= _ONE_FIXED_POINT_H_M:
                a, b, e2 = self.semi_major_axis_m, self.semi_minor_axis_m, self.e2
                if hh.ndim == 0:
                    r2: Any = ((hh + a) / (hh + b)) ** 2
                else:
                    r2 = np.add(hh, a, out=s2)
                    r2 /= np.add(hh, b, out=t)
                    r2 *= r2
                t0 = np.multiply(X2, r2, out=t)  # tan(phi0) U
                t0 *= t0
                np.multiply(p, p, out=s2)
                s2 += t0
                np.divide(t0, s2, out=s2)  # sin^2(phi0)
                s2 *= -e2
                s2 += 1.0
                N = np.sqrt(s2, out=s2)
                np.divide(a, N, out=N)
                np.add(N, hh, out=num)
                num *= X2
                N *= 1.0 - e2
                N += hh
                p *= N
            else:
                num[...] = geodetic_from_cartesian(
                    (X0, X1, X2), a=self.semi_major_axis_m, e2=self.e2
                )[1]
                p = None
            if p is not None:
                np.divide(num, p, out=num)
                np.arctan(num, out=num)
            np.multiply(num, _DEG, out=lat)
        return out

    def surface_lonlat_deg_near(
        self, X, h, lon0_deg, lat0_deg, *, out, work, h_absmax=None, sin2=None
    ):
        """:meth:`surface_lonlat_deg` of 1-D points near (``lon0_deg``, ``lat0_deg``):
        the same relations, the two arctangents replaced by short series of the angles
        from the reference (:mod:`pbsensor.geodesy._near`): ``(x, y)`` turned by
        ``-lon0`` gives the longitude offset, ``(U', Z')`` (the denominator and numerator
        of ``tan(lat)`` in :meth:`surface_lonlat_deg`) turned by ``-lat0`` the latitude
        offset.  The same values to ~1e-14 degree; a longitude offset beyond the
        series (~2.9 degrees) by arctan, a latitude offset beyond it by arctan2 of the
        turned pair; the direct formula for NaN, ``|h| > 120 km`` or a longitude that
        may wrap past 180 degrees.  ``work``: four arrays
        like ``X[0]``; ``h_absmax``: ``max |h|`` if known; ``sin2``: the ``sin^2`` of
        the raised ellipsoid's normal at the points, if known (``intersect``'s
        ``sin2_out``)."""
        lon, lat = out
        a, b, rho, u = work
        hh = np.asarray(h, dtype=float)
        if h_absmax is not None:
            h_max = float(h_absmax)
        else:
            h_max = float(np.abs(hh).max()) if hh.size else 0.0
        if not (
            abs(lon0_deg) < 180.0 - 2.0 * math.degrees(MAX_OFFSET_RAD)
            and h_max <= _ONE_FIXED_POINT_H_M
        ):
            return self.surface_lonlat_deg(X, h, out=out)
        x, y, z = X
        # x, y turned by -lon0: the point is near the +x axis
        if not turn_to_meridian(x, y, lon0_deg, a, b, rho, u):
            return self.surface_lonlat_deg(X, h, out=out)
        b /= a
        tmax = small_bound(b)
        if tmax is not None:
            atan_small(b, lon, u, tmax)
        else:  # a wide scene (along > 0: the offset is arctan(b) itself), unless the
            # longitude may wrap past 180 degrees (or NaN)
            wide = small_bound(b, 1e300)
            if wide is None or abs(lon0_deg) + math.degrees(math.atan(wide)) >= 180.0:
                return self.surface_lonlat_deg(X, h, out=out)
            np.arctan(b, out=lon)
        lon *= _DEG
        lon += lon0_deg
        A, B, e2 = self.semi_major_axis_m, self.semi_minor_axis_m, self.e2
        # tan(lat) = num / den (surface_lonlat_deg): num in a, den in b
        if h_max == 0.0:
            np.multiply(z, 1.0 / (1.0 - e2), out=a)
            np.copyto(b, rho)
        else:
            if sin2 is not None:
                np.multiply(sin2, -e2, out=b)  # -e^2 sin^2(phi0)
            else:
                if hh.ndim == 0:
                    np.multiply(z, ((float(hh) + A) / (float(hh) + B)) ** 2, out=a)
                else:
                    np.add(hh, A, out=a)
                    np.add(hh, B, out=u)
                    a /= u
                    a *= a
                    a *= z  # tan(phi0) U
                a *= a
                np.multiply(rho, rho, out=b)
                b += a
                np.divide(a, b, out=b)  # sin^2(phi0)
                b *= -e2
            b += 1.0
            np.sqrt(b, out=b)
            np.divide(A, b, out=b)  # N
            np.add(b, hh, out=a)
            a *= z  # num = Z (N + h)
            b *= 1.0 - e2
            b += hh
            b *= rho  # den = U (N (1 - e^2) + h)
        p0 = math.radians(lat0_deg)
        c1, s1 = math.cos(p0), math.sin(p0)
        np.multiply(b, c1, out=u)  # (den, num) turned by -lat0
        np.multiply(a, s1, out=rho)
        u += rho
        np.multiply(a, c1, out=lat)
        np.multiply(b, s1, out=rho)
        lat -= rho
        ok = u.size == 0 or u.min() > 0
        tmax = None
        if ok:
            np.divide(lat, u, out=a)
            tmax = small_bound(a)
            ok = tmax is not None
        if ok:
            atan_small(a, lat, u, tmax)
            lat *= _DEG
            lat += lat0_deg
        else:  # far or NaN: the angle of the turned (den, num) itself
            np.arctan2(lat, u, out=lat)
            lat *= _DEG
            lat += lat0_deg
        return lon, lat

    def to_cartesian_near(
        self, lon_deg, lat_deg, h, lon0_deg, lat0_deg, *, out, work, normal_out=None
    ):
        """:meth:`to_cartesian` of 1-D points near (``lon0_deg``, ``lat0_deg``): the sines
        and cosines of the offsets from the reference by short series
        (:mod:`pbsensor.geodesy._near`), turned by the reference's; the same values to
        ~1e-9 m.  An offset beyond the series (~2.9 degrees, or NaN) takes sin and cos
        of itself, both of them the direct formula.  ``work``: seven arrays like
        ``lon_deg``; ``normal_out`` as in :meth:`to_cartesian`."""
        angles = near_angles(lon_deg, lat_deg, lon0_deg, lat0_deg, work)
        if angles is None:
            return self.to_cartesian(lon_deg, lat_deg, h, out=out, normal_out=normal_out)
        sx, cx, cos_lat, sin_lat = angles
        u = work[6]
        cos_lon, sin_lon = work[5], work[4]  # cy, sy: free after the angles
        add_angle(cx, sx, math.radians(lon0_deg), cos_lon, sin_lon, u)
        a, e2 = self.semi_major_axis_m, self.e2
        N = u
        np.multiply(sin_lat, sin_lat, out=N)
        N *= -e2
        N += 1.0
        np.sqrt(N, out=N)
        np.divide(a, N, out=N)
        np.multiply(N, 1.0 - e2, out=out[2])
        out[2] += h
        out[2] *= sin_lat  # Z = (N (1 - e^2) + h) sin(lat)
        N += h
        if normal_out is not None:
            n0, n1, n2 = normal_out
            np.multiply(cos_lon, cos_lat, out=n0)
            np.multiply(sin_lon, cos_lat, out=n1)
            np.copyto(n2, sin_lat)
        cos_lat *= N  # (N + h) cos(lat)
        np.multiply(cos_lon, cos_lat, out=out[0])
        np.multiply(sin_lon, cos_lat, out=out[1])
        return out

    @staticmethod
    def _lon_deg(x, y, p, lon, t):
        """``arctan2(y, x)`` in degrees into ``lon`` as ``sign(y) (90 - arctan(x / |y|))``
        (absolute error ~1 ulp of 90°; ``y = ±0`` gives ±180 or 0 as arctan2).  ``t``:
        scratch."""
        np.abs(y, out=t)
        np.divide(x, t, out=t)
        np.arctan(t, out=t)
        np.multiply(t, -_DEG, out=lon)
        lon += 90.0
        np.copysign(lon, y, out=lon)
        if not p.min() > 0:  # on the axis: longitude 0 (as arctan2)
            lon[p == 0] = 0.0

    def to_geodetic(self, X):
        """Cartesian (3, ...) -> (lon_deg, lat_deg, h) (exact, see the module notes)."""
        lon, lat, h = geodetic_from_cartesian(X, self.semi_major_axis_m, self.e2)
        return np.degrees(lon), np.degrees(lat), h

    def to_geodetic_pyproj(self, X):
        """Cartesian (3, ...) -> (lon_deg, lat_deg, h) through pyproj (one call)."""
        X = np.asarray(X, dtype=float)
        fwd, _ = _pyproj_transformers(self.semi_major_axis_m, self.inverse_flattening)
        lon, lat, h = fwd.transform(X[0], X[1], X[2])
        return np.asarray(lon, float), np.asarray(lat, float), np.asarray(h, float)

    def to_cartesian(self, lon_deg, lat_deg, h, *, out=None, work=None, normal_out=None):
        """(lon_deg, lat_deg, h) -> Cartesian array of shape (3, ...) (closed form).

        ``out`` (three arrays) is an optional destination; ``work`` is ignored;
        ``normal_out`` (three arrays), if given, receives the unit geodetic normal
        (what :meth:`up` would return at X, without its inverse conversion).  The
        cosines are sines of the complements, ``cos(x) = sin(90° - |x|)`` (in degrees,
        where ``90 - |x|`` is exact near the poles): four sines, no cosine (numpy's cosine
        costs 1.6 sines), and ``cos(lat)`` keeps its full relative precision at the pole.
        """
        lon = np.asarray(lon_deg, dtype=float)
        lat = np.asarray(lat_deg, dtype=float)
        h = np.asarray(h, dtype=float)
        a, e2 = self.semi_major_axis_m, self.e2
        shape = np.broadcast(lon, lat, h).shape
        X = np.empty((3,) + shape) if out is None else out
        Xs = [X[k, ...] for k in range(3)] if out is None else list(out)
        s, cl, N, t = _scratch(4, shape)

        def sin_deg(x, o, complement=False):  # sin(x) or sin(90 - |x|) = cos(x), degrees
            if complement:
                np.abs(x, out=o)
                np.subtract(90.0, o, out=o)
                o *= _RAD
            else:
                np.multiply(x, _RAD, out=o)
            return np.sin(o, out=o)

        sin_deg(lat, s)
        sin_deg(lat, cl, True)
        np.multiply(s, s, out=N)
        N *= -e2
        N += 1.0
        np.sqrt(N, out=N)
        np.divide(a, N, out=N)
        np.add(N, h, out=t)
        if normal_out is None:
            cl *= t  # (N + h) cos(lat)
            np.multiply(cl, sin_deg(lon, t, True), out=Xs[0])
            np.multiply(cl, sin_deg(lon, t), out=Xs[1])
        else:
            n0, n1, n2 = normal_out
            sin_deg(lon, n0, True)
            sin_deg(lon, n1)
            t *= cl  # (N + h) cos(lat); X exactly as without normal_out
            np.multiply(t, n0, out=Xs[0])
            np.multiply(t, n1, out=Xs[1])
            n0 *= cl
            n1 *= cl
            np.copyto(n2, s)
        N *= 1.0 - e2
        N += h
        np.multiply(N, s, out=Xs[2])
        return X

    def up(self, X):
        """Unit geodetic normal (outward, ellipsoidal) at the points X (3, ...)."""
        X = np.asarray(X, dtype=float)
        x, y, z = X[0], X[1], X[2]
        a, e2 = self.semi_major_axis_m, self.e2
        b = a * np.sqrt(1.0 - e2)
        ep2 = e2 / (1.0 - e2)
        shape = x.shape
        p, t, su, cu, num, den = _scratch(6, shape)
        # Bowring's latitude without trigonometry (see _bowring_sin_cos)
        np.multiply(x, x, out=p)
        p += np.multiply(y, y, out=t)
        np.sqrt(p, out=p)
        np.multiply(z, a, out=su)
        np.multiply(p, b, out=cu)
        np.multiply(su, su, out=t)
        t += np.multiply(cu, cu, out=num)
        np.sqrt(t, out=t)
        su /= t
        cu /= t
        np.multiply(su, su, out=num)
        num *= su
        num *= ep2 * b
        num += z
        np.multiply(cu, cu, out=den)
        den *= cu
        den *= -e2 * a
        den += p
        r = np.multiply(num, num, out=t)
        r += np.multiply(den, den, out=su)
        np.sqrt(r, out=r)
        sl = np.divide(num, r, out=num)
        cl = np.divide(den, r, out=den)
        hg = np.multiply(p, cl, out=su)  # the height: Bowring is exact to |h| <= 10 km
        hg += np.multiply(z, sl, out=cu)
        np.multiply(sl, sl, out=cu)
        cu *= -e2
        cu += 1.0
        np.sqrt(cu, out=cu)
        cu *= a
        hg -= cu
        if np.all(np.abs(hg) <= _FAST_H_M):
            n = np.empty((3,) + shape)
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(cl, p, out=cl)  # cos(lat) / p; 0 on the axis
            if not p.min() > 0:
                cl[p == 0] = 0.0
            np.multiply(cl, x, out=n[0, ...])
            np.multiply(cl, y, out=n[1, ...])
            n[2, ...] = sl
            return n
        lon, lat, _ = geodetic_from_cartesian(X, self.semi_major_axis_m, self.e2)
        cl = np.cos(lat)
        return np.stack([cl * np.cos(lon), cl * np.sin(lon), np.sin(lat)])

    def enu_basis(self, lon_deg, lat_deg):
        """East, North, Up unit vectors (each (3, ...)) at geodetic positions."""
        return enu_basis(lon_deg, lat_deg)

    def distance_m(self, lon1_deg, lat1_deg, lon2_deg, lat2_deg, h=0.0):
        """Geodesic distance (pyproj.Geod) scaled to height ``h`` by the chord ratio."""
        # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
        from pyproj import Geod

        g = Geod(a=self.semi_major_axis_m, f=self.flattening)
        l1, p1, l2, p2, hh = np.broadcast_arrays(
            *(np.asarray(v, dtype=float) for v in (lon1_deg, lat1_deg, lon2_deg, lat2_deg, h))
        )
        _, _, s0 = g.inv(l1, p1, l2, p2)
        s0 = np.asarray(s0, dtype=float)
        if np.all(hh == 0):
            return s0
        c0 = np.linalg.norm(self.to_cartesian(l1, p1, 0.0) - self.to_cartesian(l2, p2, 0.0), axis=0)
        ch = np.linalg.norm(self.to_cartesian(l1, p1, hh) - self.to_cartesian(l2, p2, hh), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(c0 > 0, ch / c0, 1.0)
        return s0 * ratio

    def to_dict(self) -> dict:
        return {
            "model": "wgs84",
            "semi_major_axis_m": self.semi_major_axis_m,
            "inverse_flattening": self.inverse_flattening,
            "mu": self.mu,
            "omega_rad_s": self.omega_rad_s,
            "j2": self.j2,
        }
