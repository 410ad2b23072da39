"""The pushbroom instrument (internal parameters, IPOL paper Table 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, cast

import numpy as np
from numpy.typing import ArrayLike

from .._limits import instrument_problem

__all__ = ["Instrument", "PRESETS", "preset"]


@dataclass(frozen=True)
class Instrument:
    """A linear pushbroom array behind a pinhole lens.

    A pixel ``col`` of the array sees, in the camera frame, the direction
    ``(0, w (col - y0), f)`` (IPOL Result 1), with ``w`` the pixel size, ``f`` the focal
    length and ``y0`` the principal point column.  Row ``r`` is acquired at time
    ``t = r * dwell_time_s``.

    Parameters
    ----------
    focal_length_m : float
    pixel_size_m : float
    n_cols : int
        Number of detectors (image columns).
    dwell_time_s : float
        Line period (time between two rows).
    principal_point_col : float, optional
        Column of the principal point; defaults to ``n_cols / 2``.
    name : str, optional
        Free-form label (the preset name for presets).

    Examples
    --------
    >>> ins = Instrument.from_preset("pleiades")
    >>> ins.n_cols, ins.principal_point_col
    (30000, 15000.0)
    """

    focal_length_m: float
    pixel_size_m: float
    n_cols: int
    dwell_time_s: float
    principal_point_col: Optional[float] = None
    name: str = ""

    def __post_init__(self):
        for fname in ("focal_length_m", "pixel_size_m", "dwell_time_s"):
            v = getattr(self, fname)
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"Instrument.{fname} must be a positive number, got {v!r}")
        if int(self.n_cols) != self.n_cols or self.n_cols < 1:
            raise ValueError(f"Instrument.n_cols must be a positive integer, got {self.n_cols!r}")
        object.__setattr__(self, "n_cols", int(self.n_cols))
        for fname in ("focal_length_m", "pixel_size_m", "dwell_time_s", "n_cols"):
            problem = instrument_problem(fname, getattr(self, fname))
            if problem:
                raise ValueError(f"Instrument.{fname}: {problem}")
        if self.principal_point_col is None:
            object.__setattr__(self, "principal_point_col", self.n_cols / 2.0)
        elif not np.isfinite(self.principal_point_col):
            raise ValueError("Instrument.principal_point_col must be finite")
        object.__setattr__(
            self, "principal_point_col", float(cast(float, self.principal_point_col))
        )

    @property
    def tan_per_pixel(self) -> float:
        """Angular size of one detector, ``w / f`` (radians, small-angle)."""
        return self.pixel_size_m / self.focal_length_m

    def tan_look(self, col: ArrayLike) -> np.ndarray:
        """Tangent of the across-track look angle of column ``col`` in the camera frame."""
        return (np.asarray(col, dtype=float) - self.principal_point_col) * self.tan_per_pixel

    def col_from_tan(self, tan_look: ArrayLike) -> np.ndarray:
        """Inverse of :meth:`tan_look`."""
        # principal_point_col: a float after __post_init__
        pp = cast(float, self.principal_point_col)
        return pp + np.asarray(tan_look, dtype=float) / self.tan_per_pixel

    @classmethod
    def from_preset(cls, name: str) -> "Instrument":
        """Instrument of a named preset (see :data:`PRESETS`)."""
        return preset(name)["instrument"]

    def to_dict(self) -> dict:
        return {
            "focal_length_m": self.focal_length_m,
            "pixel_size_m": self.pixel_size_m,
            "n_cols": self.n_cols,
            "dwell_time_s": self.dwell_time_s,
            "principal_point_col": self.principal_point_col,
        }


#: Sensor presets: instrument, nominal orbit and where every number comes from.
PRESETS = {
    "pleiades": {
        "instrument": Instrument(12.9, 13e-6, 30000, 0.07e-3, 15000.0, name="pleiades"),
        "altitude_m": 694e3,
        "inclination_deg": 98.2,
        "source": "de Franchis et al., IPOL 2015, Table 1 (Pléiades column): "
        "dt = 0.07 ms, w = 13 µm, f = 12.9 m, y0 = 15000 px, a = 694 km, i = 98.2°; "
        "n_cols = 2 y0.",
    },
    "worldview2": {
        "instrument": Instrument(13.3, 8e-6, 35000, 0.07e-3, 17500.0, name="worldview2"),
        "altitude_m": 770e3,
        "inclination_deg": 98.5,
        "source": "de Franchis et al., IPOL 2015, Table 1 (WorldView-2 column): "
        "w = 8 µm, f = 13.3 m, y0 = 17500 px, a = 770 km, i = 98.5°; n_cols = 2 y0. "
        "ASSUMED: the dwell time is '?' in Table 1; we use 0.07 ms (Pléiades' value). "
        "Set dwell_time_s from your image metadata.",
    },
    "cbers2b_hrc": {
        "instrument": Instrument(3.398, 10e-6, 12246, 0.000345, 6123.0, name="cbers2b_hrc"),
        "altitude_m": 778e3,
        "inclination_deg": 98.504,
        "source": "Rodrigues & Machado 2019, Table 1: f = 3398 mm, 10 µm detectors, "
        "0.000345 s/line, 12246 columns (y0 = n_cols/2 assumed). The orbit (778 km, "
        "98.504°, sun-synchronous) is CBERS-2B's nominal orbit, not from Table 1.",
    },
}


def preset(name: str) -> dict:
    """Return a copy of the preset entry ``name`` (case-insensitive; '-' and '_' ignored)."""
    key = name.lower().replace("-", "").replace("_", "")
    aliases = {p.replace("_", ""): p for p in PRESETS}
    aliases.update({"wv2": "worldview2", "cbers2b": "cbers2b_hrc", "phr": "pleiades"})
    if key not in aliases:
        raise KeyError(f"unknown sensor preset {name!r}; choose one of {', '.join(PRESETS)}")
    return dict(PRESETS[aliases[key]])
