"""The physical model of a real product: :class:`ProductModel`.

A ray of pixel (row, col) leaves the camera centre ``S(t)`` along ``M(t) u(col)``,
``t = timing.time_s(row)``, ``M(t) = R_att(t) R_corr(t)`` (the product's own
body -> ECEF attitude, then the refinement's roll/pitch/yaw correction composed in the
body frame), ``u(col)`` the camera's body-frame line of sight; the optional ray
corrections (:mod:`pbsensor.sensor.corrections`) then turn it into the geometric ray
that meets the WGS84 ellipsoid raised by ``h``.

Speed: as in :class:`~pbsensor.sensor.model.PushbroomModel`, every per-row quantity is
tabulated — the camera centre ``S``, the camera chart axes ``e_along, e_across, e_z``
in ECEF (:mod:`pbsensor.sensor.line_of_sight`), ``e . S``, the velocity, the camera
height, the Earth radius under it and ``0.854^(H - 11)`` — as piecewise quadratics in
the row over cells that never straddle a breakpoint (sample times of the ephemeris and
attitude, kinks of the line timing), halved until the table matches exact evaluation
to 1e-6 m and 1e-12 rad.  So:

* ``localize`` = one gather of the cell coefficients, ``d = e_z + a(col) e_along +
  b(col) e_across``, the corrections (closed forms), one ellipsoid intersection;
* ``project`` solves ``(e_along - a e_z) . (X - S)(row) = 0`` — the along-ratio of X
  equals the camera's ``a`` — *exactly on each cell's quadratic* (closed-form root, then
  the neighbouring cell if the root lies outside), with ``a = a(col(b))`` iterated for a
  curved detector line; the column follows from the camera's exact inverse of the
  across-ratio ``b``.  With corrections, the ground point is replaced by its apparent
  position ``S + |X - S| d_obs`` (``d_obs`` from :meth:`RayCorrections.invert` at the
  current row), a fixed point that gains ~5 digits per pass.

The corrections are tens of µrad and smooth, so they are tabulated too
(:attr:`ProductModel.correction_field`): as offsets ``(da, db)`` of the camera's chart
ratios, ``(T_a, T_b)(row)`` — the offsets at the centre column and h = 0, which carry
the attitude's jitter — in the row table (folded into a corrected boresight column for
``localize``), plus a :class:`~pbsensor.sensor.corrections.CorrectionField` polynomial in
(row, col, h) for the rest, over the image + 5 % and heights -1 to 10 km, checked at
build time against the exact formulas to ``_FIELD_TOL_PX`` = 1e-5 pixel (its
``bound_rad``, float32 rounding included).  On WGS 84 the same monomials carry a third
polynomial, the height offset ``dh`` (m, bound ``_FIELD_TOL_H_M`` = 1e-7 m): the
corrected ray meets the surface at geodetic height h where it meets the raised
ellipsoid ``(a + h + dh, b + h + dh)``, so the fast ``localize`` intersects that quadric
alone, without the intersection's height step.  Then ``localize`` is the uncorrected one
with ``a + da``, ``b + db``, and ``project`` solves for the target ratio ``a + da``
with the offsets taken at a first guess of (row, col), then once more at the solution
by one Newton step on the cell's quadratic (the offsets change by < 1e-4 px per pixel:
the second pass lands within 1e-9 px).  Points outside the field's box take the exact
formulas; :meth:`ProductModel.with_exact_corrections` uses them everywhere.  Models
without corrections are not affected.

The chunk kernels (65536 points, every chunk on the thread pool once the cached tables
are built) work in per-thread scratch rows (:class:`_Buffers`) and, for the usual case —
rows in the table, points in the field's box, a detector-array or other constant
along-ratio camera on WGS84 — take a fast path: ``localize`` gathers the table columns
one at a time (``np.take(..., mode="wrap")`` on checked cells), with the camera's
constant ratios folded into the tabulated boresight and the field's ``da e_along`` on a
linear ``e_along`` (its quadratic term is < 1e-9: 1e-15 rad), then the WGS84
intersection and the near-reference longitude/latitude series
(:meth:`~pbsensor.geodesy.wgs84.WGS84Earth.surface_lonlat_deg_near`); ``project``
solves the first guess's cell in closed form (a second cell in place for the points
whose root lies next door), evaluates the field's first pass with a coarser term budget
(a quarter of what the second pass's check allows, at most ``_COARSE_FIELD_PX`` =
0.02 px: the second pass, at the point the first one gives, moves it by that times the
offsets' slope, ~2e-6 px per px) and takes the Newton step of the second pass on the
same quadratic (ending up to ``_CELL_OVERSHOOT`` of a cell past it).  Points the fast
path cannot finish go to the general code below, which gives the same results to ~1e-9
px.

Rows outside the span of the ephemeris and attitude give NaN and
``Status.OUT_OF_RANGE``; rays missing the Earth ``MISSED_EARTH``; projections that do
not converge ``NOT_CONVERGED``; ground points behind the camera ``BEHIND_SENSOR`` or on
the far side ``OCCLUDED``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Optional, cast

import numpy as np
from numpy.typing import ArrayLike

from .._batch import all_finite, finish, flatten
from .._parallel import run_chunks
from ..attitude.orbital_ypr import OrbitalYawPitchRoll, orbital_ypr_from_dict
from ..attitude.polynomial import PolynomialAttitude
from ..attitude.quaternion import quaternion_attitude_from_dict
from ..enums import Status
from ..geodesy.lon import lon_offset_deg_into, wrap_lon_deg
from ..geodesy.wgs84 import WGS84Earth
from ..platforms.ephemeris import StateVectorEphemeris
from ._compiled import FALLBACK, LOC_LUT, LOC_NEAR, LOC_UNIFORM, kernels, reference_array
from .corrections import (
    CorrectionField,
    RayCorrections,
    ground_factor,
    ray_corrections_from_dict,
)
from .line_of_sight import DetectorArrayCamera, line_of_sight_from_dict
from .line_timing import line_timing_from_dict
from .model import _quadratic_cells, near_reference
from .terrain import localize_dem_option

__all__ = ["ProductModel", "product_model_from_dict", "product_attitude_from_dict"]

# row-table columns
_S = (0, 1, 2)
_EX = (3, 4, 5)
_EY = (6, 7, 8)
_EZ = (9, 10, 11)
_QX, _QY, _QZ = 12, 13, 14
_V = (15, 16, 17)
_HK, _RL, _P2 = 18, 19, 20
_TA, _TB = 21, 22  # the corrections' ratio offsets at the reference column and height
# e_z + (T_a + a0) e_along + (T_b + b0) e_across: the corrected boresight (a0, b0: the
# ratios of a detector-array camera at column 0, 0 for the others; _ratio_offsets)
_EZT = (23, 24, 25)
_NCOL = 26
_LOC = tuple(range(12))  # S, axes
_PRJ = tuple(range(15))  # S, axes, e.S
_COR = tuple(range(15, 21))  # V, H, R_loc, p2
_ALL = tuple(range(21))  # every per-row quantity of the exact formulas
_T = (_TA, _TB)
_LOC_F = _S + _EX + _EY + _EZT  # what a localize with the correction field needs
_PRJ_F = _PRJ + _T  # and a project
_LOC_COR = _LOC + _COR  # what a corrected localize needs
_COR_IN_ALL = [0, 1, 2, 15, 16, 17, 18, 19, 20]  # S, V, H, R_loc, p2

_CHUNK = 1 << 16
_GENERAL_CHUNK = 1 << 14
_POS_TOL_M = 1e-6
_DIR_TOL = 1e-12
_MIN_STEP = 0.5  # rows: cells never shorter (unless between two breakpoints)
# the tabulated ray corrections (CorrectionField): heights (m) and image margins (a
# fraction of the size) of the box; the bound on the field's error, in pixels
_FIELD_H_M = (-1000.0, 10000.0)
_FIELD_MARGIN = 0.05
_FIELD_TOL_PX = 1e-5
_FIELD_DEGREES = ((2, 2, 4), (3, 3, 6), (4, 4, 8))
_FIELD_TOL_H_M = 1e-7  # the bound of the field's height offset (m)
_FIELD_DEGREES_H = (2, 2, 4)  # its (row, col, h) degrees: ~ h times a smooth g(latitude)
_COARSE_FIELD_PX = 0.02  # the largest term budget of project's first pass with the field
# How far (fraction of a cell) past its cell project's last Newton step may end and
# still be taken on that cell's quadratic: the error of the three-point interpolant,
# ~|f (f - 1/2) (f - 1)|, is there ~1 % of its largest value inside the cell (never
# past an edge that is a breakpoint: the per-row quantities may have a kink there)
_CELL_OVERSHOOT = 1e-3
_NO_BOX = np.array([-np.inf, np.inf] * 3)  # the compiled field's clip box: none
#: localize_product's field arguments without a field: (mono, C, c0, prm, box)
_NO_FIELD = (np.zeros((0, 3), dtype=np.int64), np.zeros((2, 0)), np.zeros(3), np.zeros(6), _NO_BOX)


def _raised_height(earth, X, h0):
    """The height ``h`` of the raised ellipsoid ``(a + h, b + h)`` through the points
    ``X`` (Newton from ``h0``, within a few cm of it: quadratic convergence, five steps
    reach the rounding)."""
    a, b = earth.semi_major_axis_m, earth.semi_minor_axis_m
    rho2 = X[0] * X[0] + X[1] * X[1]
    z2 = X[2] * X[2]
    hh = np.array(h0, dtype=float, copy=True)
    for _ in range(5):
        ia, ib = 1.0 / (a + hh), 1.0 / (b + hh)
        F = rho2 * ia * ia + z2 * ib * ib - 1.0
        dF = -2.0 * (rho2 * ia**3 + z2 * ib**3)
        hh = hh - F / dF
    return hh


class _Table:
    """Piecewise quadratics of the row over cells with edges ``edges``; ``knots``: the
    edges that are breakpoints of the model (its per-row quantities may have a kink
    there: no cell's quadratic holds past one)."""

    def __init__(self, model, edges, knots=()):
        e = np.asarray(edges, dtype=float)
        self.edges = e
        #: per edge: a breakpoint inside the table (None: there is none)
        kink = np.isin(e, np.asarray(knots, dtype=float))
        kink[[0, -1]] = False
        self.kink: Optional[np.ndarray] = kink if kink.any() else None
        self.n_cells = e.size - 1
        self.size = np.diff(e)
        self.inv_size = 1.0 / self.size
        self.lo, self.hi = float(e[0]), float(e[-1])
        mids = 0.5 * (e[:-1] + e[1:])
        nodes = np.empty(2 * self.n_cells + 1)
        nodes[0::2] = e
        nodes[1::2] = mids
        v = model._exact_columns(nodes)
        c0, c1, c2 = _quadratic_cells(v[:, 0:-1:2], v[:, 1::2], v[:, 2::2])
        self.T = np.concatenate([c0, c1, c2])  # (3 * NCOL, n_cells)
        self._groups: dict = {}
        s = self.size
        self.uniform = bool(s.max() - s.min() <= 1e-9 * s.max())
        if self.uniform:
            self.step = float(s.mean())
            self.inv_step = 1.0 / self.step
        else:
            # the mean step when every edge lies less than it from the grid lo + k
            # step: a row's cell is then that of the grid or one next to it (a row
            # of cell i lies in [i - d, i + 1 + d) steps of the grid, d < 1: the
            # compiled localize's locator, without the lut), else 0
            mean = (self.hi - self.lo) / self.n_cells
            drift = float(np.abs(e - (self.lo + mean * np.arange(e.size))).max())
            self.near_step = mean if drift < (1.0 - 1e-6) * mean else 0.0
            self.ustep = float(s.min()) * (1.0 - 1e-9)
            nb = int(np.ceil((self.hi - self.lo) / self.ustep)) + 1
            starts = self.lo + self.ustep * np.arange(nb)
            self.lut = np.clip(np.searchsorted(e, starts, side="right") - 1, 0, self.n_cells - 1)
            self.edges_ext = np.append(e, np.inf)
            if self.near_step > 0.0:
                # e[j + 1] for the grid's cells j = 0 .. n_cells (locate_near; e[j]:
                # edges_ext)
                self._near_inv = 1.0 / self.near_step
                self._e_next = np.append(self.edges_ext[1:], np.inf)

    def group(self, cols):
        g = self._groups.get(cols)
        if g is None:
            idx = [k * _NCOL + c for k in range(3) for c in cols]
            g = np.ascontiguousarray(self.T[idx])
            self._groups[cols] = g
        return g

    def locate(self, rows):
        """Cell index (int, virtual cells of the end sizes outside) and fraction."""
        if self.uniform:
            u = (rows - self.lo) * self.inv_step
            fi = np.floor(u)
            return fi.astype(np.intp), u - fi
        j = np.floor((rows - self.lo) / self.ustep)
        inside = (j >= 0) & (j < self.lut.size)
        i = self.lut.take(np.where(inside, j, 0).astype(np.intp))
        i += rows >= self.edges_ext.take(i + 1)
        if not inside.all():
            out = ~inside
            r = rows[out]
            s0, s1 = self.size[0], self.size[-1]
            i[out] = np.where(
                r < self.lo,
                np.floor((r - self.lo) / s0),
                self.n_cells + np.floor((r - self.hi) / s1),
            ).astype(np.intp)
        return i, (rows - self.start(i)) * self.inv_size_of(i)

    def locate_near(self, rows, ii_out, u):
        """The cells of ``rows`` (every one in ``[lo, hi]``; ``hi`` is the cell
        ``n_cells``, past the last, as for :meth:`locate`) into ``ii_out`` on a
        table of :attr:`near_step` > 0 (``u``: a float scratch array): the grid's cell
        ``j = floor((row - lo) / near_step)`` or a neighbour's, as every edge lies less
        than a step from the grid (a row of cell ``i`` lies in ``[i - d, i + 1 + d)``
        steps of it, ``d < 1``): ``j + (row >= e[j + 1]) - (row < e[j])``.  The same
        cells as :meth:`locate`, without its lookup table."""
        np.subtract(rows, self.lo, out=u)
        u *= self._near_inv
        np.floor(u, out=u)  # (<= n_cells: rows <= hi)
        np.copyto(ii_out, u, casting="unsafe")
        np.take(self._e_next, ii_out, out=u, mode="wrap")
        past = rows >= u
        np.take(self.edges_ext, ii_out, out=u, mode="wrap")
        ii_out += past
        np.less(rows, u, out=past)
        ii_out -= past
        return ii_out

    def start(self, i):
        if self.uniform:
            return self.lo + self.step * i
        inside = (i >= 0) & (i < self.n_cells)
        st = self.edges.take(np.clip(i, 0, self.n_cells))
        if not inside.all():
            st = np.where(i < 0, self.lo + i * self.size[0], st)
            st = np.where(i >= self.n_cells, self.hi + (i - self.n_cells) * self.size[-1], st)
        return st

    def size_of(self, i):
        if self.uniform:
            return np.full(np.shape(i), self.step)
        s = self.size.take(np.clip(i, 0, self.n_cells - 1))
        return s

    def inv_size_of(self, i):
        if self.uniform:
            return self.inv_step
        return self.inv_size.take(np.clip(i, 0, self.n_cells - 1))

    def row(self, i, f):
        if self.uniform:
            return self.lo + (i + f) * self.step
        return self.start(i) + f * self.size_of(i)

    def coeffs(self, model, i, cols):
        """``(3, len(cols), m)``: C0, C1, C2 of the cells ``i`` (exact outside)."""
        k = len(cols)
        inside = (i >= 0) & (i < self.n_cells)
        if inside.all():
            return np.take(self.group(cols), i, axis=1).reshape(3, k, -1)
        C = np.take(self.group(cols), np.clip(i, 0, self.n_cells - 1), axis=1).reshape(3, k, -1)
        out = ~inside
        io = i[out]
        st = self.start(io)
        sz = self.size_of(io)
        e = [model._exact_columns(st + q * sz)[list(cols)] for q in (0.0, 0.5, 1.0)]
        q0, q1, q2 = _quadratic_cells(*e)
        C[0][:, out] = q0
        C[1][:, out] = q1
        C[2][:, out] = q2
        return C

    def interpolation_error(self, model):
        k = np.unique(np.linspace(0, self.n_cells - 1, min(self.n_cells, 2048)).astype(int))
        worst = np.zeros(_NCOL)
        T = self.T.reshape(3, _NCOL, -1)
        for q in (0.25, 0.75):
            exact = model._exact_columns(self.edges[k] + q * self.size[k])
            approx = T[0][:, k] + q * (T[1][:, k] + q * T[2][:, k])
            worst = np.maximum(worst, np.abs(exact - approx).max(axis=1))
        return worst[list(_S)].max(), max(worst[3:12].max(), worst[21:26].max())


def _quad_root(H0, H1, H2):
    """Root of ``H0 + H1 f + H2 f^2`` nearest ``-H0 / H1`` (stable form)."""
    disc = H1 * H1 - 4.0 * H0 * H2
    with np.errstate(invalid="ignore", divide="ignore"):
        q = -0.5 * (H1 + np.copysign(np.sqrt(np.maximum(disc, 0.0)), H1))
        f = H0 / q
        lin = -H0 / H1
    return np.where(disc >= 0, f, lin)


def _ground_factor(h):
    """Refraction's height factor of ground heights ``h`` (m), once for constant h."""
    h = np.asarray(h, dtype=float)
    if h.ndim and h.size > 1 and h.min() == h.max():
        return np.full(h.shape, ground_factor(h.flat[0] * 1e-3))
    return ground_factor(h * 1e-3)


def _time_range(component):
    """Where a component gives data: ``valid_time_range_s`` if it has one (None:
    unbounded, e.g. an extrapolating ephemeris), else ``time_range_s``."""
    if hasattr(component, "valid_time_range_s"):
        tr = component.valid_time_range_s
    else:
        tr = getattr(component, "time_range_s", None)
    if tr is None:
        return -np.inf, np.inf
    return float(tr[0]), float(tr[1])


_PAD = 8  # values of padding per scratch row (see _Buffers.floats)


class _Buffers:
    """Scratch of one thread for the chunk kernels: a 2-D float array and an index
    array, grown on demand and reused from chunk to chunk (a fresh temporary of a
    chunk's size costs its page faults, more than the arithmetic)."""

    def __init__(self) -> None:
        self._f = np.empty((0, 0))
        self._i = np.empty(0, dtype=np.intp)
        self._named: dict = {}

    def floats(self, k: int, n: int) -> np.ndarray:
        """``(k, n)`` scratch rows (each one contiguous; the rows 64 bytes more than a
        power of two apart, so that the same offset of several rows does not fall in
        one cache set)."""
        F = self._f
        if F.shape[0] < k or F.shape[1] < n + _PAD:
            F = np.empty((max(k, F.shape[0]), max(n + _PAD, F.shape[1])))
            self._f = F
        return F[:k, :n]

    def named(self, name: str, k: int, n: int) -> np.ndarray:
        """``(k, n)`` scratch rows of their own (apart from :meth:`floats`')."""
        F = self._named.get(name)
        if F is None or F.shape[0] < k or F.shape[1] < n + _PAD:
            r0, c0 = (0, 0) if F is None else F.shape
            F = np.empty((max(k, r0), max(n + _PAD, c0)))
            self._named[name] = F
        return F[:k, :n]

    def ints(self, n: int) -> np.ndarray:
        if self._i.size < n:
            self._i = np.empty(n, dtype=np.intp)
        return self._i[:n]


@dataclass(frozen=True)
class ProductModel:
    """Physical model of a real pushbroom product (module notes).

    Parameters
    ----------
    camera : PolynomialLookAngles, TabulatedLookAngles or DetectorArrayCamera
        Body-frame line of sight per column (:mod:`pbsensor.sensor.line_of_sight`).
    platform : StateVectorEphemeris
        ECEF positions and velocities (``position_velocity(t, earth)``).
    attitude : QuaternionAttitude, PolynomialQuaternionAttitude or OrbitalYawPitchRoll
        Body -> ECEF rotation ``matrix(t)``.
    timing : AffineLineTiming or PiecewiseLineTiming
        Row -> time (:mod:`pbsensor.sensor.line_timing`).
    n_rows : int
        Image rows.
    earth : WGS84Earth
    corrections : RayCorrections
        Velocity aberration and refraction (off by default).
    attitude_correction : PolynomialAttitude, optional
        Roll/pitch/yaw polynomials in ``t`` (s, scene axis) composed in the body frame:
        ``M(t) = R_att(t) Rx(roll) Ry(pitch) Rz(yaw)``.
    epoch_utc : str, optional
        UTC of ``t = 0`` (ISO 8601).
    name : str
    """

    camera: Any
    platform: Any
    attitude: Any
    timing: Any
    n_rows: int
    earth: Any = WGS84Earth()
    corrections: RayCorrections = RayCorrections(False, False)
    attitude_correction: Optional[PolynomialAttitude] = None
    epoch_utc: Optional[str] = None
    name: str = ""
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if int(self.n_rows) != self.n_rows or self.n_rows < 1:
            raise ValueError(f"n_rows must be a positive integer, got {self.n_rows!r}")
        object.__setattr__(self, "n_rows", int(self.n_rows))

    # -- basic properties --------------------------------------------------
    @property
    def n_cols(self) -> int:
        return int(self.camera.n_cols)

    @property
    def extent_rows(self) -> int:
        return self.n_rows

    @property
    def duration_s(self) -> float:
        t = self.timing.time_s(np.array([-0.5, self.n_rows - 0.5]))
        return float(abs(t[1] - t[0]))

    def time_s(self, row):
        """Seconds on the scene's time axis of ``row``."""
        return self.timing.time_s(row)

    def replace(self, **changes: Any) -> "ProductModel":
        """A new model with some components replaced."""
        return dataclasses.replace(self, **changes)

    def with_attitude_correction(self, correction: Optional[PolynomialAttitude]) -> "ProductModel":
        """A new model whose attitude is corrected by ``correction`` (body frame)."""
        return dataclasses.replace(self, attitude_correction=correction)

    def with_corrections(self, aberration: bool, refraction: bool) -> "ProductModel":
        return dataclasses.replace(self, corrections=RayCorrections(aberration, refraction))

    def with_exact_corrections(self) -> "ProductModel":
        """The same model evaluating the corrections' closed forms at every point
        instead of their :attr:`correction_field` (slower; the field's reference)."""
        m = dataclasses.replace(self)
        m._cache["field"] = None
        return m

    # -- exact evaluation --------------------------------------------------
    def attitude_matrix(self, t):
        """``M(t)`` body -> ECEF (``t.shape + (3, 3)``), the correction included."""
        t = np.asarray(t, dtype=float)
        if isinstance(self.attitude, OrbitalYawPitchRoll):
            R = self.attitude.matrix(t, self.earth)
        else:
            R = self.attitude.matrix(t)
        if self.attitude_correction is not None:
            R = R @ self.attitude_correction.matrix(t)
        return R

    def _exact_columns(self, rows):
        rows = np.asarray(rows, dtype=float).ravel()
        t = self.timing.time_s(rows)
        P, V = self.platform.position_velocity(t, self.earth)
        M = self.attitude_matrix(t)
        E = M @ np.asarray(self.camera.chart)
        pc = np.asarray(getattr(self.camera, "perspective_center_m", (0.0, 0.0, 0.0)))
        S = P + (M @ pc if np.any(pc) else 0.0)
        out = np.empty((_NCOL, rows.size))
        out[0:3] = S.T
        for k, base in enumerate((3, 6, 9)):
            out[base : base + 3] = E[:, :, k].T
            out[12 + k] = np.einsum("ij,ij->j", out[base : base + 3], out[0:3])
        out[15:18] = V.T
        with np.errstate(invalid="ignore"):
            H = self.earth.to_geodetic(out[0:3])[2]
        out[_HK] = H * 1e-3
        out[_RL] = np.sqrt((out[0:3] ** 2).sum(axis=0)) - H
        out[_P2] = np.power(0.8540, out[_HK] - 11.0)
        out[_TA] = out[_TB] = 0.0
        if self.corrections.any:
            cref = np.full(rows.size, 0.5 * (self.n_cols - 1))
            out[_TA], out[_TB] = self._offsets_of(out, cref, np.zeros(rows.size))
        a0, b0 = self._ratio_offsets()
        out[23:26] = out[9:12] + (out[_TA] + a0) * out[3:6] + (out[_TB] + b0) * out[6:9]
        return out

    def _ratio_offsets(self):
        """``(a0, b0)`` folded into the row table's corrected boresight (``_EZT``): a
        detector-array camera's ratios are ``a0`` and ``b0 + b1 col`` (so localize adds
        ``b1 col e_across`` only); another camera of constant along-ratio ``a0`` gives
        ``(a0, 0)`` (localize adds ``b(col) e_across`` only, without a field); 0, 0
        for the others."""
        v = self._cache.get("ratio_offsets")
        if v is None:
            cam = self.camera
            if isinstance(cam, DetectorArrayCamera):
                v = (float(cam._ab[0]), float(cam._ab[1]))
            elif cam.along_is_constant:
                v = (float(cam.ratios(np.array([0.5 * (cam.n_cols - 1)]))[0][0]), 0.0)
            else:
                v = (0.0, 0.0)
            self._cache["ratio_offsets"] = v
        return v

    # -- validity and the row table ------------------------------------------
    @property
    def valid_rows(self):
        """(first, last) row where the ephemeris and the attitude give data."""
        v = self._cache.get("valid")
        if v is None:
            a0, a1 = _time_range(self.platform)
            b0, b1 = _time_range(self.attitude)
            t0, t1 = max(a0, b0), min(a1, b1)
            r = np.sort(self.timing.row_of_time(np.array([t0, t1])))
            v = (float(r[0]), float(r[1]))
            self._cache["valid"] = v
        return v

    def _breakpoint_rows(self):
        rows = [np.asarray(self.timing.breakpoint_rows, dtype=float)]
        for comp in (self.platform, self.attitude):
            bp = getattr(comp, "breakpoints_s", None)
            if bp is not None and len(bp):
                rows.append(np.asarray(self.timing.row_of_time(np.asarray(bp, float))))
        r = np.sort(np.concatenate(rows))
        return r[np.isfinite(r)]

    def _edges(self, lo, hi, bps, step):
        """Cell edges over [lo, hi]: breakpoints inside, each gap cut evenly."""
        inner = bps[(bps > lo) & (bps < hi)]
        knots = np.concatenate([[lo], inner, [hi]])
        keep = np.concatenate([[True], np.diff(knots) >= _MIN_STEP])  # merge near ones
        keep[-1] = True
        knots = knots[keep]
        if knots.size > 2 and knots[-1] - knots[-2] < _MIN_STEP:
            knots = np.delete(knots, -2)
        parts = []
        for a, b in zip(knots[:-1], knots[1:]):
            n = max(1, int(np.ceil((b - a) / step - 1e-9)))
            parts.append(a + (b - a) * np.arange(n) / n)
        parts.append([knots[-1]])
        return np.concatenate(parts)

    @property
    def table(self) -> _Table:
        tab = self._cache.get("table")
        if tab is not None:
            return tab
        n = self.n_rows
        margin = max(1024.0, 0.25 * n)
        lo, hi = -margin, n - 1 + margin
        v0, v1 = self.valid_rows
        lo, hi = max(lo, v0), min(hi, v1)
        if not hi > lo:
            lo, hi = v0, max(v1, v0 + 1.0)
        bps = self._breakpoint_rows()
        # snap the ends outward onto breakpoints (uniform cells when they are uniform)
        below = bps[(bps <= lo) & (bps >= v0)]
        above = bps[(bps >= hi) & (bps <= v1)]
        if below.size:
            lo = float(below[-1])
        if above.size:
            hi = float(above[0])
        step = 64.0
        best, best_err, stalls = None, np.inf, 0
        for _ in range(12):
            tab = _Table(self, self._edges(lo, hi, bps, step), bps)
            pos_err, dir_err = tab.interpolation_error(self)
            if not (pos_err > _POS_TOL_M or dir_err > _DIR_TOL):
                best = tab
                break
            err = max(pos_err / _POS_TOL_M, dir_err / _DIR_TOL)
            stalls = stalls + 1 if err > 0.5 * best_err else 0
            if err < best_err:
                best, best_err = tab, err
            if stalls >= 2 or step / 2.0 < _MIN_STEP:
                break
            step /= 2.0
        self._cache["table"] = best
        return best  # type: ignore[return-value]

    # -- the tabulated corrections -------------------------------------------
    def _exact_offsets(self, rows, cols, h):
        """``(da, db)``: the chart-ratio offsets of the exact corrections (the row
        table's axes, :meth:`RayCorrections.apply`) at ``(rows, cols, h)``."""
        rows = np.asarray(rows, dtype=float)
        cols = np.asarray(cols, dtype=float)
        h = np.broadcast_to(np.asarray(h, dtype=float), rows.shape)
        return self._offsets_of(self._interp(rows, _ALL), cols, h)

    def _field_target(self, rows, cols, h):
        """What the :attr:`correction_field` holds: the exact offsets less the row
        table's ``(T_a, T_b)(row)`` (the offsets at the reference column and height,
        which carry the attitude's jitter)."""
        da, db = self._exact_offsets(rows, cols, h)
        t = self._interp(np.asarray(rows, dtype=float), _T)
        return da - t[0], db - t[1]

    def _field_targets(self, rows, cols, h):
        """:meth:`_field_target` and the height offset ``dh`` (m) the field holds on
        WGS 84: the exact corrected ray's point at geodetic height h lies on the raised
        ellipsoid ``(a + h + dh, b + h + dh)``."""
        rows = np.asarray(rows, dtype=float)
        cols = np.asarray(cols, dtype=float)
        h = np.broadcast_to(np.asarray(h, dtype=float), rows.shape)
        vals = self._interp(rows, _ALL)
        g = self._directions(vals, cols, h)
        X, _ = self.earth.intersect(vals[0:3], g, h)  # exact: height step or Newton
        da, db = self._offsets_of(vals, cols, h, g)
        t = self._interp(rows, _T)
        return da - t[0], db - t[1], _raised_height(self.earth, X, h) - h

    def _offsets_of(self, vals, cols, h, g=None):
        """:meth:`_exact_offsets` from the per-row quantities ``vals`` (``g``: their
        geometric directions, :meth:`_directions`, if already at hand)."""
        if g is None:
            g = self._directions(vals, cols, h)
        E = np.stack([vals[3:6], vals[6:9], vals[9:12]], axis=-1).transpose(1, 0, 2)
        k = np.linalg.solve(E, g.T[:, :, None])[:, :, 0]  # g = k0 e_al + k1 e_ac + k2 e_z
        a, b = self.camera.ratios(cols)
        return k[:, 0] / k[:, 2] - a, k[:, 1] / k[:, 2] - b

    @property
    def pixel_angle_rad(self) -> float:
        """Smallest angle a pixel subtends from the camera (along or across, at
        sample points of the image, h = 0): the unit of the field's bound."""
        v = self._cache.get("pixel_angle")
        if v is None:
            rr = np.linspace(0.0, self.n_rows - 2.0, 5) if self.n_rows > 1 else np.zeros(1)
            cc = np.linspace(0.0, self.n_cols - 2.0, 5) if self.n_cols > 1 else np.zeros(1)
            R, Cc = (g.ravel() for g in np.meshgrid(rr, cc, indexing="ij"))
            rows = np.concatenate([R, R + 1.0, R])
            cols = np.concatenate([Cc, Cc, Cc + 1.0])
            vals = self._interp(rows, _ALL)
            d = self._directions(vals, cols, 0.0 * rows)
            X, _ = self.earth.intersect(vals[0:3], d, 0.0)
            m = R.size
            rng = np.sqrt(((X[:, :m] - vals[0:3, :m]) ** 2).sum(axis=0))
            steps = [
                np.sqrt(((X[:, k * m : (k + 1) * m] - X[:, :m]) ** 2).sum(axis=0)) for k in (1, 2)
            ]
            v = float(np.nanmin(np.minimum(steps[0], steps[1]) / rng))
            self._cache["pixel_angle"] = v
        return v

    @property
    def correction_field(self) -> Optional[CorrectionField]:
        """The corrections as a :class:`CorrectionField` over the image (+5 %) and
        heights -1 to 10 km, bound ``_FIELD_TOL_PX`` pixel (None: corrections off, or
        no polynomial meets the bound: the exact formulas are then used everywhere)."""
        if "field" in self._cache:
            return self._cache["field"]
        field_ = None
        if self.corrections.any:
            v0, v1 = self.valid_rows
            mr, mc = _FIELD_MARGIN * self.n_rows, _FIELD_MARGIN * self.n_cols
            box = (
                (max(-mr, v0 + 1e-3), min(self.n_rows - 1 + mr, v1 - 1e-3)),
                (-mc, self.n_cols - 1 + mc),
                _FIELD_H_M,
            )
            tol = _FIELD_TOL_PX * self.pixel_angle_rad
            wgs84 = isinstance(self.earth, WGS84Earth)
            target = self._field_targets if wgs84 else self._field_target
            if box[0][1] > box[0][0] and np.isfinite(tol) and tol > 0:
                for deg in _FIELD_DEGREES:
                    f = CorrectionField.fit(
                        target,
                        box,
                        deg,
                        0.1 * tol,
                        prune_h=0.1 * _FIELD_TOL_H_M,
                        degrees_h=_FIELD_DEGREES_H,
                    )
                    if f.bound_rad <= tol:
                        field_ = f
                        break
            if field_ is not None and field_.has_height and not field_.bound_h_m <= _FIELD_TOL_H_M:
                # the height offset misses its bound: the height step of the intersection
                field_ = CorrectionField(
                    field_.box,
                    field_.terms_a,
                    field_.terms_b,
                    error_rad=field_.error_rad,
                    slack_rad=field_.slack_rad,
                )
        self._cache["field"] = field_
        return field_

    def _flag_out_of_range(self, rows, status):
        v0, v1 = self.valid_rows
        with np.errstate(invalid="ignore"):
            out = ~((rows >= v0) & (rows <= v1))
        status[out & (status != Status.INVALID_INPUT)] = Status.OUT_OF_RANGE

    def _flag_ok_out_of_range(self, rows, st):
        """:meth:`_flag_out_of_range` on the points of status 0 (``rows`` may hold
        anything elsewhere), after one check of the extremes."""
        v0, v1 = self.valid_rows
        if not (rows.min() >= v0 and rows.max() <= v1):
            ok = st == 0
            sub = np.zeros(int(ok.sum()), dtype=np.int8)
            self._flag_out_of_range(rows[ok], sub)
            st[ok] = sub

    def _interp(self, rows, cols):
        tab = self.table
        i, f = tab.locate(rows)
        C = tab.coeffs(self, i, cols)
        out = C[2]
        out *= f
        out += C[1]
        out *= f
        out += C[0]
        return out

    # -- rays ----------------------------------------------------------------
    def ray(
        self, row: ArrayLike, col: ArrayLike, *, exact: bool = False, h: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera centre and unit geometric ray direction of image points.

        The corrections (if on) depend weakly on the ground height ``h``.
        Returns ``S``, ``u`` of shape ``broadcast.shape + (3,)``.
        """
        row, col, hh = np.broadcast_arrays(
            np.asarray(row, float), np.asarray(col, float), np.asarray(h, float)
        )
        shape = row.shape
        r, c, hf = row.ravel(), col.ravel(), hh.ravel()
        vals = self._exact_columns(r) if exact else self._interp(r, _ALL)
        d = self._directions(vals, c, hf)
        d /= np.sqrt((d * d).sum(axis=0))
        return vals[0:3].T.reshape(shape + (3,)), d.T.reshape(shape + (3,))

    def _directions(self, vals, c, h, cor=15):
        """Geometric ray directions from interpolated columns ``vals`` (S, the axes
        in rows 0-11, V, H, R_loc, p2 from row ``cor``)."""
        a, b = self.camera.ratios(c)
        d = a * vals[3:6]
        d += vals[9:12]
        d += b * vals[6:9]
        if self.corrections.any:
            d /= np.sqrt((d * d).sum(axis=0))
            B = _ground_factor(h) if self.corrections.refraction else None
            d = self.corrections.apply(
                vals[0:3], vals[cor : cor + 3], vals[cor + 3], vals[cor + 4], vals[cor + 5], d, h, B
            )
        return d

    # -- localize ------------------------------------------------------------
    def localize(
        self,
        row: ArrayLike,
        col: ArrayLike,
        h: ArrayLike = 0.0,
        *,
        dem: Any = None,
        geoid: Any = None,
        return_status: bool = False,
        errcheck: bool = False,
        workers: Optional[int] = None,
    ) -> tuple:
        """(row, col, h) -> (lon_deg, lat_deg), NaN + status where it fails.

        ``workers``: threads for the chunks (default ``PBSENSOR_NUM_THREADS`` or the
        cores available); the result does not depend on it.

        With ``dem`` (a raster path, a :class:`~pbsensor.sensor.terrain.DemGrid` or a
        sampler; ``h`` left out) the point is the first intersection of the line of
        sight with the terrain and the result is ``lon_deg, lat_deg, h``
        (:func:`pbsensor.sensor.terrain.localize_on_dem`; ``geoid`` as there).
        """
        if dem is not None:
            return localize_dem_option(
                self,
                row,
                col,
                h,
                dem,
                geoid=geoid,
                return_status=return_status,
                errcheck=errcheck,
                workers=workers,
            )
        (r, c, hh), shape, scalar = flatten(row, col, h)
        n = r.size
        lon = np.empty(n)
        lat = np.empty(n)
        status = np.zeros(n, dtype=np.int8)

        def kernel(sl, buffers):
            self._localize_chunk(r[sl], c[sl], hh[sl], lon[sl], lat[sl], status[sl], buffers)

        if n:
            self._prepare(n=n)
        run_chunks(kernel, n, self._chunk(False), scratch=_Buffers, workers=workers)
        return finish((lon, lat), status, shape, scalar, return_status, errcheck, "localize")

    @staticmethod
    def _finite_subset(kernel, inputs, outputs, st_out, *extra):
        """``kernel`` on the finite points of a chunk (``extra``: its other arguments,
        the thread's scratch buffers last, so that the fast paths still take them);
        INVALID_INPUT and NaN for the others."""
        good = np.isfinite(inputs[0]) & np.isfinite(inputs[1]) & np.isfinite(inputs[2])
        st_out[~good] = Status.INVALID_INPUT
        for o in outputs:
            o[~good] = np.nan
        if good.any():
            sub = [np.empty(int(good.sum())) for _ in outputs]
            st = np.zeros(int(good.sum()), dtype=np.int8)
            kernel(*(a[good] for a in inputs), *sub, st, *extra)
            for o, v in zip(outputs, sub):
                o[good] = v
            st_out[good] = st

    def _localize_chunk(self, r, c, h, lon_out, lat_out, st_out, buffers=None):
        field_ = self.correction_field if self.corrections.any else None
        if (field_ is not None or not self.corrections.any) and buffers is not None and r.size:
            jit = self._kernels()
            if jit is not None and self._near_reference() is not None:
                if self._localize_compiled(jit, r, c, h, lon_out, lat_out, st_out, field_):
                    return
            # the extremes: the finiteness check and every range test of the fast path
            ext = (r.min(), r.max(), c.min(), c.max(), h.min(), h.max())
            if all(abs(float(v)) < 1e300 for v in ext):  # (False for NaN, inf)
                if self._localize_fast(r, c, h, lon_out, lat_out, st_out, field_, buffers, ext):
                    return
        if not all_finite(r.sum() + c.sum() + h.sum(), r, c, h):
            self._finite_subset(
                self._localize_chunk, (r, c, h), (lon_out, lat_out), st_out, buffers
            )
            return
        out = None  # the points outside the field's box
        dh = None  # the field's height offsets
        if self.corrections.any and field_ is None:
            vals = self._interp(r, _LOC_COR)
            d = self._directions(vals, c, h, cor=12)
        else:
            vals = self._interp(r, _LOC if field_ is None else _LOC_F)
            a, b = self.camera.ratios(c)
            if field_ is not None:
                wh = field_.has_height and isinstance(self.earth, WGS84Earth)
                if field_.all_inside(r, c, h):
                    da, db, *dhs = field_(r, c, h, with_h=wh)
                else:
                    out = ~field_.inside(r, c, h)
                    da, db, *dhs = field_(*field_.clip(r, c, h), with_h=wh)
                dh = dhs[0] if dhs else None
                # (T_a, T_b)(row) and the camera's (a0, b0) are in the boresight column
                a0, b0 = self._ratio_offsets()
                a = a + da - a0
                b = b + db - b0
            d = a * vals[3:6]
            d += vals[9:12]
            d += b * vals[6:9]
            if out is not None and out.any():  # outside the field's box: exact
                vo = self._interp(r[out], _LOC_COR)
                d[:, out] = self._directions(vo, c[out], h[out], cor=12)
        if dh is not None:  # in the box: the raised ellipsoid of h + dh alone
            inb = np.ones(r.shape, dtype=bool) if out is None else ~out
            X = np.empty_like(d)
            st = np.zeros(r.shape, dtype=np.int8)
            X[:, inb], st[inb] = self.earth.intersect(
                vals[0:3, inb], d[:, inb], (h + dh)[inb], raised=True
            )
            X[:, ~inb], st[~inb] = self.earth.intersect(vals[0:3, ~inb], d[:, ~inb], h[~inb])
        else:
            X, st = self.earth.intersect(vals[0:3], d, h)
        self.earth.surface_lonlat_deg(X, h, out=(lon_out, lat_out))
        self._localize_status(r, float(r.min()), float(r.max()), st, lon_out, lat_out, st_out)

    def _localize_status(self, r, rmin, rmax, st, lon_out, lat_out, st_out):
        """The status of localized points into ``st_out``: ``st`` (the intersection's),
        ``MISSED_EARTH`` where the longitude came out NaN, ``OUT_OF_RANGE`` for rows
        outside the data span (``rmin``, ``rmax``: the extremes of ``r``); NaN lon, lat
        wherever it is not 0."""
        if st.any() or not np.isfinite(lon_out.sum()):
            st[~np.isfinite(lon_out) & (st == 0)] = Status.MISSED_EARTH
            self._flag_out_of_range(r, st)
            lon_out[st != 0] = np.nan
            lat_out[st != 0] = np.nan
        else:
            v0, v1 = self.valid_rows
            if rmin < v0 or rmax > v1:
                self._flag_out_of_range(r, st)
                lon_out[st != 0] = np.nan
                lat_out[st != 0] = np.nan
        st_out[:] = st

    def _prepare(self, project: bool = False, n: int = 0) -> None:
        """Build the lazily cached tables the chunk kernels read (row table, correction
        field and its bounds, near reference, first guess) before the threads share
        them; load the compiled kernels for a call of ``n`` points, if large enough."""
        _ = self.table
        _ = self.valid_rows
        field_ = self.correction_field if self.corrections.any else None
        if field_ is not None:
            _ = field_.lipschitz_max
            _ = self.pixel_angle_rad
            self._t_slope()
        self._near_reference()
        if self._kernels(n) is not None:  # the compiled kernels' inputs
            cam = self._localize_camera(field_ is not None)
            if cam is not None:
                self._packed_table(cam[5])
            if field_ is not None:
                self._field_box()
            self._compiled_reference()
        if project:
            _ = self.initial_projection
            self._valid_cells()
            self._s_move()
            if self._project_kernels() is not None:
                self._packed_project()
                self.initial_projection.compiled_params()
                if field_ is not None:
                    _ = field_.box

    def _chunk(self, project: bool) -> int:
        """Points per chunk: ``_CHUNK`` for the fast paths (fewer Python calls per
        point), ``_GENERAL_CHUNK`` for the general code (its temporaries stay small)."""
        field_ = self.correction_field if self.corrections.any else None
        fast = field_ is not None or not self.corrections.any
        if project:
            fast = fast and (
                self._project_kernels() is not None or self._project_fast_applies(field_)
            )
        return _CHUNK if fast else _GENERAL_CHUNK

    def _project_fast_applies(self, field_: Optional[CorrectionField]) -> bool:
        """Whether :meth:`_project_fast` takes a chunk (WGS 84; a camera of constant
        along-ratio, or a curved one without the field)."""
        return isinstance(self.earth, WGS84Earth) and (
            self.camera.along_is_constant or field_ is None
        )

    def _along_slope_max(self) -> float:
        """An upper bound of ``|d a / d col|`` (rad per column), ``a`` the camera's
        along-ratio, over the columns from half an image before the first to half an
        image past the last (the differences of every column there, with a margin of
        a half for their curvature).  Cached."""
        v = self._cache.get("along_slope")
        if v is None:
            n = self.camera.n_cols
            cols = np.arange(-(n // 2), n + n // 2 + 1, dtype=float)
            a = self.camera.along_ratio(cols)
            v = 1.5 * float(np.abs(np.diff(a)).max())
            self._cache["along_slope"] = v
        return v

    def _locate_into(self, rows, buffers, n, rmin, rmax):
        """``(f, ii)``: fractions (scratch row 0) and cells of ``rows`` in a non-uniform
        row table (``rmin``, ``rmax``: their extremes), or None when some row lies
        outside it (:meth:`_localize_fast` locates a uniform table's rows itself)."""
        tab = self.table
        if tab.near_step > 0.0:
            if not (tab.lo <= rmin and rmax < tab.hi):
                return None
            F = buffers.floats(2, n)
            f, u = F[0], F[1]
            ii = tab.locate_near(rows, buffers.ints(n), u)
            # (rows - start(i)) / size(i), as locate
            np.take(tab.edges, ii, out=u, mode="wrap")
            np.subtract(rows, u, out=f)
            np.take(tab.inv_size, ii, out=u, mode="wrap")
            f *= u
            return f, ii
        i, f = tab.locate(rows)
        if not (i.min() >= 0 and i.max() < tab.n_cells):
            return None
        F = buffers.floats(1, n)
        np.copyto(F[0], f)
        return F[0], i

    def _gather_into(self, ii, f, cols, outs, tmp):
        """Row-table columns ``cols`` at the cells ``ii`` (all inside the table) and
        fractions ``f``, into ``outs`` (the same arithmetic as :meth:`_interp`)."""
        T = self.table.T
        # the cells are checked: mode="wrap" changes nothing, numpy's cheapest bounds
        for c, o in zip(cols, outs):
            np.take(T[2 * _NCOL + c], ii, out=o, mode="wrap")
            o *= f
            np.take(T[_NCOL + c], ii, out=tmp, mode="wrap")
            o += tmp
            o *= f
            np.take(T[c], ii, out=tmp, mode="wrap")
            o += tmp

    def _ratios_into(self, c, a_out, b_out):
        """The camera's ratios of the columns ``c`` into ``a_out``, ``b_out``."""
        cam = self.camera
        if isinstance(cam, DetectorArrayCamera):
            a0, b0, b1 = cam._ab
            a_out[...] = a0
            np.multiply(c, b1, out=b_out)
            b_out += b0
        else:
            a, b = cam.ratios(c)
            np.copyto(a_out, a)
            np.copyto(b_out, b)

    def _compiled_camera(self):
        """The camera's ``compiled_camera()``, contiguous.  Cached."""
        got = self._cache.get("compiled_camera")
        if got is None:
            kind, P, Tc = self.camera.compiled_camera()
            got = (int(kind), np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(Tc))
            self._cache["compiled_camera"] = got
        return got

    def _near_reference(self):
        """(lon_deg, lat_deg) of the image centre at h = 0
        (:func:`~pbsensor.sensor.model.near_reference`)."""
        return near_reference(self, 0.5 * (self.n_rows - 1), 0.5 * (self.n_cols - 1))

    def _localize_fast(self, r, c, h, lon_out, lat_out, st_out, field_, buffers, ext):
        """:meth:`_localize_chunk` in scratch buffers for the usual case: every row in
        the row table and (with the tabulated corrections) every point in the field's
        box; False (nothing written) otherwise.  ``ext``: the extremes of ``r``, ``c``,
        ``h`` (finite)."""
        n = r.size
        rmin, rmax, cmin, cmax, hmin, hmax = (float(v) for v in ext)
        if field_ is not None:
            (r0, r1), (c0, c1), (h0, h1) = field_.box
            if not (r0 <= rmin and rmax <= r1 and c0 <= cmin and cmax <= c1):
                return False
            if not (h0 <= hmin and hmax <= h1):
                return False
        near = self._near_reference()
        tab = self.table
        if tab.uniform:
            # (r - lo) / step is monotone in r: the extremes' cells bound every cell
            if not (
                np.floor((rmin - tab.lo) * tab.inv_step) >= 0
                and np.floor((rmax - tab.lo) * tab.inv_step) < tab.n_cells
            ):
                return False
            F = buffers.floats(2, n)
            f = F[0]
            np.subtract(r, tab.lo, out=f)
            f *= tab.inv_step
            np.floor(f, out=F[1])
            ii = buffers.ints(n)
            np.copyto(ii, F[1], casting="unsafe")
            f -= F[1]
        else:
            loc = self._locate_into(r, buffers, n, rmin, rmax)
            if loc is None:
                return False
            f, ii = loc
        hk = hmin if hmin == hmax else h  # one height: a scalar for the kernels below
        # the raised ellipsoid's heights (the field's height offset added): no height
        # step in the intersection (:class:`CorrectionField`)
        hr = None
        if field_ is not None and field_.has_height and isinstance(self.earth, WGS84Earth):
            hr = buffers.named("raised", 1, n)[0]
        F = buffers.floats(21, n)
        tmp = F[1]
        S, EX, EY, D = F[2:5], F[5:8], F[8:11], F[11:14]
        A, B = F[14], F[15]
        if isinstance(self.camera, DetectorArrayCamera):
            # d = e_z + (T_a + a0 + da) e_along + (T_b + b0 + b1 col + db) e_across, the
            # constant ratios in the table's boresight (_EZT): d = EZT + da e_along +
            # (b1 col + db) e_across, e_along only for da (~1e-6): linear in the cell
            # (its quadratic term is < 1e-9: 1e-15 rad)
            self._gather_into(ii, f, _S + _EY + _EZT, list(S) + list(EY) + list(D), tmp)
            b1 = self.camera._ab[2]
            if field_ is not None:
                # db + b1 col, the camera's term as one of the field's
                self._field_into(field_, r, c, hk, A, B, buffers, (hmin, hmax), hr, lin_b=(0.0, b1))
                Tm = self.table.T
                for k in range(3):
                    np.take(Tm[_NCOL + _EX[k]], ii, out=EX[k], mode="wrap")
                    EX[k] *= f
                    np.take(Tm[_EX[k]], ii, out=tmp, mode="wrap")
                    EX[k] += tmp
                    EX[k] *= A
                    D[k] += EX[k]
            else:
                np.multiply(c, b1, out=B)
            for k in range(3):
                np.multiply(B, EY[k], out=tmp)
                D[k] += tmp
            return self._localize_finish(
                r, hk, near, S, D, lon_out, lat_out, st_out, F, ext, hr, field_
            )
        cam = self.camera
        if field_ is None and cam.along_is_constant:
            # the constant along-ratio in the table's boresight (_EZT, as for the
            # detector array): d = EZT + b e_across, no e_along
            self._gather_into(ii, f, _S + _EY + _EZT, list(S) + list(EY) + list(D), tmp)
            self._ratios_into(c, F[0], B)  # (the fractions are no longer needed)
            for k in range(3):
                np.multiply(B, EY[k], out=tmp)
                D[k] += tmp
            return self._localize_finish(
                r, hk, near, S, D, lon_out, lat_out, st_out, F, ext, hr, field_
            )
        self._gather_into(
            ii, f, _S + _EX + _EY + (_EZ if field_ is None else _EZT), list(F[2:14]), tmp
        )
        if field_ is not None:
            self._field_into(field_, r, c, hk, A, B, buffers, (hmin, hmax), hr)
            # (T_a, T_b)(row) and the camera's constant a0 are in the boresight column
            a, b = F[0], F[1]  # the fractions are no longer needed
            self._ratios_into(c, a, b)
            a -= self._ratio_offsets()[0]
            A += a
            B += b
        else:
            self._ratios_into(c, A, B)
        for k in range(3):  # d = e_z + a e_along + b e_across
            np.multiply(A, EX[k], out=tmp)
            D[k] += tmp
            np.multiply(B, EY[k], out=tmp)
            D[k] += tmp
        return self._localize_finish(
            r, hk, near, S, D, lon_out, lat_out, st_out, F, ext, hr, field_
        )

    def _kernels(self, n=0):
        """The compiled kernels (:mod:`pbsensor.sensor._compiled`) when they apply (numba
        installed and not turned off, WGS 84), else None.  ``n``: the points of the
        call, which loads them when large enough (:meth:`_prepare`); the chunk kernels
        (``n = 0``) take them when loaded."""
        if type(self.earth) is not WGS84Earth:
            return None
        return kernels(n)

    def _packed_table(self, e0):
        """The row table's S, ``e0`` (the boresight column, ``_EZ`` or ``_EZT``),
        e_across and e_along cell by cell, ``(n_cells, 36)`` (C0 of the 12 columns,
        then C1, C2: a cell's values on 5 cache lines, for the compiled kernels'
        point-by-point gathers), and the table's locator arrays.  Cached."""
        key = ("packed", e0)
        got = self._cache.get(key)
        if got is None:
            got = self._cell_major(_S + (e0, e0 + 1, e0 + 2) + _EY + _EX, inverse_step=True)
            self._cache[key] = got
        return got

    def _cell_major(self, cols, inverse_step):
        """The row table's columns ``cols`` cell by cell (C0 of every column, then C1,
        C2) for the compiled kernels, and its locator: ``(locator, lo, step, lut,
        ustep)`` (``LOC_UNIFORM``, ``LOC_NEAR`` or ``LOC_LUT`` of :mod:`._compiled`; a
        uniform table's step or its mean step if near-uniform, or its inverse as the
        kernel takes it) and
        the edges and inverse sizes of the cells (placeholders when uniform)."""
        tab = self.table
        T = np.ascontiguousarray(tab.T[[k * _NCOL + c for k in range(3) for c in cols]].T)
        if tab.uniform:
            step = tab.inv_step if inverse_step else tab.step
            loc = (LOC_UNIFORM, tab.lo, step, np.zeros(1, dtype=np.intp), 1.0)
            return T, loc, np.zeros(1), np.zeros(1)
        lut = np.ascontiguousarray(tab.lut, dtype=np.intp)
        if tab.near_step > 0.0:
            step = 1.0 / tab.near_step if inverse_step else tab.near_step
            loc = (LOC_NEAR, tab.lo, step, lut, tab.ustep)
        else:
            loc = (LOC_LUT, tab.lo, 1.0, lut, tab.ustep)
        edges = np.ascontiguousarray(tab.edges, dtype=float)
        return T, loc, edges, np.ascontiguousarray(tab.inv_size, dtype=float)

    def _compiled_reference(self):
        """The near reference for the compiled kernels
        (:func:`~pbsensor.sensor._compiled.reference_array`)."""
        return reference_array(self._cache)

    def _localize_compiled(self, jit, r, c, h, lon_out, lat_out, st_out, field_):
        """:meth:`_localize_chunk` by one compiled kernel
        (:func:`~pbsensor.sensor._kernels_numba.localize_product`: the camera, the
        field, the gathers, the intersection, the angles and the statuses, block by
        block); the points it leaves (rows outside the table, points outside the
        field's box, inputs not finite, rays it does not trust) take the general code.
        False (nothing written) when it does not apply: a camera without
        ``compiled_camera``, or with the field heights not finite or outside its box
        (the field's plan is made for the chunk's range of heights)."""
        cam = self._localize_camera(field_ is not None)
        if cam is None:
            return False
        kind, P, Tc, a_off, use_a, e0 = cam
        raised = False
        if field_ is not None:
            hmin, hmax = float(h.min()), float(h.max())
            h0, h1 = field_.box[2]
            if not (h0 <= hmin and hmax <= h1):  # (False for NaN)
                return False
            raised = field_.has_height
            M, C, c0, prm = field_.compiled_plan((hmin, hmax), with_h=raised)
            box = self._field_box()
        else:
            M, C, c0, prm, box = _NO_FIELD
        T, (locator, lo, inv_step, lut, ustep), edges, inv_size = self._packed_table(e0)
        earth = cast(WGS84Earth, self.earth)
        v0, v1 = self.valid_rows
        n_fb = jit.localize_product(
            r,
            c,
            h,
            kind,
            P,
            Tc,
            a_off,
            field_ is not None,
            M,
            C,
            c0,
            prm,
            box,
            raised,
            T,
            locator,
            lo,
            inv_step,
            self.table.n_cells,
            lut,
            ustep,
            edges,
            inv_size,
            use_a,
            v0,
            v1,
            earth.semi_major_axis_m,
            earth.semi_minor_axis_m,
            earth.e2,
            self._compiled_reference(),
            lon_out,
            lat_out,
            st_out,
        )
        if n_fb:  # the general code for those
            k = np.flatnonzero(st_out == FALLBACK)
            lo_k, la_k, st_k = np.empty(k.size), np.empty(k.size), np.zeros(k.size, np.int8)
            self._localize_chunk(r[k], c[k], h[k], lo_k, la_k, st_k)
            lon_out[k], lat_out[k], st_out[k] = lo_k, la_k, st_k
        return True

    def _localize_camera(self, with_field: bool) -> Optional[tuple]:
        """The camera as :func:`~pbsensor.sensor._kernels_numba.localize_product` takes
        it: ``(kind, P, Tc, a_off, use_a, e0)``, its ``compiled_camera()`` (a detector
        array's as ``b = b1 col``: its constant ratios are in the table's boresight),
        the along-ratio folded into the boresight, whether the ray takes ``a e_along``
        and the boresight's column (``_EZT``: with the constant ratios and ``(T_a,
        T_b)(row)``; ``_EZ`` for a curved line without the field); None for a camera
        without ``compiled_camera``.  Cached."""
        key = ("localize_camera", with_field)
        if key in self._cache:
            return self._cache[key]
        cam = self.camera
        got = None
        if isinstance(cam, DetectorArrayCamera):
            P = np.array([0.0, 0.0, float(cam._ab[2])])
            got = (0, P, np.zeros((1, 1)), 0.0, with_field, _EZT[0])
        elif hasattr(cam, "compiled_camera"):
            kind, P, Tc = self._compiled_camera()
            if with_field:
                got = (kind, P, Tc, self._ratio_offsets()[0], True, _EZT[0])
            elif cam.along_is_constant:
                got = (kind, P, Tc, 0.0, False, _EZT[0])
            else:
                got = (kind, P, Tc, 0.0, True, _EZ[0])
        self._cache[key] = got
        return got

    def _field_box(self) -> np.ndarray:
        """The correction field's box as ``(r0, r1, c0, c1, h0, h1)``.  Cached."""
        got = self._cache.get("field_box")
        if got is None:
            box = cast(CorrectionField, self.correction_field).box
            got = np.array([v for pair in box for v in pair], dtype=float)
            self._cache["field_box"] = got
        return got

    @staticmethod
    def _field_into(field_, r, c, hk, A, B, buffers, h_range, hr, lin_b=None):
        """The field's ratio offsets at (r, c, hk) into ``A``, ``B`` (and its height
        offset into ``hr``, if not None), in the thread's named scratch rows."""
        field_.evaluate_into(
            r,
            c,
            hk,
            A,
            B,
            lambda k, m: buffers.named("field", k, m),
            h_range=h_range,
            lin_b=lin_b,
            out_h=hr,
        )

    def _localize_finish(
        self, r, hk, near, S, D, lon_out, lat_out, st_out, F, ext, hr=None, field_=None
    ):
        """The rays ``S + u D`` onto the surface at the heights ``hk``: lon, lat and
        the status (scratch rows 5-8 of ``F``); True.  ``hr``: the field's height
        offsets (``field_``'s), to which ``hk`` is added here: the rays then meet the
        raised ellipsoid of those heights alone."""
        rmin, rmax, _, _, hmin, hmax = (float(v) for v in ext)
        if isinstance(self.earth, WGS84Earth):
            # scratch: the rows free by now (the fractions, the axes, the ratios)
            work = [F[0], F[1]] + list(F[5:11]) + list(F[14:20])
            if hr is not None:
                hr += hk
                dm = cast(CorrectionField, field_).h_offset_max_m
                X, st, filled = self.earth.intersect(
                    S,
                    D,
                    hr,
                    out=S,
                    h_range=(hmin - dm, hmax + dm),
                    work=work,
                    sin2_out=F[20],
                    raised=True,
                )
            else:
                X, st, filled = self.earth.intersect(
                    S, D, hk, out=S, h_range=(hmin, hmax), work=work, sin2_out=F[20]
                )
            sin2 = F[20] if filled else None
        else:
            X, st = self.earth.intersect(S, D, hk, out=S)
        if near is not None and isinstance(self.earth, WGS84Earth):
            self.earth.surface_lonlat_deg_near(
                X,
                hk,
                near[0],
                near[1],
                out=(lon_out, lat_out),
                work=list(F[5:9]),
                h_absmax=max(abs(hmin), abs(hmax)),
                sin2=sin2,
            )
        elif near is not None:
            self.earth.surface_lonlat_deg_near(
                X, hk, near[0], near[1], out=(lon_out, lat_out), work=list(F[5:9])
            )
        else:
            self.earth.surface_lonlat_deg(X, hk, out=(lon_out, lat_out))
        self._localize_status(r, rmin, rmax, st, lon_out, lat_out, st_out)
        return True

    # -- project -------------------------------------------------------------
    @property
    def initial_projection(self):
        p0 = self._cache.get("p0")
        if p0 is None:
            p0 = _InitialProjection(self)
            self._cache["p0"] = p0
        return p0

    def project(
        self,
        lon_deg: ArrayLike,
        lat_deg: ArrayLike,
        h: ArrayLike = 0.0,
        *,
        return_status: bool = False,
        errcheck: bool = False,
        tol_px: float = 1e-6,
        max_iter: int = 30,
        workers: Optional[int] = None,
    ) -> tuple:
        """(lon_deg, lat_deg, h) -> (row, col), NaN + status where it fails
        (``workers`` as in :meth:`localize`)."""
        (lo_, la_, hh), shape, scalar = flatten(lon_deg, lat_deg, h)
        n = lo_.size
        row = np.empty(n)
        col = np.empty(n)
        status = np.zeros(n, dtype=np.int8)

        def kernel(sl, buffers):
            self._project_chunk(
                lo_[sl], la_[sl], hh[sl], row[sl], col[sl], status[sl], tol_px, max_iter, buffers
            )

        if n:
            self._prepare(project=True, n=n)
        run_chunks(kernel, n, self._chunk(True), scratch=_Buffers, workers=workers)
        return finish((row, col), status, shape, scalar, return_status, errcheck, "project")

    def _valid_cells(self):
        vc = self._cache.get("valid_cells")
        if vc is None:
            tab = self.table
            v0, v1 = self.valid_rows
            big = 1e9  # rows: "unbounded" for an unbounded span
            i0, _ = tab.locate(np.array([max(v0, -big) + 1e-9]))
            i1, _ = tab.locate(np.array([min(v1, big) - 1e-9]))
            vc = (int(i0[0]), int(i1[0]))
            self._cache["valid_cells"] = vc
        return vc

    def _solve_cells(self, X, i, C, a, tol_px, max_iter, cols, da=None, db=None, keep_g=None):
        """Cells and fractions where ``X`` (3, m) lies in the view of the camera.

        ``keep_g`` (a list) receives the chart components ``G`` (3 axes, 3 coefficients,
        m) of the final cells when every point solved in its starting cell.
        ``i`` are the starting cells and ``C`` their coefficients ``(3, len(cols), m)``
        (updated in place when a point moves to another cell).  Returns ``(i, f, gy,
        gz, code)``: ``gy``, ``gz`` the across and boresight components of ``X - S`` in
        the chart frame, ``code`` 0 (converged), ``NOT_CONVERGED`` or ``OUT_OF_RANGE``
        (the solution lies outside the data span).  ``da``, ``db`` (per point, optional)
        offset the camera's ratios (the tabulated corrections): the target along-ratio
        is ``a(col) + da`` with ``col`` the column of the across-ratio ``gy / gz - db``.
        """
        tab = self.table
        cam = self.camera
        curved = not cam.along_is_constant
        m = i.size
        i = i.copy()
        f_out = np.zeros(m)
        gy_out = np.full(m, np.nan)
        gz_out = np.full(m, np.nan)
        code = np.full(m, Status.NOT_CONVERGED, dtype=np.int8)
        c_lo, c_hi = self._valid_cells()
        a = np.broadcast_to(np.asarray(a, dtype=float), (m,)).copy()
        prev = np.full(m, np.iinfo(np.intp).min)
        act = None  # None: every point
        Xa, ia, Ca = X, i, C
        for _ in range(max_iter):
            # G[axis][coef] = e_axis . X - q_axis, the quadratics of the chart
            # components of X - S in the cell (one einsum: 3x faster than the sums)
            G = np.einsum("jakm,km->ajm", Ca[:, 3:12].reshape(3, 3, 3, -1), Xa)
            G -= Ca[:, 12:15].transpose(1, 0, 2)
            Gx, Gy, Gz = G[0], G[1], G[2]
            aa = a if act is None else a[act]
            if curved and da is not None:
                da_act = da if act is None else da[act]
                db_act = db if act is None else db[act]
            for _k in range(8 if curved else 1):
                H = Gx - aa * Gz
                f = _quad_root(H[0], H[1], H[2])
                if not curved:
                    break
                fc = np.clip(f, 0.0, 1.0)
                gy = Gy[0] + fc * (Gy[1] + fc * Gy[2])
                gz = Gz[0] + fc * (Gz[1] + fc * Gz[2])
                with np.errstate(invalid="ignore", divide="ignore"):
                    if da is None:
                        a_new = cam.along_ratio(cam.col_of_across(gy / gz))
                    else:
                        a_new = cam.along_ratio(cam.col_of_across(gy / gz - db_act)) + da_act
                moved = np.abs(a_new - aa)
                aa = a_new
                if not np.any(moved > 1e-15):
                    break
            eps = (1e-3 * tol_px) * tab.inv_size_of(ia)
            done = (f >= -eps) & (f <= 1.0 + eps)
            if act is None and done.all():  # the usual case: every root in its cell
                np.clip(f, 0.0, 1.0, out=f_out)
                gy_out = Gy[2] * f_out
                gy_out += Gy[1]
                gy_out *= f_out
                gy_out += Gy[0]
                gz_out = Gz[2] * f_out
                gz_out += Gz[1]
                gz_out *= f_out
                gz_out += Gz[0]
                code[:] = 0
                if keep_g is not None:  # the cells did not change: their G, for the caller
                    keep_g.append(G)
                break
            nan = ~np.isfinite(f)
            step = np.where(nan, 0, np.clip(np.floor(f), -1e7, 1e7)).astype(np.intp)
            new_i = np.clip(ia + step, c_lo, c_hi)
            rest = ~done & ~nan
            stuck = rest & (new_i == ia)  # the root lies beyond the data span
            # a point bouncing between two neighbouring cells sits on their edge
            pa = prev if act is None else prev[act]
            bounce = rest & ~stuck & (new_i == pa)
            fin = done | bounce
            fd = np.where(done, np.clip(f, 0.0, 1.0), np.where(f > 1.0, 1.0, 0.0))
            k = np.flatnonzero(fin) if act is None else act[fin]
            if k.size:
                fk = fd[fin]
                i[k] = ia[fin]
                f_out[k] = fk
                gy_out[k] = Gy[0][fin] + fk * (Gy[1][fin] + fk * Gy[2][fin])
                gz_out[k] = Gz[0][fin] + fk * (Gz[1][fin] + fk * Gz[2][fin])
                code[k] = 0
            idx = np.arange(m) if act is None else act
            code[idx[stuck | nan]] = Status.OUT_OF_RANGE
            if act is None:
                a = aa
                prev = ia.copy()
            else:
                a[act] = aa
                prev[act] = ia
            keep = rest & ~stuck & ~bounce
            act = idx[keep]
            if act.size == 0:
                break
            ia = new_i[keep]
            Ca = tab.coeffs(self, ia, cols)
            C[:, :, act] = Ca
            Xa = X[:, act]
        return i, f_out, gy_out, gz_out, code

    def _project_chunk(self, lon, lat, h, row_out, col_out, st_out, tol_px, max_iter, buffers=None):
        if not all_finite(lon.sum() + lat.sum() + h.sum(), lon, lat, h):
            self._finite_subset(
                self._project_chunk,
                (lon, lat, h),
                (row_out, col_out),
                st_out,
                tol_px,
                max_iter,
                buffers,
            )
            return
        if buffers is not None:
            field_ = self.correction_field if self.corrections.any else None
            if field_ is not None or not self.corrections.any:
                jit = self._project_kernels()
                if jit is not None:
                    self._project_compiled(
                        jit,
                        lon,
                        lat,
                        h,
                        row_out,
                        col_out,
                        st_out,
                        field_,
                        buffers,
                        tol_px,
                        max_iter,
                    )
                    return
                rest = self._project_fast(
                    lon, lat, h, row_out, col_out, st_out, field_, buffers, tol_px
                )
                if rest is None:
                    return
                if rest is not False:
                    # the points the fast path left: again from the row of their root
                    # (most lie in the next cell), then the general path
                    k, rg, cg = rest
                    ro, co, so = np.empty(k.size), np.empty(k.size), np.empty(k.size, np.int8)
                    part = (lon[k], lat[k], h[k])
                    again = self._project_fast(
                        *part, ro, co, so, field_, _Buffers(), tol_px, guess=(rg, cg)
                    )
                    if again is not None:
                        j = again[0]
                        r2, c2, s2 = np.empty(j.size), np.empty(j.size), np.empty(j.size, np.int8)
                        self._project_chunk(
                            part[0][j], part[1][j], part[2][j], r2, c2, s2, tol_px, max_iter
                        )
                        ro[j], co[j], so[j] = r2, c2, s2
                    row_out[k], col_out[k], st_out[k] = ro, co, so
                    return
        tab = self.table
        cam = self.camera
        corr = self.corrections
        up = None
        if isinstance(self.earth, WGS84Earth):  # the normal comes with X, no inversion
            up = np.empty((3, lon.size))
            X = self.earth.to_cartesian(lon, lat, h, normal_out=up)
        else:
            X = self.earth.to_cartesian(lon, lat, h)
        field_ = self.correction_field if corr.any else None
        if field_ is None:
            r0 = self.initial_projection(lon, lat, h)
        else:
            r0, c0 = self.initial_projection.row_col(lon, lat, h)
        c_lo, c_hi = self._valid_cells()
        i, f = tab.locate(r0)
        i = np.clip(i, c_lo, c_hi)
        a0 = cam.ratios(np.array([0.5 * (cam.n_cols - 1)]))[0][0]
        db = None
        if not corr.any:
            C = tab.coeffs(self, i, _PRJ)
            i, f, gy, gz, code = self._solve_cells(X, i, C, a0, tol_px, max_iter, _PRJ)
        elif field_ is None:
            C = tab.coeffs(self, i, _ALL)
            i, f, gy, gz, code = self._project_corrected(X, h, i, f, C, a0, tol_px, max_iter)
        else:
            C = tab.coeffs(self, i, _PRJ_F)
            i, f, gy, gz, code, db = self._project_field(
                X, h, i, f, C, a0, tol_px, max_iter, field_, c0
            )
        row = tab.row(i, f)
        with np.errstate(invalid="ignore", divide="ignore"):
            col = cam.col_of_across(gy / gz if db is None else gy / gz - db)
        st = code.astype(np.int8)
        # the ray must reach X from the camera's side: boresight component > 0, and
        # enter the surface at X (not leave it on the far side)
        fS = f[None, :]
        S = C[0, 0:3] + fS * (C[1, 0:3] + fS * C[2, 0:3])
        if up is None:
            up = self.earth.up(X)
        facing = ((X - S) * up).sum(axis=0)
        st[(st == 0) & ~(gz > 0)] = Status.BEHIND_SENSOR
        st[(st == 0) & (facing > 0)] = Status.OCCLUDED
        ok = st == 0
        if ok.any():
            sub = np.zeros(int(ok.sum()), dtype=np.int8)
            self._flag_out_of_range(row[ok], sub)
            st[ok] = sub
        bad = st != 0
        row[bad] = np.nan
        col[bad] = np.nan
        row_out[:] = row
        col_out[:] = col
        st_out[:] = st

    def _project_kernels(self):
        """The compiled kernels when they apply to :meth:`project` (:meth:`_kernels`,
        a camera they know and a valid cell), else None."""
        jit = self._kernels()
        if jit is None or not hasattr(self.camera, "compiled_camera"):
            return None
        c_lo, c_hi = self._valid_cells()
        if min(c_hi, self.table.n_cells - 1) < max(c_lo, 0):
            return None
        return jit

    def _packed_project(self):
        """The row table's columns for the compiled project
        (``_kernels_numba.PROJECT_WGS84``): S, e_along, e_across, e_z, q_along,
        q_across, q_z, T_a, T_b cell by cell, ``(n_cells, 51)`` (C0 of the 17 columns,
        then C1, C2); the camera's ``compiled_camera()``; the valid cells.  Cached."""
        got = self._cache.get("packed_project")
        if got is None:
            tab = self.table
            cols = _S + _EX + _EY + _EZ + (_QX, _QY, _QZ, _TA, _TB)
            T, loc, edges, inv_size = self._cell_major(cols, inverse_step=False)
            c_lo, c_hi = self._valid_cells()
            cells = (max(c_lo, 0), min(c_hi, tab.n_cells - 1))
            got = (T, loc, edges, inv_size, cells, self._compiled_camera())
            self._cache["packed_project"] = got
        return got

    def _project_compiled(
        self, jit, lon, lat, h, row_out, col_out, st_out, field_, buffers, tol_px, max_iter
    ):
        """:meth:`_project_fast` by the compiled kernels: the ground points and the
        first guesses (``project_ground``), then the solve in the row table
        (``PROJECT_WGS84``); with the correction field two passes, its offsets where
        the first guess lies, then where the first pass's answer does (the field
        changes by ~1e-6 px per pixel: the second pass is the last, and a point whose
        answer it moves so far that a third one would still move it by 0.1 ``tol_px``
        takes the general path).  The points the kernels leave take the general
        code."""
        n = lon.size
        earth = cast(WGS84Earth, self.earth)
        F = buffers.floats(8, n)
        G = F[:6]
        X, Y, Z, U0, U1, U2, r0, c0 = F
        jit.project_ground(
            lon,
            lat,
            h,
            earth.semi_major_axis_m,
            earth.e2,
            self._compiled_reference(),
            self.initial_projection.compiled_params(),
            X,
            Y,
            Z,
            U0,
            U1,
            U2,
            r0,
            c0,
        )
        T, loc, edges, inv_size, (c_lo, c_hi), (kind, P, Tc) = self._packed_project()
        locator, lo, step, lut, ustep = loc
        curved = not self.camera.along_is_constant
        st = np.zeros(n, dtype=np.int8)
        s_move = self._s_move()

        def solve(DA, DB, use_off, K):
            return jit.PROJECT_WGS84[kind, curved](
                G, r0, c0, DA, DB, use_off, T, locator, lo, step, lut,
                ustep, edges, inv_size, c_lo, c_hi, kind, P, Tc, curved, s_move, tol_px,
                max_iter, row_out, col_out, st, K,
            )  # fmt: skip

        if field_ is None:
            n_fb = solve(r0, c0, False, F[:4])
        else:
            (br0, br1), (bc0, bc1), (bh0, bh1) = field_.box
            box = np.array([br0, br1, bc0, bc1, bh0, bh1], dtype=float)
            hmin, hmax = float(h.min()), float(h.max())
            hr = (min(max(hmin, bh0), bh1), min(max(hmax, bh0), bh1))
            unit = 1.0 / self.pixel_angle_rad  # px per rad
            slope = field_.lipschitz_max * unit  # px of offset per px moved
            # the first pass's offsets only need to be close: the second pass's check
            # takes their error times the slope; a coarser term budget for them
            coarse = min(_COARSE_FIELD_PX / unit, 0.025 * tol_px / max(slope * unit, 1e-300))
            slack = coarse if coarse > field_.slack_rad else None
            W = buffers.named("project_field", 8, n)
            DA, DB, DA2, DB2 = W[0], W[1], W[2], W[3]
            lin = np.zeros(3)
            _compiled_field(jit, field_, r0, c0, h, hr, False, slack, box, lin, DA, DB, None)
            K = W[4:8]
            solve(DA, DB, True, K)
            # the second pass, where the first put the point
            _compiled_field(
                jit, field_, row_out, col_out, h, hr, False, None, box, lin, DA2, DB2, None
            )
            st1 = st.copy()
            n_fb = jit.PROJECT_UPDATE[kind](
                row_out,
                col_out,
                st,
                K,
                DA,
                DB,
                DA2,
                DB2,
                kind,
                P,
                Tc,
                box,
                h,
                slope,
                tol_px,
                curved,
            )
            if n_fb:
                # those the second pass moved out of their cell (or too far): solved
                # again from there with the offsets there, by the kernel (the general
                # code costs ~1 ms a call), then checked as in project_update
                k = np.flatnonzero((st == FALLBACK) & (st1 == 0))
                if k.size:
                    r1, c1 = row_out[k], col_out[k]
                    rk, ck = np.empty(k.size), np.empty(k.size)
                    sk = np.zeros(k.size, dtype=np.int8)
                    jit.PROJECT_WGS84[kind, curved](
                        G[:, k], r1, c1, DA2[k], DB2[k], True, T, locator, lo, step, lut,
                        ustep, edges, inv_size, c_lo, c_hi, kind, P, Tc, curved, s_move,
                        tol_px, max_iter, rk, ck, sk, np.empty((4, k.size)),
                    )  # fmt: skip
                    hk = h[k]
                    with np.errstate(invalid="ignore"):
                        fine = (slope * (np.abs(rk - r1) + np.abs(ck - c1)) < 0.1 * tol_px) & (
                            (sk != 0) | field_.inside(rk, ck, hk)
                        )
                    sk[~fine] = FALLBACK
                    row_out[k], col_out[k], st[k] = rk, ck, sk
                    n_fb = int(np.count_nonzero(st == FALLBACK))
        self._flag_ok_out_of_range(row_out, st)
        if n_fb:  # the general code for those
            k = np.flatnonzero(st == FALLBACK)
            r_k, c_k, s_k = np.empty(k.size), np.empty(k.size), np.zeros(k.size, np.int8)
            self._project_chunk(lon[k], lat[k], h[k], r_k, c_k, s_k, tol_px, max_iter)
            row_out[k], col_out[k], st[k] = r_k, c_k, s_k
        bad = st != 0
        if bad.any():
            row_out[bad] = np.nan
            col_out[bad] = np.nan
        st_out[:] = st

    def _project_fast(
        self, lon, lat, h, row_out, col_out, st_out, field_, buffers, tol_px, guess=None
    ):
        """:meth:`_project_chunk` in scratch buffers for a camera of constant
        along-ratio on WGS84, with the tabulated corrections or none: the root of the
        first guess's cell (:meth:`_solve_cells`' closed form), then with the field the
        offsets at that point and one Newton step on the same quadratic (the second pass
        of :meth:`_project_field`).  Returns None when every point is done, else the
        indices of the points to hand to the general path (whose root lies in another
        cell, which leave the field's box or need more passes) with better first
        guesses of their rows and columns, or False (nothing written) when the fast
        path does not apply.  ``guess``: the first guesses (rows, columns) to start
        from instead of :attr:`initial_projection`'s."""
        cam = self.camera
        if not self._project_fast_applies(field_):
            return False
        # a curved line (along-ratio a(col)): the first pass solves for a at the first
        # guess's column (the offset da of the field's passes), then Newton steps take
        # it to a at the column found (:meth:`_solve_cells`' fixed point; below)
        curved = not cam.along_is_constant
        earth = self.earth
        tab = self.table
        n = lon.size
        near = self._near_reference()
        p0 = self.initial_projection
        c_lo, c_hi = self._valid_cells()
        lo_cell, hi_cell = max(c_lo, 0), min(c_hi, tab.n_cells - 1)
        if hi_cell < lo_cell:
            return False
        F = buffers.floats(45, n)
        X, UP = F[0:3], F[3:6]
        if near is not None:
            earth.to_cartesian_near(
                lon, lat, h, near[0], near[1], out=X, work=list(F[6:13]), normal_out=UP
            )
        else:
            earth.to_cartesian(lon, lat, h, out=X, normal_out=UP)
        r0, c0 = F[6], F[7]
        if guess is None:
            p0.row_col_into(lon, lat, h, r0, c0, list(F[8:14]), full_col=curved)
        else:
            np.copyto(r0, guess[0])
            np.copyto(c0, guess[1])
        # the first guess's cell (clipped to the valid cells) and fraction
        f0 = F[8]
        ii = buffers.ints(n)
        if tab.uniform:
            fi = F[9]
            np.subtract(r0, tab.lo, out=f0)
            f0 *= tab.inv_step
            np.floor(f0, out=fi)
            np.clip(fi, lo_cell, hi_cell, out=fi)
            if not fi.min() >= lo_cell:  # a NaN first guess (clip keeps NaN): the
                return False  # general path, since "wrap" would loop on its index
            np.copyto(ii, fi, casting="unsafe")
            f0 -= fi
        else:
            if tab.near_step > 0.0:
                # the guesses clipped to the valid cells' span: the cells of locate,
                # clipped (row = hi: the cell n_cells, clipped too)
                rc = F[9]
                np.clip(r0, tab.edges[lo_cell], tab.edges[hi_cell + 1], out=rc)
                if not rc.min() >= tab.edges[lo_cell]:  # NaN: the general path
                    return False
                tab.locate_near(rc, ii, F[10])
                np.clip(ii, lo_cell, hi_cell, out=ii)
            else:
                i_, _ = tab.locate(r0)
                np.clip(i_, lo_cell, hi_cell, out=ii)
            # the cells' starts, sizes and inverse sizes (start(ii), size_of(ii),
            # inv_size_of(ii)), kept for the rows and steps below
            S0, SZ, IS = buffers.named("cells", 3, n)
            np.take(tab.edges, ii, out=S0, mode="wrap")
            np.take(tab.size, ii, out=SZ, mode="wrap")
            np.take(tab.inv_size, ii, out=IS, mode="wrap")
            np.subtract(r0, S0, out=f0)
            f0 *= IS
        Tm = tab.T
        tmp, tmp2 = F[10], F[11]
        # G[axis][k]: coefficient k of e_axis . X - q_axis in the cell (as _solve_cells)
        G = [[F[12 + 3 * ax + k] for k in range(3)] for ax in range(3)]
        for ax, (ecols, qcol) in enumerate(((_EX, _QX), (_EY, _QY), (_EZ, _QZ))):
            for k in range(3):
                g = G[ax][k]
                base = k * _NCOL
                # ii is clipped into the table: mode="wrap" changes nothing
                np.take(Tm[base + qcol], ii, out=g, mode="wrap")
                np.negative(g, out=g)
                for cc in range(3):
                    np.take(Tm[base + ecols[cc]], ii, out=tmp, mode="wrap")
                    tmp *= X[cc]
                    g += tmp
        Gx, Gy, Gz = G
        a0 = float(cam.ratios(np.array([0.5 * (cam.n_cols - 1)]))[0][0])
        H0, H1, H2, f1 = F[21], F[22], F[23], F[24]
        da, db = F[25], F[26]
        gy, gz = F[27], F[28]
        rows, cols = F[29], F[30]
        TA, TB = F[31:34], F[34:37]
        fc, hc = F[37], F[38]
        na, nb = F[39], F[40]

        def fw(k, m):
            return buffers.named("field", k, m)

        def target_quadratic(offset):
            """H_k = Gx_k - (a0 + offset) Gz_k (offset None: a0)."""
            for Hk, gx, gzk in zip((H0, H1, H2), Gx, Gz):
                np.multiply(gzk, -a0, out=Hk)
                if offset is not None:
                    np.multiply(gzk, offset, out=tmp)
                    Hk -= tmp
                Hk += gx

        def at(Q, f, out):
            np.multiply(Q[2], f, out=out)
            out += Q[1]
            out *= f
            out += Q[0]
            return out

        def row_of(f, out):
            if tab.uniform:
                np.add(ii, f, out=out)
                out *= tab.step
                out += tab.lo
            else:
                np.multiply(f, SZ, out=out)
                out += S0
            return out

        def col_of(db_, out):
            np.divide(gy, gz, out=out)
            if db_ is not None:
                out -= db_
            if isinstance(cam, DetectorArrayCamera):
                _, b0, b1 = cam._ab
                out -= b0
                out *= 1.0 / b1
            else:
                np.copyto(out, cam.col_of_across(out))
            return out

        h_ext = (float(h.min()), float(h.max())) if field_ is not None and n else (0.0, 0.0)

        def offsets(f, rows_, cols_, oa, ob, slack=None):
            """The ratio offsets at (rows_, cols_, h): the field (clipped to its box)
            plus (T_a, T_b) at the fraction f of the cell (None: the cell's start)."""
            hh, hr = h, h_ext
            (r0_, r1_), (c0_, c1_), (h0_, h1_) = field_.box
            if not (
                rows_.min() >= r0_
                and rows_.max() <= r1_
                and cols_.min() >= c0_
                and cols_.max() <= c1_
                and h0_ <= h_ext[0]
                and h_ext[1] <= h1_
            ):
                np.clip(rows_, r0_, r1_, out=rows_)
                np.clip(cols_, c0_, c1_, out=cols_)
                hh = np.clip(h, h0_, h1_, out=hc)
                hr = (min(max(h_ext[0], h0_), h1_), min(max(h_ext[1], h0_), h1_))
            field_.evaluate_into(rows_, cols_, hh, oa, ob, fw, slack=slack, h_range=hr)
            if f is None:
                oa += TA[0]
                ob += TB[0]
            else:
                oa += at(TA, f, tmp)
                ob += at(TB, f, tmp)

        if field_ is not None:
            for k in range(3):
                np.take(Tm[k * _NCOL + _TA], ii, out=TA[k], mode="wrap")
                np.take(Tm[k * _NCOL + _TB], ii, out=TB[k], mode="wrap")
            np.clip(f0, 0.0, 1.0, out=fc)
            np.copyto(cols, c0)
            # the first pass's offsets only need to be close: the second pass, at the
            # point it gives, moves it by their error times the offsets' slope (px per
            # px), and its check below sends the points whose move may exceed 0.1
            # tol_px to the general path.  The first pass gets a quarter of that
            # allowance (at most _COARSE_FIELD_PX): the field with a coarser term
            # budget and (T_a, T_b) at the cell's start
            unit = 1.0 / self.pixel_angle_rad
            slope = (field_.lipschitz_max + self._t_slope()) * unit  # px per px
            t_start = self._t_slope() * self._max_cell_rows()  # rad, T at the start
            coarse = min(_COARSE_FIELD_PX / unit, 0.025 * tol_px / (slope * unit) - t_start)
            if coarse > field_.slack_rad:
                offsets(None, row_of(fc, rows), cols, da, db, slack=coarse)
            else:
                offsets(fc, row_of(fc, rows), cols, da, db)
            target_quadratic(da)
        elif curved:
            with np.errstate(invalid="ignore"):
                mid_col = 0.5 * (cam.n_cols - 1)
                np.subtract(cam.along_ratio(np.nan_to_num(c0, nan=mid_col)), a0, out=da)
            target_quadratic(da)
        else:
            target_quadratic(None)
        # the root of the cell's quadratic nearest -H0 / H1 (_quad_root)
        disc, q = tmp, tmp2
        np.multiply(H0, H2, out=disc)
        disc *= -4.0
        np.multiply(H1, H1, out=q)
        disc += q
        no_root = ~(disc >= 0)
        np.maximum(disc, 0.0, out=disc)
        np.sqrt(disc, out=disc)
        np.copysign(disc, H1, out=disc)
        np.add(H1, disc, out=q)
        q *= -0.5
        with np.errstate(invalid="ignore", divide="ignore"):
            np.divide(H0, q, out=f1)
            if no_root.any():
                f1[no_root] = -H0[no_root] / H1[no_root]
        eps = (1e-3 * tol_px) * (tab.inv_step if tab.uniform else IS)
        bad = ~((f1 >= -eps) & (f1 <= 1.0 + eps))  # another cell (or NaN): general path
        miss = np.flatnonzero(bad & np.isfinite(f1))
        if miss.size:
            # the root lies in another cell (the first guess was off by more than the
            # cell): once more in the cell of that root, for those points only (the
            # offsets of the first pass stay: they change by ~1e-6 px per pixel)
            step = np.clip(np.floor(f1[miss]), -1e7, 1e7).astype(np.intp)
            ni = np.clip(ii[miss] + step, lo_cell, hi_cell)
            ii[miss] = ni
            if not tab.uniform:
                S0[miss] = tab.edges.take(ni)
                SZ[miss] = tab.size.take(ni)
                IS[miss] = tab.inv_size.take(ni)
            # in scratch rows of their own: X, the new cell's Gx and Gz (for H), one
            # coefficient at a time, a temporary and the target
            nm = miss.size
            MB = buffers.named("miss", 12, nm)
            Xm, GXm, GZm, g, t, am = MB[0:3], MB[3:6], MB[6:9], MB[9], MB[10], MB[11]
            for cc in range(3):
                np.take(X[cc], miss, out=Xm[cc])
            for ax, (ecols, qcol) in enumerate(((_EX, _QX), (_EY, _QY), (_EZ, _QZ))):
                for k in range(3):
                    base = k * _NCOL
                    gk = GXm[k] if ax == 0 else GZm[k] if ax == 2 else g
                    np.take(Tm[base + qcol], ni, out=gk)
                    np.negative(gk, out=gk)
                    for cc in range(3):
                        np.take(Tm[base + ecols[cc]], ni, out=t)
                        t *= Xm[cc]
                        gk += t
                    G[ax][k][miss] = gk
            if field_ is not None:
                for k in range(3):
                    TA[k][miss] = Tm[k * _NCOL + _TA].take(ni)
                    TB[k][miss] = Tm[k * _NCOL + _TB].take(ni)
            if field_ is not None or curved:
                np.take(da, miss, out=am)
                am += a0
            else:
                am[...] = a0
            Hm = []
            for k in range(3):  # H = Gx - a Gz, over the new cell's Gx (in place)
                np.multiply(GZm[k], am, out=t)
                GXm[k] -= t
                Hm.append(GXm[k])
            H0[miss], H1[miss], H2[miss] = Hm
            fm = _quad_root(*Hm)
            f1[miss] = fm
            em = (1e-3 * tol_px) * tab.inv_size_of(ni)
            bad[miss] = ~((fm >= -em) & (fm <= 1.0 + em))
        miss = np.flatnonzero(bad)
        if miss.size:  # the row of the root there: the next guess
            with np.errstate(invalid="ignore"):
                rg = tab.row(ii[miss], f1[miss])
            rg = np.where(np.isfinite(rg), rg, r0[miss])
        np.clip(f1, 0.0, 1.0, out=f1)
        at(Gy, f1, gy)
        at(Gz, f1, gz)
        f = f1
        dbf = None
        col_done = False  # (the curved line's passes leave the column in col_out)
        if field_ is not None:
            with np.errstate(invalid="ignore", divide="ignore"):
                col_of(db, cols)
            offsets(f1, row_of(f1, rows), cols, na, nb)
            # the second pass: the point moves by the change of the offsets (px)
            unit = 1.0 / self.pixel_angle_rad
            dd = F[41]
            np.subtract(na, da, out=dd)
            np.abs(dd, out=tmp)
            np.subtract(nb, db, out=tmp2)
            np.abs(tmp2, out=tmp2)
            np.maximum(tmp, tmp2, out=tmp)
            tmp *= (unit * field_.lipschitz_max + unit * self._t_slope()) * unit
            bad |= ~(tmp < 0.1 * tol_px)  # not done after this pass
            # one Newton step on the cell's quadratic for the new target a0 + na:
            # H_new(f) = H(f) - (na - da) Gz(f), and its slope is H's to ~1e-9
            # (relative; the step is < 1e-3 px: 1e-12 px)
            at((H0, H1, H2), f1, tmp)  # H(f1)
            dd *= gz
            tmp -= dd
            np.multiply(H2, f1, out=tmp2)
            tmp2 *= 2.0
            tmp2 += H1  # H'(f1)
            with np.errstate(invalid="ignore", divide="ignore"):
                tmp /= tmp2
            f = fc
            np.subtract(f1, tmp, out=f)
            bad |= self._past_cell(f, ii)
            at(Gy, f, gy)
            at(Gz, f, gz)
            dbf = nb
        elif curved:
            # the fixed point on the along-ratio (:meth:`_solve_cells`'), by Newton
            # steps on the cell's quadratic for the target a(col) at the column found:
            # H_new(f) = H(f) - (a(col) - a0 - da) Gz(f).  A pass moves the point by the
            # change of a (~1e-2 px from the first guess's column); what is left after
            # it is a's change over the column's move, at most the line's slope times
            # that move: done when that is below 0.1 tol_px for every point (and the
            # Newton step below 1e-3 px: its own error is then ~1e-12 px), else the
            # points still moving go to the general path
            unit = 1.0 / self.pixel_angle_rad
            slope_px = self._along_slope_max() * unit  # px of row per px of column
            rows_px = SZ if not tab.uniform else tab.step
            dd, left, ca = F[41], F[42], F[43]
            f = fc
            np.copyto(f, f1)
            with np.errstate(invalid="ignore", divide="ignore"):
                col_of(None, col_out)
            for _ in range(4):
                np.copyto(ca, col_out)  # the column of the target
                with np.errstate(invalid="ignore", divide="ignore"):
                    np.subtract(cam.along_ratio(ca), a0, out=na)
                np.subtract(na, da, out=dd)
                at((H0, H1, H2), f, tmp)  # H_new(f)
                np.multiply(dd, gz, out=tmp2)
                tmp -= tmp2
                np.multiply(H2, f, out=tmp2)  # H_new'(f) = H'(f) - dd Gz'(f)
                tmp2 *= 2.0
                tmp2 += H1
                np.multiply(Gz[2], f, out=hc)
                hc *= 2.0
                hc += Gz[1]
                hc *= dd
                tmp2 -= hc
                with np.errstate(invalid="ignore", divide="ignore"):
                    tmp /= tmp2
                f -= tmp
                np.abs(tmp, out=tmp)
                tmp *= rows_px  # px: the step
                at(Gy, f, gy)
                at(Gz, f, gz)
                with np.errstate(invalid="ignore", divide="ignore"):
                    col_of(None, col_out)
                np.subtract(col_out, ca, out=left)
                np.abs(left, out=left)
                left *= slope_px  # px: a's change since its target, bounded
                np.maximum(left, tmp * (0.1 * tol_px / 1e-3), out=left)
                if left.max() < 0.1 * tol_px:  # (False with a NaN)
                    break
            bad |= ~(left < 0.1 * tol_px)
            bad |= self._past_cell(f, ii)
            col_done = True
        row_of(f, row_out)
        if not col_done:
            with np.errstate(invalid="ignore", divide="ignore"):
                col_of(dbf, col_out)
        if field_ is not None:
            bad |= ~field_.inside(row_out, col_out, h)  # outside the box: exact corrections
        st = np.zeros(n, dtype=np.int8)
        # the ray must reach X from the camera's side: boresight component > 0, and
        # enter the surface at X (not leave it on the far side)
        # (X - S) . up with S at the cell's start: off by less than the cell's move
        # of S; the points within that margin of 0 take S at their row
        facing = F[44]  # (not F[24]: the fraction f1, still f without the field)
        for k in range(3):
            np.take(Tm[_S[k]], ii, out=tmp, mode="wrap")
            np.subtract(X[k], tmp, out=tmp)
            tmp *= UP[k]
            if k == 0:
                np.copyto(facing, tmp)
            else:
                facing += tmp
        np.abs(facing, out=tmp)
        near0 = np.flatnonzero(tmp <= self._s_move())
        if near0.size:
            Sx = self._interp(tab.row(ii[near0], f[near0]), _S)
            facing[near0] = ((X[:, near0] - Sx) * UP[:, near0]).sum(axis=0)
        st[~(gz > 0)] = Status.BEHIND_SENSOR
        st[(st == 0) & (facing > 0)] = Status.OCCLUDED
        self._flag_ok_out_of_range(row_out, st)
        if st.any():
            row_out[st != 0] = np.nan
            col_out[st != 0] = np.nan
        st_out[:] = st
        if bad.any():
            kk = np.flatnonzero(bad)
            rows_k = row_out[kk].copy()
            if miss.size:
                rows_k[np.searchsorted(kk, miss)] = rg
            rows_k = np.where(np.isfinite(rows_k), rows_k, r0[kk])
            return kk, rows_k, c0[kk].copy()
        return None

    def _project_field(self, X, h, i, f, C, a0, tol_px, max_iter, field_, c0):
        """The corrected projection with the tabulated corrections: solve for the
        observed ratios ``a(col) + da``, ``b + db`` of the geometric direction, the
        offsets ``(T_a, T_b)(row) + field(row, col, h)`` taken where the last pass left
        the point (they change by ~1e-5 px per pixel moved: two passes converge);
        points ending outside the field's box take the exact path
        (:meth:`_project_corrected`).  ``C`` holds the columns ``_PRJ_F``."""
        tab = self.table
        cam = self.camera
        m = X.shape[1]
        unit = 1.0 / self.pixel_angle_rad  # px per rad (the smallest pixel: an upper bound)
        # a point moving by 1 px changes the field by at most `lip` px (~1e-7)
        lip = unit * field_.lipschitz_max

        def offsets(Cs, fs, rows, cols, hs):
            if field_.all_inside(rows, cols, hs):
                pa, pb = field_(rows, cols, hs)
            else:
                pa, pb = field_(*field_.clip(rows, cols, hs))
            pa += Cs[0, 15] + fs * (Cs[1, 15] + fs * Cs[2, 15])
            pb += Cs[0, 16] + fs * (Cs[1, 16] + fs * Cs[2, 16])
            return pa, pb

        f = np.clip(f, 0.0, 1.0)
        if not np.isfinite(c0).all():
            c0 = np.where(np.isfinite(c0), c0, 0.5 * (cam.n_cols - 1))
        da, db = offsets(C, f, tab.row(i, f), c0, h)
        kept: list = []
        i, f, gy, gz, code = self._solve_cells(
            X, i, C, a0 + da, tol_px, max_iter, _PRJ_F, da, db, keep_g=kept
        )

        def solve_subset(k):
            """:meth:`_solve_cells` again for the points ``k``, written back in place
            (their cells' coefficients in ``C`` too)."""
            Ck = C[:, :, k]
            res = self._solve_cells(
                X[:, k], i[k], Ck, a0 + da[k], tol_px, max_iter, _PRJ_F, da[k], db[k]
            )
            C[:, :, k] = Ck
            i[k], f[k], gy[k], gz[k], code[k] = res

        act = None  # None: every point
        newton = True
        for _ in range(max_iter):
            sel = slice(None) if act is None else act
            fs = f[sel]
            rows = tab.row(i[sel], fs)
            with np.errstate(invalid="ignore", divide="ignore"):
                cols = cam.col_of_across(gy[sel] / gz[sel] - db[sel])
            ok = code[sel] == 0
            Cs = C if act is None else C[:, :, act]
            na, nb = offsets(
                Cs, np.where(ok, fs, 0.0), np.where(ok, rows, 0.0), np.where(ok, cols, 0.0), h[sel]
            )
            # the next pass moves the point by the change of the offsets (px)
            moved = np.maximum(np.abs(na - da[sel]), np.abs(nb - db[sel])) * unit
            da[sel] = na
            db[sel] = nb
            go = ok & (moved > 0.1 * tol_px)
            idx = np.arange(m) if act is None else act
            act = idx[go]
            if act.size == 0:
                break
            # T(row) is exact in the cell: only the field's change moves the point again
            last = (lip + unit * self._t_slope()) * moved[go] < 0.1 * tol_px
            if newton and cam.along_is_constant:
                # first pass: the point moves by <~0.01 px: one Newton step on the
                # cell's quadratic for the new target (its error ~1e-12 px) instead of
                # a new solve; the points it takes out of their cell are solved again
                newton = False
                if act.size > m // 2:  # most points: step them all (no gathers)
                    act = np.arange(m)
                    last = np.ones(m, dtype=bool)
                    last[idx[go]] = (lip + unit * self._t_slope()) * moved[go] < 0.1 * tol_px
                    Ca, Xa = C, X
                else:
                    Ca, Xa = C[:, :, act], X[:, act]
                if kept and act.size == m:
                    G = kept[0]
                else:
                    G = np.einsum("jakm,km->ajm", Ca[:, 3:12].reshape(3, 3, 3, -1), Xa)
                    G -= Ca[:, 12:15].transpose(1, 0, 2)
                fa = f[act]
                ta = a0 + da[act]
                H0 = G[0][0] - ta * G[2][0]
                H1 = G[0][1] - ta * G[2][1]
                H2 = G[0][2] - ta * G[2][2]
                with np.errstate(invalid="ignore", divide="ignore"):
                    f2 = fa - (H0 + fa * (H1 + fa * H2)) / (H1 + 2.0 * fa * H2)
                stay = (f2 >= 0.0) & (f2 <= 1.0) & (code[act] == 0)
                gy2 = G[1][0] + f2 * (G[1][1] + f2 * G[1][2])
                gz2 = G[2][0] + f2 * (G[2][1] + f2 * G[2][2])
                k = act[stay]
                f[k], gy[k], gz[k] = f2[stay], gy2[stay], gz2[stay]
                if not stay.all():
                    solve_subset(act[~stay & (code[act] == 0)])
                if last.all():
                    break
                if act.size == m:
                    act = None
                continue  # the next pass checks every point that moved
            if act.size > m // 2:  # most points: iterate them all (no gathers)
                act = None
                i, f, gy, gz, code = self._solve_cells(
                    X, i, C, a0 + da, tol_px, max_iter, _PRJ_F, da, db
                )
                if last.all():
                    break
                continue
            solve_subset(act)
            if last.all():
                break
        # outside the box (or h outside its heights): the exact corrections
        rows = tab.row(i, f)
        with np.errstate(invalid="ignore", divide="ignore"):
            cols = cam.col_of_across(gy / gz - db)
        ok = code == 0
        if ok.all() and field_.all_inside(rows, cols, h):
            return i, f, gy, gz, code, db
        out = ok & ~field_.inside(rows, cols, h)
        if out.any():
            k = np.flatnonzero(out)
            Co = tab.coeffs(self, i[k], _ALL)
            ik, fk, yk, zk, ck = self._project_corrected(
                X[:, k], h[k], i[k], f[k], Co, a0, tol_px, max_iter
            )
            C[:, :, k] = tab.coeffs(self, ik, _PRJ_F)
            i[k], f[k], gy[k], gz[k], code[k] = ik, fk, yk, zk, ck
            db[k] = 0.0
        return i, f, gy, gz, code, db

    def _s_move(self) -> float:
        """An upper bound (m) on how far the camera centre moves within a row-table
        cell (``|C1| + |C2|`` per axis), with a 1 m margin."""
        v = self._cache.get("s_move")
        if v is None:
            T = self.table.T.reshape(3, _NCOL, -1)
            m = (np.abs(T[1][list(_S)]) + np.abs(T[2][list(_S)])).max(axis=1)
            v = float(np.sqrt((m * m).sum())) + 1.0 if self.table.n_cells else np.inf
            self._cache["s_move"] = v
        return v

    def _past_cell(self, f, ii):
        """Where a Newton step left the cell ``ii`` at the fraction ``f`` too far to
        take its quadratic: beyond ``_CELL_OVERSHOOT`` of a cell, or past an edge that
        is a breakpoint (a kink of the per-row quantities), or NaN."""
        far = ~((f >= -_CELL_OVERSHOOT) & (f <= 1.0 + _CELL_OVERSHOOT))
        kink = self.table.kink
        if kink is not None:
            k = np.flatnonzero(~far & ((f < 0.0) | (f > 1.0)))
            if k.size:
                edge = ii[k] + (f[k] > 1.0)
                far[k[kink[edge]]] = True
        return far

    def _max_cell_rows(self) -> float:
        """The longest cell of the row table (rows)."""
        v = self._cache.get("max_cell_rows")
        if v is None:
            tab = self.table
            v = float(1.0 / tab.inv_size.min()) if tab.n_cells else 0.0
            self._cache["max_cell_rows"] = v
        return v

    def _t_slope(self) -> float:
        """Largest ``|d(T_a, T_b)/d row|`` of the row table (rad per row)."""
        v = self._cache.get("t_slope")
        if v is None:
            T = self.table.T.reshape(3, _NCOL, -1)
            c1 = np.abs(T[1][[_TA, _TB]]) + 2.0 * np.abs(T[2][[_TA, _TB]])
            v = float((c1 * self.table.inv_size[None, :]).max()) if self.table.n_cells else 0.0
            self._cache["t_slope"] = v
        return v

    def _project_corrected(self, X, h, i, f, C, a0, tol_px, max_iter):
        """The corrected projection: the fixed point on the apparent ground point."""
        tab = self.table
        corr = self.corrections
        m = X.shape[1]
        B = _ground_factor(h) if corr.refraction else None
        rows = tab.row(i, f)
        code = np.zeros(m, dtype=np.int8)
        gy = np.full(m, np.nan)
        gz = np.full(m, np.nan)
        act = np.arange(m)
        offset = None
        last = np.full(m, np.inf)
        for it in range(max_iter):
            # while most points iterate, iterate them all (no gathers of the arrays)
            full = act.size > m // 4
            sel = slice(None) if full else act
            Ca = C[:, :, sel]
            fa = f[sel]
            S = Ca[0, 0:3] + fa * (Ca[1, 0:3] + fa * Ca[2, 0:3])
            v = Ca[0, 15:21] + fa * (Ca[1, 15:21] + fa * Ca[2, 15:21])
            g = X[:, sel] - S
            rho = np.sqrt((g * g).sum(axis=0))
            g /= rho
            d = corr.invert(
                S,
                v[0:3],
                v[3],
                v[4],
                v[5],
                g,
                h[sel],
                start=None if offset is None else g + offset,
                n_iter=2 if offset is None else 1,
                B=None if B is None else B[sel],
            )
            Xa = rho * d
            Xa += S
            idx = np.arange(m) if full else act
            ii, ff, yy, zz, cc = self._solve_cells(Xa, i[sel], Ca, a0, tol_px, max_iter, _ALL)
            if not full:
                C[:, :, act] = Ca
            new_rows = tab.row(ii, ff)
            moved = np.abs(new_rows - rows[sel])
            i[sel], f[sel], gy[sel], gz[sel], code[sel], rows[sel] = ii, ff, yy, zz, cc, new_rows
            # linear convergence (~1e-5 per pass): the next move is moved^2 / last
            with np.errstate(invalid="ignore", divide="ignore"):
                nxt = moved * moved / last[sel]
            go = (cc == 0) & ~(moved < tol_px) & ~((nxt < 1e-3 * tol_px) & (moved < 1e-2))
            last[idx] = moved
            offset_all = d - g
            if it == max_iter - 1:
                code[idx[go]] = Status.NOT_CONVERGED
            act = idx[go]
            if act.size == 0:
                break
            # offsets of the points that go on, indexed like the next pass
            nxt_full = act.size > m // 4
            if nxt_full:
                off = np.zeros((3, m))
                off[:, idx] = offset_all
                offset = off
            else:
                pos = np.searchsorted(idx, act)
                offset = offset_all[:, pos]
        return i, f, gy, gz, code

    # -- serialisation -------------------------------------------------------
    def to_dict(self) -> dict:
        """Every component (``product_model_from_dict`` reads it back)."""
        d: dict = {
            "model": "product",
            "name": self.name,
            "epoch_utc": self.epoch_utc,
            "n_rows": self.n_rows,
            "camera": self.camera.to_dict(),
            "platform": self.platform.to_dict(),
            "attitude": self.attitude.to_dict(),
            "timing": self.timing.to_dict(),
            "earth": self.earth.to_dict(),
            "corrections": self.corrections.to_dict(),
        }
        if self.attitude_correction is not None:
            d["attitude_correction"] = self.attitude_correction.to_dict()
        return d


def _compiled_field(jit, field_, r, c, h, h_range, with_h, slack, box, lin, A, B, H):
    """A correction field's offsets by the compiled kernel (``field_eval``) into
    ``A``, ``B`` (and its height offset into ``H``, if not None), the points clipped
    to ``box``; ``lin``: the camera's linear term ``(b0, b1, flag)``."""
    M, C, c0, prm = field_.compiled_plan(h_range, with_h=with_h, slack=slack)
    jit.field_eval(r, c, h, M, C, c0, prm, box, lin, A, B, A if H is None else H)


def _platform_from_dict(d: dict) -> StateVectorEphemeris:
    if d.get("model") != "state_vectors":
        raise ValueError(f"unknown product platform model {d.get('model')!r}")
    return StateVectorEphemeris(
        tuple(d["times_s"]),
        tuple(tuple(r) for r in d["positions_m"]),
        tuple(tuple(r) for r in d["velocities_m_s"]),
        method=d.get("interpolation", "lagrange"),
        n_points=d.get("n_points"),
        extrapolate=bool(d.get("extrapolate", False)),
        frame=d.get("frame", "nadir"),
        inertial_velocity=bool(d.get("inertial_velocity", False)),
    )


def product_attitude_from_dict(d: dict, platform: Any = None) -> Any:
    """A product attitude from its ``to_dict()`` (SPOT's needs the platform)."""
    if d.get("model") == "orbital_ypr":
        return orbital_ypr_from_dict(d, platform)
    return quaternion_attitude_from_dict(d)


def product_model_from_dict(d: dict) -> ProductModel:
    """The :class:`ProductModel` of :meth:`ProductModel.to_dict`."""
    platform = _platform_from_dict(d["platform"])
    e = d.get("earth") or {}
    earth = WGS84Earth(
        **{
            k: e[k]
            for k in ("semi_major_axis_m", "inverse_flattening", "mu", "omega_rad_s", "j2")
            if k in e
        }
    )
    corr = d.get("attitude_correction")
    return ProductModel(
        camera=line_of_sight_from_dict(d["camera"]),
        platform=platform,
        attitude=product_attitude_from_dict(d["attitude"], platform),
        timing=line_timing_from_dict(d["timing"]),
        n_rows=d["n_rows"],
        earth=earth,
        corrections=ray_corrections_from_dict(d.get("corrections") or {}),
        attitude_correction=None
        if corr is None
        else PolynomialAttitude(
            tuple(corr["roll"]), tuple(corr["pitch"]), tuple(corr.get("yaw", (0.0,)))
        ),
        epoch_utc=d.get("epoch_utc"),
        name=d.get("name", ""),
    )


#: the first guess's monomials ``x^i y^j`` (x, y: longitude, latitude offsets in
#: degrees from the scene centre) of degree 2 and 3, in the order of its coefficients
_GUESS_TERMS = {
    2: ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)),
    3: ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)),
}
# the quadratics' largest misses taken (else the cubics, if they halve them; the
# column's for a curved line only)
_GUESS_CUBIC_ROW_PX = 2.0
_GUESS_CUBIC_COL_PX = 0.5


class _InitialProjection:
    """First guess of the row (and of the column, :meth:`col`): least-squares
    polynomials in (lon, lat) at two heights, linear in the height between them:
    quadratics, or cubics where the quadratics miss a check point by more than
    :data:`_GUESS_CUBIC_ROW_PX` rows (or, on a curved detector line, by more than
    :data:`_GUESS_CUBIC_COL_PX` columns) and the cubics halve that (a long strip: a
    SPOT 5 segment near a pole misses by 18 rows and 5 columns with the quadratics,
    by 1 and 0.2 with the cubics; the row picks the table cell, and a curved line's
    along-ratio is taken at the column)."""

    def __init__(self, model: ProductModel, n: int = 9, heights: tuple = (0.0, 5000.0)) -> None:
        rows = np.linspace(0, model.n_rows - 1, n)
        cols = np.linspace(0, model.n_cols - 1, n)
        R, C = np.meshgrid(rows, cols, indexing="ij")
        # the check points: the grid's cell centres
        Rc, Cc = np.meshgrid(
            0.5 * (rows[1:] + rows[:-1]), 0.5 * (cols[1:] + cols[:-1]), indexing="ij"
        )
        self.h1, self.h2 = heights
        self.row_c = 0.5 * (model.n_rows - 1)
        lon_c, lat_c = model.localize(self.row_c, 0.5 * (model.n_cols - 1), 0.0)
        self.lon_c = float(lon_c) if np.isfinite(lon_c) else 0.0
        self.lat_c = float(lat_c) if np.isfinite(lat_c) else 0.0
        self.col_c = 0.5 * (model.n_cols - 1)
        grids = [model.localize(R.ravel(), C.ravel(), hh) for hh in heights]
        checks = [model.localize(Rc.ravel(), Cc.ravel(), hh) for hh in heights]
        fits = {d: self._fit(d, grids, checks, R, C, Rc, Cc) for d in (2, 3)}
        (q_r, q_c), (c_r, c_c) = fits[2][2], fits[3][2]
        curved = not model.camera.along_is_constant
        cubic = (q_r > _GUESS_CUBIC_ROW_PX and c_r <= 0.5 * q_r) or (
            curved and q_c > _GUESS_CUBIC_COL_PX and c_c <= 0.5 * q_c
        )
        # (only where the cubics fit at both heights wherever the quadratics do)
        cubic = cubic and all(
            c3 is not None or c2 is None for c2, c3 in zip(fits[2][0], fits[3][0])
        )
        self.degree = 3 if cubic else 2
        self.coefs, self.col_coefs, _ = fits[self.degree]

    def _fit(self, degree, grids, checks, R, C, Rc, Cc):
        """The row's and the column's fits of ``degree`` at each height (None where
        too few points localize), and their largest misses at the check points."""
        coefs: list = []
        col_coefs: list = []
        worst_r = worst_c = 0.0
        for (lon, lat), (lo_k, la_k) in zip(grids, checks):
            ok = np.isfinite(lon)
            if ok.sum() < len(_GUESS_TERMS[degree]):
                coefs.append(None)
                col_coefs.append(None)
                continue
            A = self._design(lon[ok], lat[ok], degree)
            coef, *_ = np.linalg.lstsq(A, R.ravel()[ok], rcond=None)
            ccoef, *_ = np.linalg.lstsq(A, C.ravel()[ok], rcond=None)
            coefs.append(coef)
            col_coefs.append(ccoef)
            okc = np.isfinite(lo_k)
            if okc.any():
                Ak = self._design(lo_k[okc], la_k[okc], degree)
                worst_r = max(worst_r, float(np.abs(Ak @ coef - Rc.ravel()[okc]).max()))
                worst_c = max(worst_c, float(np.abs(Ak @ ccoef - Cc.ravel()[okc]).max()))
        return coefs, col_coefs, (worst_r, worst_c)

    def compiled_params(self) -> np.ndarray:
        """:meth:`row_col_into`'s parameters for the compiled kernels
        (``_kernels_numba.project_ground``): ``(lon_c, lat_c, h1, 1 / (h2 - h1), row
        fit?, column fit?, row_c, col_c)``, then the row's cubic at h1 and its change
        to h2, the column's (10 coefficients each, in the order of ``_GUESS_TERMS[3]``;
        zero for a quadratic's cubic terms; the column's whole polynomial, for the
        cameras whose along ratio varies with it).  Cached."""
        p = getattr(self, "_compiled", None)
        if p is None:
            p = np.zeros(48)
            ok_r = self.coefs[0] is not None and self.coefs[1] is not None
            ok_c = ok_r and self.col_coefs[0] is not None and self.col_coefs[1] is not None
            p[:8] = (self.lon_c, self.lat_c, self.h1, 1.0 / (self.h2 - self.h1), ok_r, ok_c,
                     self.row_c, self.col_c)  # fmt: skip
            m = len(_GUESS_TERMS[self.degree])
            if ok_r:
                a, b = np.asarray(self.coefs[0]), np.asarray(self.coefs[1])
                p[8 : 8 + m], p[18 : 18 + m] = a, b - a
            if ok_c:
                a, b = np.asarray(self.col_coefs[0]), np.asarray(self.col_coefs[1])
                p[28 : 28 + m], p[38 : 38 + m] = a, b - a
            self._compiled = p
        return p

    def _design(self, lon, lat, degree=None):
        """The monomials of ``degree`` (default: the fit's) at (lon, lat)."""
        x = wrap_lon_deg(np.asarray(lon) - self.lon_c)
        y = np.asarray(lat) - self.lat_c
        terms = _GUESS_TERMS[self.degree if degree is None else degree]
        return np.stack([x**i * y**j for i, j in terms], axis=-1)

    def __call__(self, lon, lat, h):
        if self.coefs[0] is None or self.coefs[1] is None:
            return np.full(np.shape(lon), self.row_c)
        A = self._design(lon, lat)
        r1 = A @ self.coefs[0]
        r2 = A @ self.coefs[1]
        w = (np.asarray(h, dtype=float) - self.h1) / (self.h2 - self.h1)
        return r1 + (r2 - r1) * w

    def row_col(self, lon, lat, h):
        """First guesses of the row (as :meth:`__call__`) and of the column (the
        image centre when the fit failed), one design matrix for both."""
        if self.coefs[0] is None or self.coefs[1] is None:
            return self(lon, lat, h), np.full(np.shape(lon), self.col_c)
        A = self._design(lon, lat)
        r1 = A @ self.coefs[0]
        r2 = A @ self.coefs[1]
        w = (np.asarray(h, dtype=float) - self.h1) / (self.h2 - self.h1)
        return r1 + (r2 - r1) * w, self._col(A, w)

    def row_col_into(self, lon, lat, h, row_out, col_out, work, full_col=False):
        """:meth:`row_col` into ``row_out``, ``col_out`` (``work``: six scratch arrays
        like ``lon``), without the design matrix: each polynomial by Horner's scheme
        (the column's linear part only, unless ``full_col``)."""
        if self.coefs[0] is None or self.coefs[1] is None:
            row_out[...] = self.row_c
            col_out[...] = self.col_c
            return
        x, y, w, t, u, v = work
        lon_offset_deg_into(lon, self.lon_c, x, t)
        np.subtract(lat, self.lat_c, out=y)
        np.subtract(h, self.h1, out=w)
        w *= 1.0 / (self.h2 - self.h1)
        cubic = self.degree == 3

        def poly(c, out):
            # c0 + x (c1 + x (c3 [+ c6 x + c7 y]) + c4 y) + y (c2 + y (c5 [+ c8 x + c9 y]))
            # (the terms in the order of _GUESS_TERMS)
            if cubic:
                np.multiply(x, c[6], out=out)
                np.multiply(y, c[7], out=u)
                out += u
                out += c[3]
            else:
                out[...] = c[3]
            out *= x
            np.multiply(y, c[4], out=u)
            out += u
            out += c[1]
            out *= x
            if cubic:
                np.multiply(x, c[8], out=u)
                np.add(u, c[5], out=u)
                np.multiply(y, c[9], out=t)
                np.add(u, t, out=u)
            else:
                u[...] = c[5]
            np.multiply(u, y, out=u)
            np.add(u, c[2], out=u)
            np.multiply(u, y, out=u)
            out += u
            out += c[0]
            return out

        def lin(c, out):  # c0 + c1 x + c2 y
            np.multiply(x, c[1], out=out)
            np.multiply(y, c[2], out=u)
            out += u
            out += c[0]
            return out

        # the row: the whole polynomial (it must land in the right cell of the row
        # table); the column only feeds the first evaluation of the corrections, which
        # change by ~1e-6 px per pixel: its linear part is enough (a curved line's
        # along ratio needs the whole polynomial: ``full_col``)
        col_ev = poly if full_col else lin
        for coefs, out, ev in ((self.coefs, row_out, poly), (self.col_coefs, col_out, col_ev)):
            if coefs[0] is None or coefs[1] is None:
                out[...] = self.col_c
                continue
            ev(np.asarray(coefs[1]) - np.asarray(coefs[0]), v)  # the change to h2
            v *= w
            ev(coefs[0], out)
            out += v

    def _col(self, A, w):
        if self.col_coefs[0] is None or self.col_coefs[1] is None:
            return np.full(A.shape[0], self.col_c)
        c1 = A @ self.col_coefs[0]
        c2 = A @ self.col_coefs[1]
        return c1 + (c2 - c1) * w
