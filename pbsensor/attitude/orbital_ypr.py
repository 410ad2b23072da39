"""SPOT 1–5 attitude: yaw, pitch, roll of the look frame in the orbital frame.

The orbital frame comes from the platform's Earth-fixed position P and velocity V
(SPOT Geometry Handbook, eq. 7): ``Z2 = P / |P|``, ``X2 = (V x Z2) / |V x Z2|``,
``Y2 = Z2 x X2``; the look frame is turned in it by (eq. 11)::

    M(yaw, pitch, roll) = [[ cr cy,             -cr sy,             -sr   ],
                           [ cp sy + sp sr cy,   cp cy - sp sr sy,   sp cr],
                           [-sp sy + cp sr cy,  -sp cy - cp sr sy,   cp cr]]

(``c``/``s`` = cos/sin of yaw ``y``, pitch ``p``, roll ``r``).  ``matrix(t) = [X2 Y2 Z2]
M(t)`` maps look-frame vectors to ECEF.  The angles are interpolated linearly between
samples; outside the samples the matrix is NaN.  The platform is used through its
``position_velocity(t, earth)`` method only (this layer does not import the platforms).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Tuple

import numpy as np

__all__ = ["OrbitalYawPitchRoll", "ypr_matrix", "spot_orbital_frame", "orbital_ypr_from_dict"]


def ypr_matrix(yaw, pitch, roll):
    """``M(yaw, pitch, roll)`` of the module notes, ``shape + (3, 3)``."""
    y, p, r = (np.asarray(a, dtype=float) for a in (yaw, pitch, roll))
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    M = np.empty(np.broadcast(y, p, r).shape + (3, 3))
    M[..., 0, 0] = cr * cy
    M[..., 0, 1] = -cr * sy
    M[..., 0, 2] = -sr
    M[..., 1, 0] = cp * sy + sp * sr * cy
    M[..., 1, 1] = cp * cy - sp * sr * sy
    M[..., 1, 2] = sp * cr
    M[..., 2, 0] = -sp * sy + cp * sr * cy
    M[..., 2, 1] = -sp * cy - cp * sr * sy
    M[..., 2, 2] = cp * cr
    return M


def spot_orbital_frame(P, V):
    """``[X2 Y2 Z2]`` (columns, ``shape + (3, 3)``) from positions/velocities ``(..., 3)``."""
    P = np.asarray(P, dtype=float)
    V = np.asarray(V, dtype=float)
    Z2 = P / np.linalg.norm(P, axis=-1, keepdims=True)
    X2 = np.cross(V, Z2)
    X2 /= np.linalg.norm(X2, axis=-1, keepdims=True)
    Y2 = np.cross(Z2, X2)
    return np.stack([X2, Y2, Z2], axis=-1)


@dataclass(frozen=True)
class OrbitalYawPitchRoll:
    """Yaw/pitch/roll samples (rad) of the SPOT look frame in the orbital frame.

    Parameters
    ----------
    times_s : sequence of float
        Strictly increasing sample times (s).
    yaw_rad, pitch_rad, roll_rad : sequence of float
        Angles at those times.
    platform : object with ``position_velocity(t, earth)``
        The ephemeris the orbital frame is built from.
    """

    times_s: Tuple[float, ...]
    yaw_rad: Tuple[float, ...]
    pitch_rad: Tuple[float, ...]
    roll_rad: Tuple[float, ...]
    platform: Any = field(compare=True)
    _arr: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        t = np.asarray(self.times_s, dtype=float).ravel()
        ang = [
            np.asarray(a, dtype=float).ravel()
            for a in (self.yaw_rad, self.pitch_rad, self.roll_rad)
        ]
        if t.size < 2:
            raise ValueError("OrbitalYawPitchRoll needs at least two samples")
        for name, a in zip(("yaw_rad", "pitch_rad", "roll_rad"), ang):
            if a.shape != t.shape:
                raise ValueError(f"OrbitalYawPitchRoll.{name}: {a.size} values for {t.size} times")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"OrbitalYawPitchRoll.{name} must be finite")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("OrbitalYawPitchRoll: times must be finite and strictly increasing")
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))
        for name, a in zip(("yaw_rad", "pitch_rad", "roll_rad"), ang):
            object.__setattr__(self, name, tuple(float(x) for x in a))
        object.__setattr__(self, "_arr", (t, *ang))

    @property
    def time_range_s(self) -> Tuple[float, float]:
        return self.times_s[0], self.times_s[-1]

    @property
    def breakpoints_s(self):
        return self.times_s

    def angles(self, t):
        """Linearly interpolated (yaw, pitch, roll) at ``t`` (NaN outside the samples)."""
        T, y, p, r = self._arr
        t = np.asarray(t, dtype=float)
        out = []
        for a in (y, p, r):
            v = np.interp(t, T, a)
            v = np.where((t >= T[0]) & (t <= T[-1]), v, np.nan)
            out.append(v)
        return tuple(out)

    def matrix(self, t, earth=None):
        """Look frame -> ECEF rotations ``t.shape + (3, 3)``."""
        t = np.asarray(t, dtype=float)
        P, V = self.platform.position_velocity(t, earth)
        return spot_orbital_frame(P, V) @ ypr_matrix(*self.angles(t))

    def to_dict(self) -> dict:
        """The angles only: the platform is the model's (``orbital_ypr_from_dict``)."""
        return {
            "model": "orbital_ypr",
            "times_s": list(self.times_s),
            "yaw_rad": list(self.yaw_rad),
            "pitch_rad": list(self.pitch_rad),
            "roll_rad": list(self.roll_rad),
        }


def orbital_ypr_from_dict(d: dict, platform: Any) -> OrbitalYawPitchRoll:
    """The attitude of ``to_dict()``, on the given platform."""
    if d.get("model") != "orbital_ypr":
        raise ValueError(f"not an orbital_ypr attitude: {d.get('model')!r}")
    return OrbitalYawPitchRoll(
        tuple(d["times_s"]),
        tuple(d["yaw_rad"]),
        tuple(d["pitch_rad"]),
        tuple(d["roll_rad"]),
        platform,
    )
