"""Earth models.

An Earth model gives the shape of the surface at a height ``h`` (intersection with a
ray, Cartesian <-> geographic conversion) and the constants the orbit needs (``mu``,
the rotation rate).  Internal arrays are *component-first*: a point set is an array of
shape ``(3, ...)`` whose rows are X, Y, Z in the Earth-centred rotational (Earth-fixed)
frame, in metres.

A new Earth model is a new class with the same methods (see :class:`SphericalEarth`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..enums import Status
from ._near import (
    MAX_OFFSET_RAD,
    add_angle,
    atan_small,
    near_angles,
    small_bound,
    turn_to_meridian,
)

__all__ = ["SphericalEarth", "enu_basis"]


def enu_basis(lon_deg, lat_deg):
    """East, North, Up unit vectors (each (3, ...)) at longitude/latitude (degrees;
    geocentric on a sphere, geodetic on an ellipsoid)."""
    lon = np.radians(lon_deg)
    lat = np.radians(lat_deg)
    sl, cl = np.sin(lon), np.cos(lon)
    sp, cp = np.sin(lat), np.cos(lat)
    z = np.zeros_like(sl * sp)
    east = np.stack([-sl + z, cl + z, z])
    north = np.stack([-sp * cl, -sp * sl, cp + z])
    up = np.stack([cp * cl, cp * sl, sp + z])
    return east, north, up


@dataclass(frozen=True)
class SphericalEarth:
    """A spherical, uniformly rotating Earth (IPOL paper, §2.3).

    Parameters
    ----------
    radius_m : float
        Radius R_E of the sphere (default 6378000 m, the paper's value).
    mu : float
        Standard gravitational parameter (default 3.986006e14 m^3/s^2).
    sidereal_day_s : float
        Rotation period relative to the fixed stars (default 86164.10 s).
    j2 : float
        Second zonal harmonic, only used to derive sun-synchronous inclinations
        (default 1.08263e-3).

    Examples
    --------
    >>> e = SphericalEarth()
    >>> X = e.to_cartesian(30.0, 45.0, 100.0)
    >>> [round(float(v), 6) for v in e.to_geodetic(X)]
    [30.0, 45.0, 100.0]
    """

    radius_m: float = 6378000.0
    mu: float = 3.986006e14
    sidereal_day_s: float = 86164.10
    j2: float = 1.08263e-3

    def __post_init__(self):
        for name in ("radius_m", "mu", "sidereal_day_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"SphericalEarth.{name} must be a positive number, got {v!r}")

    @property
    def rotation_rate(self) -> float:
        """Earth rotation rate (rad/s)."""
        return 2.0 * np.pi / self.sidereal_day_s

    @property
    def reference_radius_m(self) -> float:
        """Radius used to place circular orbits (R_E + altitude)."""
        return self.radius_m

    # -- geometry (component-first arrays) ---------------------------------
    def intersect(self, S, d, h, *, out=None, work=None):
        """First intersection of the rays ``S + r d`` (r > 0) with the sphere R_E + h.

        Parameters
        ----------
        S, d : array_like, shape (3, n)
            Ray origins and directions (Earth-fixed, metres; ``d`` need not be unit);
            any sequence of three 1-D arrays.
        h : ndarray, shape (n,) or scalar
            Height above the sphere.
        out : sequence of three arrays, optional
            Where to write X (may be ``S`` itself).
        work : sequence of at least five float arrays of length n, optional
            Scratch buffers (the hot path passes them to avoid allocations).

        Returns
        -------
        X : ndarray (3, n) or ``out``
            Intersection points (NaN where there is none).
        status : ndarray of int8, shape (n,)
            ``Status.OK``, ``MISSED_EARTH`` or ``BEHIND_SENSOR``.
        """
        n = np.shape(d[0])[0] if np.ndim(d[0]) else 1
        if work is None:
            work = np.empty((5, n))
        b, a, c, disc, tmp = work[0], work[1], work[2], work[3], work[4]
        np.multiply(S[0], d[0], out=b)
        np.multiply(d[0], d[0], out=a)
        np.multiply(S[0], S[0], out=c)
        for k in (1, 2):
            np.multiply(S[k], d[k], out=tmp)
            b += tmp
            np.multiply(d[k], d[k], out=tmp)
            a += tmp
            np.multiply(S[k], S[k], out=tmp)
            c += tmp
        np.add(h, self.radius_m, out=tmp)
        tmp *= tmp
        c -= tmp
        np.multiply(b, b, out=disc)
        c *= a
        disc -= c
        status = np.zeros(n, dtype=np.int8)
        if disc.size and not disc.min() >= 0:
            miss = ~(disc >= 0)
            status[miss] = Status.MISSED_EARTH
            disc[miss] = np.nan
        r = disc
        np.sqrt(disc, out=r)
        r += b
        r /= a
        np.negative(r, out=r)  # r = (-b - sqrt(b^2 - a c)) / a
        if r.size and not r.min() > 0:
            behind = (status == 0) & ~(r > 0)
            status[behind] = Status.BEHIND_SENSOR
            r[behind] = np.nan
        if out is None:
            out = np.empty((3, n))
        for k in range(3):
            np.multiply(d[k], r, out=tmp)
            np.add(S[k], tmp, out=out[k])
        return out, status

    def surface_lonlat_deg(self, X, h, *, out=None, work=None):
        """Longitude and latitude (degrees) of points known to lie at height ``h``."""
        if out is None:
            out = (np.empty(np.shape(X[0])), np.empty(np.shape(X[0])))
        lon, lat = out
        # latitude from arctan2(Z, rho), not arcsin(Z / (R + h)): arcsin loses half the
        # digits near the poles (0.1 m at the pole itself)
        tmp = np.empty(np.shape(X[0])) if work is None else work
        np.multiply(X[0], X[0], out=tmp)
        np.multiply(X[1], X[1], out=lat)
        tmp += lat
        np.sqrt(tmp, out=tmp)
        np.arctan2(X[2], tmp, out=lat)
        np.degrees(lat, out=lat)
        np.arctan2(X[1], X[0], out=lon)
        np.degrees(lon, out=lon)
        return lon, lat

    def surface_lonlat_deg_near(self, X, h, lon0_deg, lat0_deg, *, out, work):
        """:meth:`surface_lonlat_deg` of 1-D points near (``lon0_deg``, ``lat0_deg``):
        the angles from the reference by short series (:mod:`pbsensor.geodesy._near`)
        instead of two arctan2 per point; the same values to ~1e-15 deg, and the direct
        formula when a point is more than ~2.9 deg away (or NaN).  ``work``: four
        arrays like ``X[0]``."""
        lon, lat = out
        a, b, rho, u = work
        if not abs(lon0_deg) < 180.0 - 2.0 * math.degrees(MAX_OFFSET_RAD):
            return self.surface_lonlat_deg(X, h, out=out, work=rho)
        x, y, z = X
        # x, y turned by -lon0: the point is near the +x axis
        if not turn_to_meridian(x, y, lon0_deg, a, b, rho, u):
            return self.surface_lonlat_deg(X, h, out=out, work=rho)
        b /= a
        bound = small_bound(b)
        if bound is None:
            return self.surface_lonlat_deg(X, h, out=out, work=rho)
        atan_small(b, lon, u, bound)
        lon *= 180.0 / math.pi
        lon += lon0_deg
        p0 = math.radians(lat0_deg)
        c1, s1 = math.cos(p0), math.sin(p0)
        np.multiply(rho, c1, out=a)  # (rho, z) turned by -lat0 in the meridian plane
        np.multiply(z, s1, out=u)
        a += u
        np.multiply(z, c1, out=b)
        np.multiply(rho, s1, out=u)
        b -= u
        bound = None
        if a.size == 0 or a.min() > 0:
            b /= a
            bound = small_bound(b)
        if bound is not None:
            atan_small(b, lat, u, bound)
            lat *= 180.0 / math.pi
            lat += lat0_deg
        else:
            np.arctan2(z, rho, out=lat)
            np.degrees(lat, out=lat)
        return lon, lat

    def to_cartesian_near(self, lon_deg, lat_deg, h, lon0_deg, lat0_deg, *, out, work):
        """:meth:`to_cartesian` of 1-D points near (``lon0_deg``, ``lat0_deg``): sines
        and cosines of the offsets from the reference by short series, turned by the
        reference (the same values to ~1e-9 m); an offset beyond the series (~2.9 deg,
        or NaN) takes sin and cos of itself (:func:`near_angles`), both of them the
        direct formula.  ``work``: seven arrays like ``lon_deg``."""
        angles = near_angles(lon_deg, lat_deg, lon0_deg, lat0_deg, work)
        if angles is None:
            return self.to_cartesian(lon_deg, lat_deg, h, out=out, work=work[:3])
        sx, cx, cos_lat, sin_lat = angles
        u = work[6]
        np.add(h, self.radius_m, out=u)
        cos_lat *= u  # (R + h) cos(lat)
        np.multiply(sin_lat, u, out=out[2])  # Z
        add_angle(cx, sx, math.radians(lon0_deg), out[0], out[1], u)  # cos, sin(lon)
        out[0] *= cos_lat
        out[1] *= cos_lat
        return out

    def to_geodetic(self, X):
        """Cartesian (3, ...) -> (lon_deg, lat_deg, h)."""
        X = np.asarray(X, dtype=float)
        rho = np.hypot(X[0], X[1])
        lon = np.degrees(np.arctan2(X[1], X[0]))
        lat = np.degrees(np.arctan2(X[2], rho))
        h = np.sqrt(rho * rho + X[2] * X[2]) - self.radius_m
        return lon, lat, h

    def to_cartesian(self, lon_deg, lat_deg, h, *, out=None, work=None):
        """(lon_deg, lat_deg, h) -> Cartesian array of shape (3, ...).

        ``out`` (three arrays) and ``work`` (three scratch arrays) are optional buffers.
        """
        if out is None:
            lon = np.radians(lon_deg)
            lat = np.radians(lat_deg)
            rh = self.radius_m + np.asarray(h, dtype=float)
            cl = np.cos(lat) * rh
            return np.stack(
                np.broadcast_arrays(cl * np.cos(lon), cl * np.sin(lon), np.sin(lat) * rh)
            )
        if work is None:
            work = [np.empty(np.shape(out[0])) for _ in range(3)]
        lon, lat, rh = work
        np.radians(lon_deg, out=lon)
        np.radians(lat_deg, out=lat)
        np.add(h, self.radius_m, out=rh)
        np.cos(lat, out=out[2])
        out[2] *= rh  # (R + h) cos(lat)
        np.sin(lat, out=lat)
        lat *= rh  # Z
        np.cos(lon, out=out[0])
        out[0] *= out[2]
        np.sin(lon, out=out[1])
        out[1] *= out[2]
        out[2][...] = lat
        return out

    def up(self, X):
        """Unit outward surface normal at the points X (3, ...)."""
        X = np.asarray(X, dtype=float)
        return X / np.sqrt((X * X).sum(axis=0))

    def up_direction(self, X):
        """A vector along the outward normal at the points X, of any positive length
        (for sign tests): on a sphere, X itself (no copy)."""
        return X

    def enu_basis(self, lon_deg, lat_deg):
        """East, North, Up unit vectors (each (3, ...)) at geographic positions."""
        return enu_basis(lon_deg, lat_deg)

    def distance_m(self, lon1_deg, lat1_deg, lon2_deg, lat2_deg, h=0.0):
        """Great-circle (geodesic on the sphere R_E + h) distance in metres."""
        l1, p1 = np.radians(lon1_deg), np.radians(lat1_deg)
        l2, p2 = np.radians(lon2_deg), np.radians(lat2_deg)
        s = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin((l2 - l1) / 2) ** 2
        return 2.0 * (self.radius_m + h) * np.arcsin(np.sqrt(np.clip(s, 0.0, 1.0)))

    def to_dict(self) -> dict:
        return {
            "model": "sphere",
            "radius_m": self.radius_m,
            "mu": self.mu,
            "sidereal_day_s": self.sidereal_day_s,
            "j2": self.j2,
        }
