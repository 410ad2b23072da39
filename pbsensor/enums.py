"""Per-point status codes (the lowest layer, with :mod:`pbsensor.errors`).

Batch functions never raise for one bad point: they return NaN coordinates and, on
request, an integer status array whose values are members of these enums.  The arrays
stay plain ``uint8``/``int8`` numpy arrays (an ``IntEnum`` member compares equal to its
integer), so ``status == Status.MISSED_EARTH`` and ``Status(status[k]).describe()`` both
work.

>>> from pbsensor.enums import Status
>>> Status.describe(1)
'ray misses the Earth'
>>> Status(6).name
'OUT_OF_RANGE'
"""

from __future__ import annotations

import enum
from typing import SupportsInt

__all__ = ["Status", "PointwiseStatus"]


class _Described(enum.IntEnum):
    """An ``IntEnum`` whose members carry a human-readable reason."""

    @classmethod
    def describe(cls, code: SupportsInt) -> str:
        """Human-readable reason for a status code (any integer, member or not)."""
        try:
            return _REASONS[cls][cls(int(code))]
        except ValueError:
            return f"unknown status {int(code)}"


class Status(_Described):
    """Per-point status codes returned by ``localize``/``project`` (``return_status=True``).

    ``OK`` = 0; every other value names why the point has NaN coordinates.
    """

    OK = 0
    MISSED_EARTH = 1  #: the ray does not meet the surface at that height
    BEHIND_SENSOR = 2  #: the point (or the surface) lies behind the camera
    OCCLUDED = 3  #: the point is hidden by the Earth (far side of the globe)
    NOT_CONVERGED = 4  #: the iterative projection did not reach the tolerance
    INVALID_INPUT = 5  #: NaN or infinite input coordinate
    OUT_OF_RANGE = 6  #: the row's time is outside the platform's valid time range
    NO_DEM_DATA = 7  #: the line of sight crosses DEM nodata or leaves the DEM
    NO_INTERSECTION = 8  #: the line of sight does not meet the DEM in its height range


class PointwiseStatus(_Described):
    """Why a GCP is (un)usable for the pointwise roll/pitch (int8 codes)."""

    OK = 0
    INVALID_INPUT = 1  #: NaN or infinite input
    PITCH_CONDITION = 2  #: u3 <= |u1| + |v1| sqrt 2 (Result 4 fails for the pitch)
    ROLL_CONDITION = 3  #: v3 <= |v2| + |u2| sqrt 2 (Result 4 fails for the roll)


_REASONS: dict[type[_Described], dict[_Described, str]] = {
    Status: {
        Status.OK: "ok",
        Status.MISSED_EARTH: "ray misses the Earth",
        Status.BEHIND_SENSOR: "behind the sensor",
        Status.OCCLUDED: "hidden by the Earth",
        Status.NOT_CONVERGED: "did not converge",
        Status.INVALID_INPUT: "invalid input (NaN or inf)",
        Status.OUT_OF_RANGE: "outside the platform's time range (no extrapolation)",
        Status.NO_DEM_DATA: "no DEM height on the line of sight (nodata or off the DEM)",
        Status.NO_INTERSECTION: "the line of sight does not meet the DEM",
    },
    PointwiseStatus: {
        PointwiseStatus.OK: "ok",
        PointwiseStatus.INVALID_INPUT: "invalid input (NaN or inf)",
        PointwiseStatus.PITCH_CONDITION: "unusable: Result 4 condition u3 > |u1| + |v1| "
        "sqrt(2) fails (pitch)",
        PointwiseStatus.ROLL_CONDITION: "unusable: Result 4 condition v3 > |v2| + |u2| "
        "sqrt(2) fails (roll)",
    },
}
