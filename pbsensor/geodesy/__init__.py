"""Geodesy: Earth models, rotations and longitude arithmetic.

* :class:`SphericalEarth` (``sphere``) and :class:`WGS84Earth` (``wgs84``) — the
  :class:`pbsensor.sensor.protocols.EarthModel` protocol: ray intersection at a height,
  Cartesian <-> geographic, local East-North-Up bases, ``mu`` and the rotation rate;
* elementary rotations and the paper's R(φ, ψ, ω) (``rotations``);
* :func:`wrap_lon_deg` (``lon``), the one longitude-wrapping rule of the package, and
  ``lon.lon_offset_deg_into``, its in-place form for offsets from a centre.

Layer: imports the base modules (:mod:`pbsensor.errors`, :mod:`pbsensor.enums`) only.
"""

from .lon import wrap_lon_deg
from .rotations import roll_pitch_yaw_matrix, rot_x, rot_y, rot_z
from .sphere import SphericalEarth, enu_basis
from .wgs84 import WGS84Earth, geodetic_from_cartesian

__all__ = [
    "SphericalEarth",
    "WGS84Earth",
    "enu_basis",
    "geodetic_from_cartesian",
    "roll_pitch_yaw_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "wrap_lon_deg",
]
