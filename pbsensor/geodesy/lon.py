"""Longitude arithmetic shared by every layer (the one wrapping rule of the package)."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_lon_deg", "lon_offset_deg_into"]


def wrap_lon_deg(lon_deg, center_deg=0.0):
    """Longitudes (degrees) wrapped into ``[center_deg - 180, center_deg + 180)``.

    Vectorized; NaN stays NaN (without a warning); always returns a float ndarray
    (0-d for a scalar).  With ``center_deg = 0`` this is the usual ``[-180, 180)``; a
    difference of longitudes wrapped with the default center is the signed shortest
    east-west difference.

    Examples
    --------
    >>> wrap_lon_deg([179.5, 180.0, 190.0, -181.0]).tolist()
    [179.5, -180.0, -170.0, 179.0]
    >>> float(wrap_lon_deg(-170.0, center_deg=180.0))
    190.0
    """
    c = np.asarray(center_deg, dtype=float)
    with np.errstate(invalid="ignore"):
        return (np.asarray(lon_deg, dtype=float) - c + 180.0) % 360.0 - 180.0 + c


def lon_offset_deg_into(lon_deg, center_deg, out, tmp):
    """``lon_deg - center_deg`` wrapped to [-180, 180] into ``out`` (``tmp``: scratch
    like it), in place for the hot paths: the nearest multiple of 360 subtracted (by
    ``rint``, no ``fmod``); a half-turn offset may come out as +180 or -180."""
    np.subtract(lon_deg, center_deg, out=out)
    np.multiply(out, 1.0 / 360.0, out=tmp)
    np.rint(tmp, out=tmp)
    tmp *= 360.0
    out -= tmp
    return out
