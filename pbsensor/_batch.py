"""Batch plumbing shared by every vectorized point function (model, RPC): broadcast the
inputs to flat arrays, and shape the results like the inputs (scalars in, floats out)
with optional per-point status and ``errcheck``."""

from __future__ import annotations

from typing import Any

import numpy as np

from .enums import Status
from .errors import ProjectionError

__all__ = ["flatten", "finish", "all_finite"]


def all_finite(total: Any, *arrays: Any) -> bool:
    """Whether every value of ``arrays`` is finite, given ``total``, their element-wise
    sum (or any sum of them): one check when the sum is finite; else each array is
    checked (finite values whose sum overflows, 1e308 + 1e308, are finite inputs all
    the same: a chunk kernel must not take them for NaN and recurse)."""
    return bool(np.isfinite(total).all()) or all(bool(np.isfinite(a).all()) for a in arrays)


def flatten(*values):
    """Broadcast ``values`` and return ``(flat arrays, shape, scalar)``."""
    arrays = [np.asarray(a, dtype=float) for a in values]
    scalar = all(a.ndim == 0 for a in arrays)
    shape = np.broadcast(*arrays).shape
    return [np.broadcast_to(a, shape).ravel() for a in arrays], shape, scalar


def finish(values, status, shape, scalar, return_status, errcheck, what):
    """Reshape ``values`` (and ``status``) to ``shape``; floats for scalar input; raise
    :class:`ProjectionError` naming the first failure if ``errcheck``."""
    if errcheck and status.any():
        bad = np.flatnonzero(status)
        raise ProjectionError(
            f"{what}: {bad.size} of {status.size} points failed; first "
            f"at index {int(bad[0])}: {Status.describe(status[bad[0]])}"
        )
    if scalar:
        out = tuple(float(v[0]) for v in values)
        st = int(status[0])
    else:
        out = tuple(v.reshape(shape) for v in values)
        st = status.reshape(shape)
    return out + (st,) if return_status else out
