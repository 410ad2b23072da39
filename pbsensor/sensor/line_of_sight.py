"""Per-column lines of sight of real pushbroom cameras, in the satellite **body** frame.

Every camera describes its detector line in a *chart*: three orthonormal body-frame
axes ``(e_along, e_across, e_z)`` (``chart`` columns) in which the line of sight of
column ``col`` is ``a(col) e_along + b(col) e_across + e_z`` (normalised), with
``a = tan psi_along`` and ``b = tan psi_across`` (``ratios(col)``).  ``b`` is strictly
monotone in ``col`` and ``col_of_across(b)`` inverts it exactly; ``a`` may vary with the
column (a curved detector line) or be constant (``along_is_constant``).  The physical
model tabulates the chart axes in ECEF per row, so that a ray is ``e_z + a e_along + b
e_across`` and the projection solves "the direction of X has along-ratio ``a(col)``".

* :class:`PolynomialLookAngles` — ``tan psi(c) = sum_k coefs[k] c^k``, ``c = col -
  first_col`` (DIMAP V2 ``Polynomial_Look_Angles``);
* :class:`TabulatedLookAngles` — per-detector angles, linear in between and beyond the
  ends (SPOT 1–5 ``Look_Angles_List``);
* :class:`DetectorArrayCamera` — WorldView ``GEO``: principal distance, detector origin,
  rotation and pitch, camera -> body quaternion, perspective centre.

Axis conventions (``axes``) of the look angles:

* ``"dimap_v2"``: ``u = normalize(tan psi_along, -tan psi_across, 1)`` (XLOS is the
  across-track angle, YLOS the along-track one; +X along-track, +Y left, +Z down);
* ``"spot"``: ``u1 = normalize(-tan psi_across, tan psi_along, -1)`` (SPOT 1–5:
  PSI_X along-track, PSI_Y across-track).

>>> cam = PolynomialLookAngles(100, 0.0, [-0.01, 2e-4], [0.001], "dimap_v2")
>>> [round(float(v), 9) for v in cam.directions(50.0)[:, 0] / cam.directions(50.0)[2, 0]]
[0.001, 0.0, 1.0]
>>> round(float(cam.col_of_across(cam.ratios(37.25)[1])[()]), 9)
37.25
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Tuple

import numpy as np

from .._limits import instrument_problem
from ..attitude.quaternion import quaternion_to_matrix
from ..geodesy._near import MAX_OFFSET_RAD, atan_small, small_bound, tan_small

__all__ = [
    "PolynomialLookAngles",
    "TabulatedLookAngles",
    "DetectorArrayCamera",
    "LOOK_AXES",
    "line_of_sight_from_dict",
]

#: chart axes (columns e_along, e_across, e_z in the body frame) of each convention
LOOK_AXES = {
    "dimap_v2": np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]).T,
    "spot": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]).T,
}


def _axes(name, cls):
    if name not in LOOK_AXES:
        raise ValueError(f"{cls}.axes must be one of {', '.join(LOOK_AXES)}, got {name!r}")
    return LOOK_AXES[name]


def _n_cols(n, cls):
    if int(n) != n or n < 1:
        raise ValueError(f"{cls}.n_cols must be a positive integer, got {n!r}")
    problem = instrument_problem("n_cols", int(n))
    if problem:
        raise ValueError(f"{cls}.n_cols: {problem}")
    return int(n)


def _poly(c, x):
    out = np.full(np.shape(x), c[-1], dtype=float)
    for a in c[-2::-1]:
        out = out * x + a
    return out


def _dpoly(c, x):
    d = [k * c[k] for k in range(1, len(c))] or [0.0]
    return _poly(d, x)


class _Camera:
    """Shared: body-frame directions from the chart."""

    chart: np.ndarray
    perspective_center_m: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def ratios(self, col):  # pragma: no cover - overridden
        raise NotImplementedError

    def along_ratio(self, col):
        """``a = tan psi_along`` alone at ``col`` (the first of :meth:`ratios`)."""
        return self.ratios(col)[0]

    def directions(self, col: Any) -> np.ndarray:
        """Unit body-frame lines of sight, shape ``(3, n)`` for ``n`` columns."""
        col = np.atleast_1d(np.asarray(col, dtype=float)).ravel()
        a, b = self.ratios(col)
        C = self.chart
        d = C[:, 0:1] * a + C[:, 1:2] * b + C[:, 2:3]
        return d / np.sqrt((d * d).sum(axis=0))


@dataclass(frozen=True)
class PolynomialLookAngles(_Camera):
    """Look-angle polynomials (tangents) in the detector index ``c = col - first_col``.

    Parameters
    ----------
    n_cols : int
    first_col : float
        0-based column where ``c = 0``.
    coefs_across, coefs_along : sequence of float
        ``tan psi_across(c)``, ``tan psi_along(c)``, increasing powers of ``c``.
    axes : str
        ``"dimap_v2"`` (default) or ``"spot"`` (module notes).
    """

    n_cols: int
    first_col: float
    coefs_across: Tuple[float, ...]
    coefs_along: Tuple[float, ...]
    axes: str = "dimap_v2"
    chart: np.ndarray = field(default=None, init=False, repr=False, compare=False)  # type: ignore[arg-type]

    def __post_init__(self):
        object.__setattr__(self, "n_cols", _n_cols(self.n_cols, "PolynomialLookAngles"))
        object.__setattr__(self, "first_col", float(self.first_col))
        for name in ("coefs_across", "coefs_along"):
            c = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if c.ndim != 1 or c.size == 0 or not np.all(np.isfinite(c)):
                raise ValueError(f"PolynomialLookAngles.{name} must be finite coefficients")
            object.__setattr__(self, name, tuple(float(x) for x in c))
        if len(self.coefs_across) < 2 or self.coefs_across[1] == 0.0:
            raise ValueError("PolynomialLookAngles: tan psi_across must vary with the column")
        # strictly monotone across the detector line (and a margin), so it inverts
        x = np.linspace(-0.5, self.n_cols - 0.5, 257) - self.first_col
        slope = _dpoly(self.coefs_across, x)
        if not (np.all(slope > 0) or np.all(slope < 0)):
            raise ValueError("PolynomialLookAngles: tan psi_across is not monotone in the column")
        object.__setattr__(self, "chart", _axes(self.axes, "PolynomialLookAngles"))

    @property
    def along_is_constant(self) -> bool:
        return all(v == 0.0 for v in self.coefs_along[1:])

    def ratios(self, col):
        c = np.asarray(col, dtype=float) - self.first_col
        return _poly(self.coefs_along, c), _poly(self.coefs_across, c)

    def along_ratio(self, col):
        return _poly(self.coefs_along, np.asarray(col, dtype=float) - self.first_col)

    def col_of_across(self, b):
        """Column whose ``tan psi_across`` is ``b`` (Newton from the linear term)."""
        b = np.asarray(b, dtype=float)
        ca = self.coefs_across
        x = (b - ca[0]) / ca[1]
        if len(ca) > 2 and any(v != 0.0 for v in ca[2:]):
            for _ in range(8):
                step = (_poly(ca, x) - b) / _dpoly(ca, x)
                x = x - step
                if not np.any(np.abs(step) > 1e-10):
                    break
        return x + self.first_col

    def compiled_camera(self) -> tuple:
        """``(kind, P, Tc)`` for the compiled kernels (``_kernels_numba``): kind 1,
        ``P = (first_col, n_across, n_along, coefs_across..., coefs_along...)``."""
        P = [self.first_col, len(self.coefs_across), len(self.coefs_along)]
        P += list(self.coefs_across) + list(self.coefs_along)
        return 1, np.array(P, dtype=float), np.zeros((1, 1))

    def to_dict(self) -> dict:
        return {
            "model": "polynomial_look_angles",
            "n_cols": self.n_cols,
            "first_col": self.first_col,
            "coefs_across": list(self.coefs_across),
            "coefs_along": list(self.coefs_along),
            "axes": self.axes,
        }


def _pwl(x, xk, yk, slope):
    """Piecewise-linear through (xk, yk) (xk increasing), end slopes extended."""
    i = np.clip(np.searchsorted(xk, x, side="right") - 1, 0, xk.size - 2)
    return yk[i] + (x - xk[i]) * slope[i]


def _tan_from(t0, d, psi, i):
    """``tan(psi[i] + d)`` from ``t0 = tan(psi[i])``: ``(t0 + tan d) / (1 - t0 tan
    d)``, ``tan d`` by its series (a step within a detector's segment, ~1e-5 rad: two
    terms; libm's tan costs ~20 ns a value, this a fifth of it), libm where ``|d| >
    MAX_OFFSET_RAD`` or not finite.  The compiled kernels' formula (``_tan_from``)."""
    bound = small_bound(d)
    u = np.empty_like(d)
    td = np.empty_like(d)
    with np.errstate(invalid="ignore", over="ignore"):
        tan_small(d, td, u, MAX_OFFSET_RAD if bound is None else bound)
        np.multiply(t0, td, out=u)
        np.subtract(1.0, u, out=u)
        td += t0
        td /= u
    if bound is None:  # (far off the detectors' ends, or NaN)
        far = ~(np.abs(d) <= MAX_OFFSET_RAD)
        td[far] = np.tan(psi[i[far]] + d[far])
    return td if td.ndim else td[()]


def _segments(x, xk, uniform):
    """The segment of every ``x`` in the increasing nodes ``xk`` (clipped to the end
    segments, which extend): ``floor((x - x0) / step)`` on evenly spaced nodes
    (``uniform = (x0, 1 / step)``; a DIMAP detector list: every detector), else a
    binary search."""
    if uniform is not None:
        t = np.floor((np.asarray(x, dtype=float) - uniform[0]) * uniform[1])
        t = np.clip(t, 0, xk.size - 2)
        if not np.isfinite(t).all():  # NaN (from NaN): any segment, the result is NaN
            t = np.where(np.isnan(t), 0.0, t)
        return t.astype(np.intp)
    return np.clip(np.searchsorted(xk, x, side="right") - 1, 0, xk.size - 2)


@dataclass(frozen=True)
class TabulatedLookAngles(_Camera):
    """Per-detector look angles (rad), linearly interpolated (and extrapolated).

    Parameters
    ----------
    n_cols : int
    detector_cols : sequence of float
        0-based columns of the listed detectors, strictly increasing (at least two).
    psi_along_rad, psi_across_rad : sequence of float
        The angles of those detectors; ``psi_across`` strictly monotone.
    axes : str
        ``"spot"`` (default) or ``"dimap_v2"``.
    """

    n_cols: int
    detector_cols: Tuple[float, ...]
    psi_along_rad: Tuple[float, ...]
    psi_across_rad: Tuple[float, ...]
    axes: str = "spot"
    chart: np.ndarray = field(default=None, init=False, repr=False, compare=False)  # type: ignore[arg-type]
    _arr: tuple = field(default=(), init=False, repr=False, compare=False)
    _guess: tuple = field(default=(), init=False, repr=False, compare=False)
    _tan: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "n_cols", _n_cols(self.n_cols, "TabulatedLookAngles"))
        c = np.asarray(self.detector_cols, dtype=float).ravel()
        pa = np.asarray(self.psi_along_rad, dtype=float).ravel()
        pc = np.asarray(self.psi_across_rad, dtype=float).ravel()
        if c.size < 2 or pa.shape != c.shape or pc.shape != c.shape:
            raise ValueError("TabulatedLookAngles: at least two detectors, one angle pair each")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(pa)) and np.all(np.isfinite(pc))):
            raise ValueError("TabulatedLookAngles: columns and angles must be finite")
        if np.any(np.diff(c) <= 0):
            raise ValueError("TabulatedLookAngles: detector columns must be strictly increasing")
        dpc = np.diff(pc)
        if not (np.all(dpc > 0) or np.all(dpc < 0)):
            raise ValueError("TabulatedLookAngles: psi_across must be strictly monotone")
        for name, a in (("detector_cols", c), ("psi_along_rad", pa), ("psi_across_rad", pc)):
            object.__setattr__(self, name, tuple(float(x) for x in a))
        dc = np.diff(c)
        s_al = np.diff(pa) / dc
        s_ac = dpc / dc
        rev = dpc[0] < 0
        inv = (pc[::-1], c[::-1], (1.0 / s_ac)[::-1]) if rev else (pc, c, 1.0 / s_ac)
        step = float(dc.mean())
        uniform = (float(c[0]), 1.0 / step) if np.abs(dc - step).max() <= 1e-9 * step else None
        object.__setattr__(self, "_arr", (c, pa, pc, s_al, s_ac, inv, uniform))
        #: the angles' tangents at the detectors (the ratios there)
        object.__setattr__(self, "_tan", (np.tan(pa), np.tan(pc)))
        object.__setattr__(self, "chart", _axes(self.axes, "TabulatedLookAngles"))
        # the inverse's first guess: the column as a cubic of the across ratio, fitted
        # over the detectors, ``u = (b - mid) scale``, ``col ~ cubic(u)`` (within a
        # small fraction of a column: the detector's segment at once)
        tp = np.tan(pc)
        mid, half = 0.5 * (tp[-1] + tp[0]), 0.5 * (tp[-1] - tp[0])
        scale = 1.0 / half if half != 0.0 else 0.0
        deg = min(3, c.size - 1)
        cubic = np.zeros(4)
        cubic[: deg + 1] = np.polynomial.polynomial.polyfit((tp - mid) * scale, c, deg)
        object.__setattr__(self, "_guess", (float(mid), float(scale), cubic, 1.0 / s_ac))

    @property
    def along_is_constant(self) -> bool:
        return bool(np.all(np.asarray(self.psi_along_rad) == self.psi_along_rad[0]))

    def angles(self, col):
        """(psi_along, psi_across) at ``col`` (rad)."""
        c, pa, pc, s_al, s_ac, _, uniform = self._arr
        x = np.asarray(col, dtype=float)
        i = _segments(x, c, uniform)  # one search for both angles
        dx = x - c[i]
        return pa[i] + dx * s_al[i], pc[i] + dx * s_ac[i]

    def ratios(self, col):
        """``tan`` of :meth:`angles`, by the tangent addition from the detector's
        (:func:`_tan_from`)."""
        c, pa, pc, s_al, s_ac, _, uniform = self._arr
        ta, tc = self._tan
        x = np.asarray(col, dtype=float)
        i = _segments(x, c, uniform)
        dx = x - c[i]
        return _tan_from(ta[i], dx * s_al[i], pa, i), _tan_from(tc[i], dx * s_ac[i], pc, i)

    def along_ratio(self, col):
        c, pa, _, s_al, _, _, uniform = self._arr
        x = np.asarray(col, dtype=float)
        i = _segments(x, c, uniform)
        return _tan_from(self._tan[0][i], (x - c[i]) * s_al[i], pa, i)

    def col_of_across(self, b):
        """The column whose ``tan psi_across`` is ``b`` (the inverse of the
        piecewise-linear ``psi_across``, extended by its end segments)."""
        c, _, pc, _, s_ac, (pk, ck, sk), uniform = self._arr
        b = np.asarray(b, dtype=float)
        if uniform is None:
            return _pwl(np.arctan(b), pk, ck, sk)
        # evenly spaced detectors: the segment of the column, by a fixed point from the
        # cubic first guess (within a fraction of a column: one pass, and the check)
        mid, scale, cubic, inv_s = self._guess
        u = (b - mid) * scale
        x = cubic[3] * u
        x += cubic[2]
        x *= u
        x += cubic[1]
        x *= u
        x += cubic[0]
        i = _segments(x, c, uniform)
        # psi - psi_i = atan((b - t_i) / (1 + b t_i)), t_i = tan psi_i: by the series
        # of a small angle (libm's arctan of b where it is not small, or not finite)
        t = self._tan[1][i]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            q = (b - t) / (1.0 + b * t)
        bound = small_bound(q)
        if bound is None:
            x = np.arctan(b) - pc[i]
        else:
            x = atan_small(q, np.empty_like(q), np.empty_like(q), bound)
        x *= inv_s[i]
        x += c[i]
        j = _segments(x, c, uniform)
        moved = j != i
        if not moved.any():
            return x if x.ndim else x[()]
        # the few whose guess fell in the next segment (on a detector, within the
        # guess's error): again in the segment found, a few passes at most
        x = np.array(x, dtype=float)
        k = np.flatnonzero(moved)
        xk, pk_, ik = x.flat[k], np.arctan(b.flat[k]), j.flat[k]
        for _ in range(4):
            xk = c[ik] + (pk_ - pc[ik]) * inv_s[ik]
            jk = _segments(xk, c, uniform)
            moved = jk != ik
            if not moved.any():
                break
            ik = jk
        if moved.any():  # (not expected) the binary search for those
            xk[moved] = _pwl(pk_[moved], pk, ck, sk)
        x.flat[k] = xk
        return x

    def compiled_camera(self) -> tuple:
        """``(kind, P, Tc)`` for the compiled kernels (``_kernels_numba``): kind 2,
        ``P = (uniform, x0, 1 / step, n_detectors)``, then ``P[4:10]``: the column as a
        cubic of the across ratio fitted over the detectors, ``u = (b - P[4]) P[5]``,
        ``col ~ P[6] + P[7] u + P[8] u^2 + P[9] u^3`` (the inverse's first guess:
        within a small fraction of a column, the detector's segment at once); the rows
        of ``Tc``: detector columns, psi_along, psi_across, their slopes per column
        (the last one repeated), the inverse's nodes (psi_across increasing), columns
        and slopes, tan psi_along, tan psi_across and 1 / (psi_across's slope)."""
        c, pa, pc, s_al, s_ac, (pk, ck, sk), uniform = self._arr
        n = c.size

        def pad(v):
            return np.append(v, v[-1]) if v.size < n else v

        tp = np.tan(pc)
        rows = [c, pa, pc, pad(s_al), pad(s_ac), pk, ck, pad(sk), np.tan(pa), tp]
        Tc = np.ascontiguousarray(np.stack(rows + [1.0 / rows[4]]))
        u = (1.0,) + uniform if uniform is not None else (0.0, 0.0, 0.0)
        mid, scale, cubic, _ = self._guess
        return 2, np.array(u + (float(n), mid, scale) + tuple(cubic)), Tc

    def to_dict(self) -> dict:
        return {
            "model": "tabulated_look_angles",
            "n_cols": self.n_cols,
            "detector_cols": list(self.detector_cols),
            "psi_along_rad": list(self.psi_along_rad),
            "psi_across_rad": list(self.psi_across_rad),
            "axes": self.axes,
        }


@dataclass(frozen=True)
class DetectorArrayCamera(_Camera):
    """WorldView detector-array geometry (``GEO`` block).

    Column ``c`` (0-based) looks along ``d_cam = (x0 + c p sin(theta), y0 - c p
    cos(theta), PD)`` (mm, camera frame), turned into the body frame by the
    camera -> body quaternion; the ray leaves the perspective centre (body frame, m).

    Parameters
    ----------
    n_cols : int
    principal_distance_mm, origin_x_mm, origin_y_mm, rotation_rad, pitch_mm : float
        PD, DETORIGINX, DETORIGINY, DETROTANGLE, DETPITCH.
    camera_to_body_wxyz : (w, x, y, z)
        QCS4, QCS1, QCS2, QCS3.
    perspective_center_m : (x, y, z)
        CX, CY, CZ.
    """

    n_cols: int
    principal_distance_mm: float
    origin_x_mm: float
    origin_y_mm: float
    rotation_rad: float
    pitch_mm: float
    camera_to_body_wxyz: Tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    perspective_center_m: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    chart: np.ndarray = field(default=None, init=False, repr=False, compare=False)  # type: ignore[arg-type]
    _ab: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "n_cols", _n_cols(self.n_cols, "DetectorArrayCamera"))
        for name in (
            "principal_distance_mm",
            "origin_x_mm",
            "origin_y_mm",
            "rotation_rad",
            "pitch_mm",
        ):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"DetectorArrayCamera.{name} must be finite")
            object.__setattr__(self, name, v)
        if not self.principal_distance_mm > 0 or not self.pitch_mm > 0:
            raise ValueError("DetectorArrayCamera: principal distance and pitch must be > 0")
        for name, limit in (
            ("principal_distance_mm", "focal_length_m"),
            ("pitch_mm", "pixel_size_m"),
        ):
            problem = instrument_problem(limit, getattr(self, name) / 1000.0)
            if problem:  # the limits are in metres, the value in mm
                raise ValueError(f"DetectorArrayCamera.{name} (in m): {problem}")
        q = np.asarray(self.camera_to_body_wxyz, dtype=float)
        pc = np.asarray(self.perspective_center_m, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-6:
            raise ValueError("DetectorArrayCamera.camera_to_body_wxyz must be a quaternion")
        if pc.shape != (3,) or not np.all(np.isfinite(pc)):
            raise ValueError("DetectorArrayCamera.perspective_center_m must be 3 numbers")
        object.__setattr__(self, "camera_to_body_wxyz", tuple(float(x) for x in q))
        object.__setattr__(self, "perspective_center_m", tuple(float(x) for x in pc))
        th = self.rotation_rad
        ct, st = np.cos(th), np.sin(th)
        # the chart is turned by theta in the focal plane: the detector line is e_across
        local = np.array([[ct, st, 0.0], [st, -ct, 0.0], [0.0, 0.0, 1.0]]).T
        R = quaternion_to_matrix(q / np.linalg.norm(q))
        object.__setattr__(self, "chart", R @ local)
        pd = self.principal_distance_mm
        a = (self.origin_x_mm * ct + self.origin_y_mm * st) / pd
        b0 = (self.origin_x_mm * st - self.origin_y_mm * ct) / pd
        object.__setattr__(self, "_ab", (a, b0, self.pitch_mm / pd))

    @property
    def along_is_constant(self) -> bool:
        return True

    def ratios(self, col):
        a, b0, b1 = self._ab
        c = np.asarray(col, dtype=float)
        return np.full(c.shape, a), b0 + b1 * c

    def col_of_across(self, b):
        _, b0, b1 = self._ab
        return (np.asarray(b, dtype=float) - b0) / b1

    def compiled_camera(self) -> tuple:
        """``(kind, P, Tc)`` for the compiled kernels (``_kernels_numba``): kind 0,
        ``P = (a0, b0, b1)``: ``a = a0``, ``b = b0 + b1 col``."""
        return 0, np.array(self._ab, dtype=float), np.zeros((1, 1))

    def to_dict(self) -> dict:
        return {
            "model": "detector_array",
            "n_cols": self.n_cols,
            "principal_distance_mm": self.principal_distance_mm,
            "origin_x_mm": self.origin_x_mm,
            "origin_y_mm": self.origin_y_mm,
            "rotation_rad": self.rotation_rad,
            "pitch_mm": self.pitch_mm,
            "camera_to_body_wxyz": list(self.camera_to_body_wxyz),
            "perspective_center_m": list(self.perspective_center_m),
        }


def line_of_sight_from_dict(
    d: dict,
) -> "PolynomialLookAngles | TabulatedLookAngles | DetectorArrayCamera":
    """The camera a ``to_dict()`` describes."""
    kind = d.get("model")
    if kind == "polynomial_look_angles":
        return PolynomialLookAngles(
            d["n_cols"],
            d["first_col"],
            tuple(d["coefs_across"]),
            tuple(d["coefs_along"]),
            d.get("axes", "dimap_v2"),
        )
    if kind == "tabulated_look_angles":
        return TabulatedLookAngles(
            d["n_cols"],
            tuple(d["detector_cols"]),
            tuple(d["psi_along_rad"]),
            tuple(d["psi_across_rad"]),
            d.get("axes", "spot"),
        )
    if kind == "detector_array":
        return DetectorArrayCamera(
            d["n_cols"],
            d["principal_distance_mm"],
            d["origin_x_mm"],
            d["origin_y_mm"],
            d["rotation_rad"],
            d["pitch_mm"],
            tuple(d["camera_to_body_wxyz"]),
            tuple(d.get("perspective_center_m", (0.0, 0.0, 0.0))),
        )
    raise ValueError(f"unknown line-of-sight model {kind!r}")
