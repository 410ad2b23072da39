"""Earth models.

An Earth model gives the shape of the surface at a height ``h`` (intersection with a
ray, Cartesian <-> geographic conversion) and the constants the orbit needs (``mu``,
the rotation rate).  Internal arrays are *component-first*: a point set is an array of
shape ``(3, ...)`` whose rows are X, Y, Z in the Earth-centred rotational (Earth-fixed)
frame, in metres.

A new Earth model is a new class with the same methods (see :class:`SphericalEarth`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SphericalEarth", "Status"]


class Status:
    """Per-point status codes returned by ``localize``/``project`` (``return_status=True``).

    ``OK`` = 0; every other value names why the point has NaN coordinates.
    """

    OK = 0
    MISSED_EARTH = 1  #: the ray does not meet the surface at that height
    BEHIND_SENSOR = 2  #: the point (or the surface) lies behind the camera
    OCCLUDED = 3  #: the point is hidden by the Earth (far side of the globe)
    NOT_CONVERGED = 4  #: the iterative projection did not reach the tolerance
    INVALID_INPUT = 5  #: NaN or infinite input coordinate

    NAMES = {
        0: "ok",
        1: "ray misses the Earth",
        2: "behind the sensor",
        3: "hidden by the Earth",
        4: "did not converge",
        5: "invalid input (NaN or inf)",
    }

    @classmethod
    def describe(cls, code) -> str:
        """Human-readable reason for a status code."""
        return cls.NAMES.get(int(code), f"unknown status {int(code)}")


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
    def intersect(self, S, d, h):
        """First intersection of the rays ``S + r d`` (r > 0) with the sphere R_E + h.

        Parameters
        ----------
        S, d : ndarray, shape (3, n)
            Ray origins and directions (Earth-fixed, metres; ``d`` need not be unit).
        h : ndarray, shape (n,) or scalar
            Height above the sphere.

        Returns
        -------
        X : ndarray, shape (3, n)
            Intersection points (NaN where there is none).
        status : ndarray of int8, shape (n,)
            ``Status.OK``, ``MISSED_EARTH`` or ``BEHIND_SENSOR``.
        """
        rh = self.radius_m + h
        b = S[0] * d[0] + S[1] * d[1] + S[2] * d[2]
        a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        c = S[0] * S[0] + S[1] * S[1] + S[2] * S[2] - rh * rh
        disc = b * b - a * c
        with np.errstate(invalid="ignore"):
            r = (-b - np.sqrt(disc)) / a
        status = np.zeros(np.shape(r), dtype=np.int8)
        status[~(disc >= 0)] = Status.MISSED_EARTH
        status[(disc >= 0) & ~(r > 0)] = Status.BEHIND_SENSOR
        bad = status != 0
        if bad.any():
            r = np.where(bad, np.nan, r)
        X = np.empty_like(S)
        np.multiply(d, r, out=X)
        X += S
        return X, status

    def surface_lonlat_deg(self, X, h):
        """Longitude and latitude (degrees) of points known to lie at height ``h``."""
        lon = np.degrees(np.arctan2(X[1], X[0]))
        with np.errstate(invalid="ignore"):
            lat = np.degrees(np.arcsin(np.clip(X[2] / (self.radius_m + h), -1.0, 1.0)))
        return lon, lat

    def to_geodetic(self, X):
        """Cartesian (3, ...) -> (lon_deg, lat_deg, h)."""
        X = np.asarray(X, dtype=float)
        rho = np.hypot(X[0], X[1])
        lon = np.degrees(np.arctan2(X[1], X[0]))
        lat = np.degrees(np.arctan2(X[2], rho))
        h = np.sqrt(rho * rho + X[2] * X[2]) - self.radius_m
        return lon, lat, h

    def to_cartesian(self, lon_deg, lat_deg, h):
        """(lon_deg, lat_deg, h) -> Cartesian array of shape (3, ...)."""
        lon = np.radians(lon_deg)
        lat = np.radians(lat_deg)
        rh = self.radius_m + np.asarray(h, dtype=float)
        cl = np.cos(lat) * rh
        shape = np.broadcast(lon, lat, rh).shape
        X = np.empty((3,) + shape)
        X[0] = cl * np.cos(lon)
        X[1] = cl * np.sin(lon)
        X[2] = np.sin(lat) * rh
        return X

    def up(self, X):
        """Unit outward surface normal at the points X (3, ...)."""
        X = np.asarray(X, dtype=float)
        return X / np.sqrt((X * X).sum(axis=0))

    def enu_basis(self, lon_deg, lat_deg):
        """East, North, Up unit vectors (each (3, ...)) at geographic positions."""
        lon = np.radians(lon_deg)
        lat = np.radians(lat_deg)
        sl, cl = np.sin(lon), np.cos(lon)
        sp, cp = np.sin(lat), np.cos(lat)
        z = np.zeros_like(sl * sp)
        east = np.stack([-sl + z, cl + z, z])
        north = np.stack([-sp * cl, -sp * sl, cp + z])
        up = np.stack([cp * cl, cp * sl, sp + z])
        return east, north, up

    def distance_m(self, lon1_deg, lat1_deg, lon2_deg, lat2_deg, h=0.0):
        """Great-circle (geodesic on the sphere R_E + h) distance in metres."""
        l1, p1 = np.radians(lon1_deg), np.radians(lat1_deg)
        l2, p2 = np.radians(lon2_deg), np.radians(lat2_deg)
        s = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin((l2 - l1) / 2) ** 2
        return 2.0 * (self.radius_m + h) * np.arcsin(np.sqrt(np.clip(s, 0.0, 1.0)))

    def to_dict(self) -> dict:
        return {"model": "sphere", "radius_m": self.radius_m, "mu": self.mu,
                "sidereal_day_s": self.sidereal_day_s, "j2": self.j2}
