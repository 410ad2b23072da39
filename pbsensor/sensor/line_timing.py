"""Row -> time maps of a pushbroom product (seconds on the scene's time axis).

* :class:`AffineLineTiming` — ``t(row) = t0_s + row * period_s`` (DIMAP line period,
  SPOT 1–5 scene centre time); ``period_s < 0`` is a reverse scan.
* :class:`PiecewiseLineTiming` — piecewise-linear through (row, time) pairs, the end
  slopes extended beyond the first and last pair (WorldView TLC lists).  Times strictly
  increasing *or* strictly decreasing in the row (reverse scan: time decreases as the
  line index grows).

Rows are 0-based image lines, integer = pixel centre.  Both classes have
``time_s(row)``, ``row_of_time(t)`` (exact inverses), ``slope_s(row)`` (dt/drow),
``breakpoint_rows`` (rows where the slope changes: the model's row table never lets a
cell straddle one) and ``to_dict()``; :func:`line_timing_from_dict` reads the dict back.

>>> tl = PiecewiseLineTiming([0.0, 100.0, 200.0], [0.0, -0.01, -0.03])
>>> round(float(tl.time_s(150.0)), 12), round(float(tl.row_of_time(-0.02)), 9)
(-0.02, 150.0)
>>> tl.is_decreasing, tl.breakpoint_rows.tolist()
(True, [100.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple, Union

import numpy as np

__all__ = ["AffineLineTiming", "PiecewiseLineTiming", "line_timing_from_dict", "LineTiming"]


def _finite(x, name):
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return v


@dataclass(frozen=True)
class AffineLineTiming:
    """``t(row) = t0_s + row * period_s``; ``period_s`` may be negative (reverse scan).

    >>> tl = AffineLineTiming(1.5, 1e-4)
    >>> round(float(tl.time_s(10.0)), 12), round(float(tl.row_of_time(1.5 + 2e-3)), 9)
    (1.501, 20.0)
    """

    t0_s: float
    period_s: float

    def __post_init__(self):
        object.__setattr__(self, "t0_s", _finite(self.t0_s, "AffineLineTiming.t0_s"))
        p = _finite(self.period_s, "AffineLineTiming.period_s")
        if p == 0.0:
            raise ValueError("AffineLineTiming.period_s must not be zero")
        object.__setattr__(self, "period_s", p)

    @property
    def is_decreasing(self) -> bool:
        return self.period_s < 0

    @property
    def breakpoint_rows(self) -> np.ndarray:
        return np.zeros(0)

    def time_s(self, row):
        return self.t0_s + np.asarray(row, dtype=float) * self.period_s

    def row_of_time(self, t):
        return (np.asarray(t, dtype=float) - self.t0_s) / self.period_s

    def slope_s(self, row):
        return np.full(np.shape(row), self.period_s)

    def to_dict(self) -> dict:
        return {"model": "affine", "t0_s": self.t0_s, "period_s": self.period_s}


@dataclass(frozen=True)
class PiecewiseLineTiming:
    """Piecewise-linear row -> time through ``(rows[i], times_s[i])``, end slopes extended.

    Parameters
    ----------
    rows : sequence of float
        Strictly increasing rows (0-based), at least two.
    times_s : sequence of float
        Times (s) at those rows: strictly increasing or strictly decreasing.

    Raises
    ------
    ValueError
        Fewer than two pairs, non-finite values, rows not increasing, times not
        strictly monotone.
    """

    rows: Tuple[float, ...]
    times_s: Tuple[float, ...]
    _arr: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        r = np.asarray(self.rows, dtype=float).ravel()
        t = np.asarray(self.times_s, dtype=float).ravel()
        if r.size != t.size:
            raise ValueError(f"PiecewiseLineTiming: {r.size} rows but {t.size} times")
        if r.size < 2:
            raise ValueError("PiecewiseLineTiming needs at least two (row, time) pairs")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
            raise ValueError("PiecewiseLineTiming: rows and times must be finite")
        dr = np.diff(r)
        if np.any(dr <= 0):
            k = int(np.argmax(dr <= 0))
            raise ValueError(
                f"PiecewiseLineTiming: rows must be strictly increasing (pair {k + 2})"
            )
        dt = np.diff(t)
        if not (np.all(dt > 0) or np.all(dt < 0)):
            k = int(np.argmax(dt * np.sign(dt[0]) <= 0)) if dt[0] != 0 else 0
            raise ValueError(
                "PiecewiseLineTiming: times must be strictly monotone (increasing, or "
                f"decreasing for a reverse scan); pair {k + 2} breaks it"
            )
        object.__setattr__(self, "rows", tuple(float(x) for x in r))
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))
        slope = dt / dr
        dec = bool(dt[0] < 0)
        # the inverse works on increasing times
        ti, ri, si = (t[::-1], r[::-1], slope[::-1]) if dec else (t, r, slope)
        object.__setattr__(self, "_arr", (r, t, slope, ti, ri, si, dec))

    @property
    def is_decreasing(self) -> bool:
        return bool(self._arr[6])

    @property
    def breakpoint_rows(self) -> np.ndarray:
        """Interior rows where the slope changes (the ends are not kinks)."""
        r, _, slope = self._arr[:3]
        if slope.size < 2:
            return np.zeros(0)
        kink = np.abs(np.diff(slope)) > 1e-12 * np.abs(slope[1:])
        return r[1:-1][kink].copy()

    def _seg(self, x, knots):
        return np.clip(np.searchsorted(knots, x, side="right") - 1, 0, knots.size - 2)

    def time_s(self, row):
        r, t, slope = self._arr[:3]
        x = np.asarray(row, dtype=float)
        i = self._seg(x, r)
        return t[i] + (x - r[i]) * slope[i]

    def row_of_time(self, time_s):
        _, _, _, ti, ri, si, dec = self._arr
        x = np.asarray(time_s, dtype=float)
        i = self._seg(x, ti)
        if dec:  # segment k of the reversed arrays joins knots k and k+1 of (ti, ri)
            j = i
            return ri[j] + (x - ti[j]) / si[j]
        return ri[i] + (x - ti[i]) / si[i]

    def slope_s(self, row):
        r, _, slope = self._arr[:3]
        return slope[self._seg(np.asarray(row, dtype=float), r)]

    def to_dict(self) -> dict:
        return {"model": "piecewise", "rows": list(self.rows), "times_s": list(self.times_s)}


LineTiming = Union[AffineLineTiming, PiecewiseLineTiming]


def line_timing_from_dict(d: dict) -> LineTiming:
    """The timing a ``to_dict()`` describes (``{"model": "affine" | "piecewise", ...}``)."""
    kind = d.get("model")
    if kind == "affine":
        return AffineLineTiming(d["t0_s"], d["period_s"])
    if kind == "piecewise":
        return PiecewiseLineTiming(tuple(d["rows"]), tuple(d["times_s"]))
    raise ValueError(f"unknown line timing model {kind!r}; expected 'affine' or 'piecewise'")
