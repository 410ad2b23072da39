"""Attitude: how the camera is turned in the local orbital frame.

An *attitude* gives, for times ``t`` (seconds from row 0), the rotation from the camera
frame to the local orbital frame, ``matrix(t)`` (``t.shape + (3, 3)``), and a corrected
copy, ``corrected(roll=, pitch=, yaw=)`` — the
:class:`pbsensor.sensor.protocols.AttitudeModel` protocol.

* :class:`PolynomialAttitude` — roll/pitch/yaw polynomials, R = Rx Ry Rz (IPOL eq. 1)
  (``polynomial``);
* :class:`OrbitAttitude` — Rodrigues & Machado's and Popescu's Euler conventions with a
  boresight misalignment (``orbit_attitude``);
* :class:`QuaternionAttitude`, :class:`PolynomialQuaternionAttitude` — real products'
  body -> ECEF quaternions (``quaternion``), and :class:`OrbitalYawPitchRoll` — SPOT
  1–5 yaw/pitch/roll in the orbital frame (``orbital_ypr``); these map to ECEF
  directly and are used by :class:`pbsensor.sensor.ProductModel`;
* the IPOL guidance algorithm (Algorithms 5–9), which derives a polynomial attitude
  from a target view (``guidance``; the function is :func:`pbsensor.guidance`).

Layer: imports :mod:`pbsensor.geodesy` and the base modules only (never
:mod:`pbsensor.platforms`: an orbit is passed in, used through its protocol).
"""

from .orbit_attitude import OrbitAttitude
from .orbital_ypr import OrbitalYawPitchRoll
from .polynomial import PolynomialAttitude, add_polynomials
from .quaternion import PolynomialQuaternionAttitude, QuaternionAttitude

__all__ = [
    "PolynomialAttitude",
    "OrbitAttitude",
    "add_polynomials",
    "QuaternionAttitude",
    "PolynomialQuaternionAttitude",
    "OrbitalYawPitchRoll",
]
