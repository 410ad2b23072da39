"""The pushbroom camera model: localization L and projection P (IPOL §2.4).

Speed comes from one observation: every time-dependent quantity of the model (satellite
position S, camera axes in the Earth-fixed frame) depends on the row only.  The model
tabulates them as piecewise quadratics over cells of 64 rows (halved until the
interpolation error is below 1e-6 m on S and 1e-12 rad on the axes; cells aligned on
the platform's breakpoints, such as state-vector sample times), so ``localize`` costs a
handful of array operations per point, and ``project`` solves the 1-D equation "the
view plane at time t contains X" on the tabulated plane (a quadratic per cell, solved
in closed form from a first guess that lands in the right cell), then gets the column
in closed form.  The chunks of a call run on a thread pool (:mod:`pbsensor._parallel`).
Rows outside the tabulated span are evaluated exactly (slower, same results).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Optional, cast

import numpy as np
from numpy.typing import ArrayLike

from .._batch import all_finite, finish, flatten
from .._parallel import run_chunks
from ..enums import Status
from ..geodesy.lon import lon_offset_deg_into, wrap_lon_deg
from ..geodesy.sphere import SphericalEarth
from ._compiled import FALLBACK, kernels, reference_array
from .instrument import Instrument
from .protocols import AttitudeModel, EarthModel, Platform
from .terrain import localize_dem_option

__all__ = ["PushbroomModel", "Status"]

# Column layout of the row table (component-first rows of a (15, n) array).
_S = (0, 1, 2)
_EX = (3, 4, 5)
_EY = (6, 7, 8)
_EZ = (9, 10, 11)
_QX, _QY, _QZ = 12, 13, 14
_NCOL = 15

_CHUNK = 1 << 16  # large enough that threads rarely wait for the GIL
_POS_TOL_M = 1e-6  # table interpolation tolerance on S (m)
_DIR_TOL = 1e-12  # table interpolation tolerance on camera axes (rad)


class _RowTable:
    """Per-row quantities as piecewise quadratics over cells of ``step`` rows.

    Cell ``k`` spans rows ``lo + k*step`` to ``lo + (k+1)*step``; inside it, with
    ``f`` in [0, 1), ``value = C0[k] + f * (C1[k] + f * C2[k])`` interpolates the exact
    values at the cell's start, middle and end (continuous across cells).
    """

    def __init__(self, model, lo, hi, step):
        self.step = float(step)
        self.n_cells = max(1, int(np.ceil((hi - lo) / step)))
        self.lo = float(lo)
        self.hi = self.lo + self.n_cells * self.step
        self.inv_step = 1.0 / self.step
        nodes = self.lo + 0.5 * self.step * np.arange(2 * self.n_cells + 1)
        v = model._exact_columns(nodes)
        self.C0, self.C1, self.C2 = _quadratic_cells(v[:, 0:-1:2], v[:, 1::2], v[:, 2::2])
        self._packed: Optional[np.ndarray] = None

    @property
    def packed(self) -> np.ndarray:
        """The coefficients cell by cell, ``(n_cells, 45)``: ``C0``, ``C1``, ``C2`` of
        the 15 columns (a cell's 45 values on 6 cache lines, for the compiled kernels'
        point-by-point gathers)."""
        if self._packed is None:
            self._packed = np.ascontiguousarray(np.concatenate([self.C0, self.C1, self.C2]).T)
        return self._packed

    def interpolation_error(self, model):
        """Largest position (m) and axis (rad) error at quarter points (sampled cells)."""
        k = np.unique(np.linspace(0, self.n_cells - 1, min(self.n_cells, 2048)).astype(int))
        worst = np.zeros(_NCOL)
        for q in (0.25, 0.75):
            exact = model._exact_columns(self.lo + self.step * (k + q))
            approx = self.C0[:, k] + q * (self.C1[:, k] + q * self.C2[:, k])
            worst = np.maximum(worst, np.abs(exact - approx).max(axis=1))
        return worst[list(_S)].max(), worst[3:12].max()


def _quadratic_cells(v0, vm, v1):
    """Coefficients of the quadratic in f through (0, v0), (1/2, vm), (1, v1)."""
    c1 = 4.0 * vm - 3.0 * v0 - v1
    c2 = 2.0 * (v0 + v1) - 4.0 * vm
    return np.ascontiguousarray(v0), np.ascontiguousarray(c1), np.ascontiguousarray(c2)


def near_reference(model: Any, row: float, col: float) -> Optional[tuple]:
    """(lon_deg, lat_deg) of the image point (row, col) at h = 0, the reference of the
    Earth model's near-reference fast paths (``surface_lonlat_deg_near``,
    ``to_cartesian_near``: series from the scene centre instead of arctan2/sin/cos per
    point, the same values to ~1e-14 deg), or None when the Earth model has none or the
    point cannot be localized.  Computed once per model (its ``_cache``), before the
    threads."""
    cache = model._cache
    if "near" in cache:
        return cache["near"]
    cache["near"] = None  # the centre itself is localized the direct way
    earth = model.earth
    if not (hasattr(earth, "surface_lonlat_deg_near") and hasattr(earth, "to_cartesian_near")):
        return None
    lon, lat = model.localize(row, col, 0.0, workers=1)
    if np.isfinite(lon) and np.isfinite(lat):
        cache["near"] = (float(lon), float(lat))
    return cache["near"]


class _Work:
    """Preallocated scratch buffers for one call (avoids a page-faulting allocation per
    temporary, which costs more than the arithmetic at these sizes)."""

    def __init__(self, n, n_float):
        self._f = np.empty((n_float, n))
        self.ii = np.empty(n, dtype=np.intp)

    def f(self, k, n):
        return self._f[k, :n]

    def fs(self, start, count, n):
        return [self._f[k, :n] for k in range(start, start + count)]


@dataclass(frozen=True)
class PushbroomModel:
    """Physical model of an orbiting pushbroom camera.

    Parameters
    ----------
    instrument : Instrument
        Focal length, pixel size, number of columns, dwell time, principal point.
    orbit : Platform
        Any platform with ``state(t, earth) -> (S, P)``
        (:class:`~pbsensor.sensor.protocols.Platform`), e.g. :class:`CircularOrbit`.
    attitude : AttitudeModel
        The camera in the local orbital frame
        (:class:`~pbsensor.sensor.protocols.AttitudeModel`), e.g. roll, pitch, yaw
        polynomials (:class:`PolynomialAttitude`).
    earth : EarthModel, optional
        Earth model (:class:`~pbsensor.sensor.protocols.EarthModel`; default: the
        paper's sphere).
    n_rows : int, optional
        Number of image rows (the scene's extent in time).  Used to place the row table
        and the initial estimate of :meth:`project`; defaults to ``instrument.n_cols``.

    Notes
    -----
    Row ``r`` is acquired at ``t = r * dwell_time_s``; integer (row, col) are pixel
    centres.  The ray of pixel (row, col) leaves ``S(t)`` along
    ``P(t) R(t) (0, w (col - y0), f)`` (Result 3, with the eq. 6–7 erratum fixed).

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> lon, lat = m.localize(1000.0, 2000.0, 100.0)
    >>> row, col = m.project(lon, lat, 100.0)
    >>> round(row, 6), round(col, 6)
    (1000.0, 2000.0)
    """

    instrument: Instrument
    orbit: Platform
    attitude: AttitudeModel
    earth: EarthModel = SphericalEarth()
    n_rows: Optional[int] = None
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.n_rows is not None:
            if int(self.n_rows) != self.n_rows or self.n_rows < 1:
                raise ValueError(f"n_rows must be a positive integer, got {self.n_rows!r}")
            object.__setattr__(self, "n_rows", int(self.n_rows))

    # -- derived models ----------------------------------------------------
    def replace(self, **changes: Any) -> "PushbroomModel":
        """A new model with some components replaced (inputs untouched)."""
        return dataclasses.replace(self, **changes)

    @property
    def extent_rows(self) -> int:
        return self.n_rows if self.n_rows is not None else self.instrument.n_cols

    @property
    def duration_s(self) -> float:
        return self.extent_rows * self.instrument.dwell_time_s

    # -- exact evaluation --------------------------------------------------
    def frames(self, t):
        """Exact ``S(t)`` (``t.shape + (3,)``), ``P(t)`` orbital->Earth-fixed and ``R(t)``
        camera->orbital (each ``t.shape + (3, 3)``)."""
        t = np.asarray(t, dtype=float)
        S, P = self.orbit.state(t, self.earth)
        R = self.attitude.matrix(t)
        return S, P, R

    def camera_to_earth(self, t):
        """Exact ``M(t) = P(t) R(t)``: camera-frame -> Earth-fixed rotation."""
        S, P, R = self.frames(t)
        return S, P @ R

    def _exact_columns(self, rows):
        rows = np.asarray(rows, dtype=float)
        S, M = self.camera_to_earth(rows * self.instrument.dwell_time_s)
        out = np.empty((_NCOL, rows.size))
        out[0:3] = S.T
        out[3:6] = M[:, :, 0].T
        out[6:9] = M[:, :, 1].T
        out[9:12] = M[:, :, 2].T
        out[12] = np.einsum("ij,ij->j", out[3:6], out[0:3])
        out[13] = np.einsum("ij,ij->j", out[6:9], out[0:3])
        out[14] = np.einsum("ij,ij->j", out[9:12], out[0:3])
        return out

    # -- the row table -----------------------------------------------------
    @property
    def table(self) -> _RowTable:
        """The row table (built on first use, cached on this model instance)."""
        tab = self._cache.get("table")
        if tab is None:
            n = self.extent_rows
            margin = max(1024.0, 0.25 * n)
            lo, hi = -margin, n - 1 + margin
            valid = self.valid_rows
            if valid is not None:  # never tabulate where the platform has no data
                lo, hi = max(lo, valid[0]), min(hi, valid[1])
                if not hi > lo:
                    lo, hi = valid[0], max(valid[1], valid[0] + 1.0)
            grid = self._breakpoint_grid()
            step = 64.0
            best, best_err, stalls = None, np.inf, 0
            for _ in range(12):
                if grid is not None:  # cells fit between the platform's breakpoints
                    anchor, spacing = grid
                    eff = spacing / np.ceil(spacing / step)
                    start = anchor - np.ceil((anchor - lo) / eff) * eff
                    tab = _RowTable(self, start, hi, eff)
                else:
                    tab = _RowTable(self, lo, hi, step)
                pos_err, dir_err = tab.interpolation_error(self)
                if not (pos_err > _POS_TOL_M or dir_err > _DIR_TOL):
                    best = tab
                    break  # within tolerance (or NaN: refining cannot help)
                err = max(pos_err / _POS_TOL_M, dir_err / _DIR_TOL)
                # a smooth quantity's error falls 4x per halving; one that does not fall
                # is a discontinuity of the platform itself, which no step can follow
                stalls = stalls + 1 if err > 0.5 * best_err else 0
                if err < best_err:
                    best, best_err = tab, err
                if stalls >= 2:
                    break
                step /= 2.0
            self._cache["table"] = best
            tab = best
        return cast(_RowTable, tab)  # the first table is always kept

    def _breakpoint_grid(self):
        """(anchor row, spacing in rows) when the platform is piecewise smooth with
        evenly spaced breakpoints (``breakpoints_s``, e.g. the sample times of an
        interpolated ephemeris), so that table cells never straddle one; else None."""
        bp = getattr(self.orbit, "breakpoints_s", None)
        if bp is None or len(bp) < 2:
            return None
        rows = np.asarray(bp, dtype=float) / self.instrument.dwell_time_s
        d = np.diff(rows)
        if not (d.min() > 0 and d.max() - d.min() <= 1e-9 * d.max()):
            return None
        return float(rows[0]), float(d.mean())

    @property
    def valid_rows(self):
        """(first, last) row where the platform gives data, or None if unbounded.

        A platform may define ``valid_time_range_s`` (e.g. sampled state vectors that
        refuse to extrapolate); rows outside get ``Status.OUT_OF_RANGE``.
        """
        tr = getattr(self.orbit, "valid_time_range_s", None)
        if tr is None:
            return None
        dt = self.instrument.dwell_time_s
        return tr[0] / dt, tr[1] / dt

    def _flag_out_of_range(self, rows, status):
        """Set ``OUT_OF_RANGE`` where ``rows`` lie outside :attr:`valid_rows`."""
        valid = self.valid_rows
        if valid is None:
            return
        with np.errstate(invalid="ignore"):
            out = ~((rows >= valid[0]) & (rows <= valid[1]))
        status[out & (status != Status.INVALID_INPUT)] = Status.OUT_OF_RANGE

    def _cells(self, rows, cols):
        """Cell data for ``rows`` (1-D, finite): ``(cell, f, C0, C1, C2)`` for ``cols``.

        ``value = C0 + f * (C1 + f * C2)`` inside the cell; rows outside the table get
        exact cells of the same size, evaluated on the fly.
        """
        tab = self.table
        u = (rows - tab.lo) * tab.inv_step
        i = np.floor(u)
        f = u - i
        inside = (i >= 0) & (i < tab.n_cells)
        if inside.all():
            ii = i.astype(np.intp)
            return (
                i,
                f,
                [tab.C0[c].take(ii) for c in cols],
                [tab.C1[c].take(ii) for c in cols],
                [tab.C2[c].take(ii) for c in cols],
            )
        ii = np.where(inside, i, 0).astype(np.intp)
        C = [[T[c].take(ii) for c in cols] for T in (tab.C0, tab.C1, tab.C2)]
        out = ~inside
        start = tab.lo + tab.step * i[out]
        e = [self._exact_columns(start + q * tab.step) for q in (0.0, 0.5, 1.0)]
        q0, q1, q2 = _quadratic_cells(*e)
        for k, c in enumerate(cols):
            C[0][k][out] = q0[c]
            C[1][k][out] = q1[c]
            C[2][k][out] = q2[c]
        return i, f, C[0], C[1], C[2]

    def _locate(self, rows, work, n):
        """Cells of ``rows`` in the table, into buffers: ``(f, ii)`` (fraction in the cell
        in buffer 0, cell index in ``work.ii``), or ``(f, None)`` when some row lies
        outside the table (the callers then take the exact slow path)."""
        tab = self.table
        u = work.f(0, n)
        np.subtract(rows, tab.lo, out=u)
        u *= tab.inv_step
        fi = work.f(1, n)
        np.floor(u, out=fi)
        if not (fi.min() >= 0 and fi.max() < tab.n_cells):
            return u, None
        ii = work.ii[:n]
        np.copyto(ii, fi, casting="unsafe")
        u -= fi  # u is now the fraction f in the cell
        return u, ii

    def _interp_into(self, rows, cols, outs, work, n):
        """Interpolate table columns ``cols`` at ``rows`` into the buffers ``outs``."""
        tab = self.table
        u, ii = self._locate(rows, work, n)
        if ii is None:
            vals = self._interp(rows, cols)
            for o, v in zip(outs, vals):
                o[...] = v
            return
        tmp = work.f(1, n)
        # ``_locate`` checked 0 <= ii < n_cells: mode="wrap" then changes nothing, and it
        # is numpy's cheapest bound handling (a third faster than "clip")
        for c, o in zip(cols, outs):
            np.take(tab.C2[c], ii, out=o, mode="wrap")
            o *= u
            np.take(tab.C1[c], ii, out=tmp, mode="wrap")
            o += tmp
            o *= u
            np.take(tab.C0[c], ii, out=tmp, mode="wrap")
            o += tmp

    def _interp(self, rows, cols):
        _, f, C0, C1, C2 = self._cells(rows, cols)
        for c0, c1, c2 in zip(C0, C1, C2):
            c2 *= f
            c2 += c1
            c2 *= f
            c2 += c0
        return C2

    # -- public API --------------------------------------------------------
    def ray(
        self, row: ArrayLike, col: ArrayLike, *, exact: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Back-projected ray of image points (Result 3).

        Parameters
        ----------
        row, col : array_like
            Image coordinates (row = along-track/time, col = across-track).
        exact : bool
            Evaluate rotations exactly instead of interpolating the row table
            (identical to ~1e-12 rad, much slower).

        Returns
        -------
        S : ndarray, shape ``broadcast.shape + (3,)``
            Satellite position (Earth-fixed, m).
        u : ndarray, same shape
            Unit direction of the ray.
        """
        row, col = np.broadcast_arrays(np.asarray(row, float), np.asarray(col, float))
        shape = row.shape
        r = row.ravel()
        s = self.instrument.tan_look(col.ravel())
        if exact:
            S, M = self.camera_to_earth(r * self.instrument.dwell_time_s)
            S = S.T
            ey = M[:, :, 1].T
            ez = M[:, :, 2].T
        else:
            vals = self._interp(r, _S + _EY + _EZ)
            S = np.array(vals[0:3])
            ey = np.array(vals[3:6])
            ez = np.array(vals[6:9])
        u = ez + s * ey
        u /= np.sqrt((u * u).sum(axis=0))
        return S.T.reshape(shape + (3,)), u.T.reshape(shape + (3,))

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
        """Localization function L: (row, col, h) -> (lon_deg, lat_deg) (eq. 12–14).

        Parameters
        ----------
        row, col : array_like
            Image coordinates (any broadcastable shapes).
        h : array_like
            Height above the Earth model (m).
        dem : path, DemGrid or sampler, optional
            Localize on this DEM instead of at the height ``h`` (which must then be
            left out): the first intersection of the line of sight with the terrain
            (:func:`pbsensor.sensor.terrain.localize_on_dem`); the result is then
            ``lon_deg, lat_deg, h``.
        geoid : str or path, optional
            With ``dem``: the geoid its heights refer to (default: the file's
            vertical CRS, if any).
        return_status : bool
            Also return an int8 array of :class:`Status` codes.
        errcheck : bool
            Raise :class:`ProjectionError` if any point fails instead of returning NaN.
        workers : int, optional
            Threads for the chunks (default ``PBSENSOR_NUM_THREADS`` or the cores
            available); the result does not depend on it.

        Returns
        -------
        lon_deg, lat_deg : float or ndarray
            NaN where the ray misses the Earth (status says why).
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
        _ = self.table  # built once, before the threads share it
        self._near_reference()
        jit = self._kernels(n)
        if jit is not None:  # their inputs too
            _ = self.table.packed, self._compiled_reference()

        def kernel(sl, work):
            if jit is not None:
                self._localize_compiled(jit, r[sl], c[sl], hh[sl], lon[sl], lat[sl], status[sl])
            else:
                self._localize_chunk(r[sl], c[sl], hh[sl], lon[sl], lat[sl], status[sl], work)

        chunk = min(n, _CHUNK)
        scratch = (lambda: None) if jit is not None else (lambda: _Work(chunk, 14))
        run_chunks(kernel, n, _CHUNK, scratch=scratch, workers=workers)
        return finish((lon, lat), status, shape, scalar, return_status, errcheck, "localize")

    def _kernels(self, n=None):
        """The compiled kernels (:mod:`pbsensor.sensor._compiled`) when they apply to
        this model (numba installed and not turned off, a spherical Earth) and to a
        call of ``n`` points (:func:`~pbsensor.sensor._compiled.kernels`), else None."""
        if type(self.earth) is not SphericalEarth:
            return None
        return kernels(n)

    def _localize_compiled(self, jit, r, c, h, lon_out, lat_out, st_out):
        """:meth:`_localize_chunk` by the compiled kernel; the rows outside the row
        table (flagged ``FALLBACK``) by the numpy path."""
        tab = self.table
        ins = self.instrument
        n_fb = jit.localize_sphere(
            r,
            c,
            h,
            tab.packed,
            tab.lo,
            tab.inv_step,
            tab.n_cells,
            cast(float, ins.principal_point_col),
            ins.tan_per_pixel,
            cast(SphericalEarth, self.earth).radius_m,
            self._compiled_reference(),
            lon_out,
            lat_out,
            st_out,
        )
        if n_fb:
            k = np.flatnonzero(st_out == FALLBACK)
            m = k.size
            sub = [np.empty(m), np.empty(m)]
            st = np.zeros(m, dtype=np.int8)
            self._localize_chunk(r[k], c[k], h[k], sub[0], sub[1], st, _Work(m, 14))
            lon_out[k], lat_out[k], st_out[k] = sub[0], sub[1], st
        if st_out.any():
            self._flag_out_of_range(r, st_out)

    @staticmethod
    def _on_finite_subset(chunk_fn, inputs, outputs, st_out, n_float, *extra):
        """Flag NaN/inf inputs ``INVALID_INPUT`` (NaN outputs) and run ``chunk_fn`` on the
        finite ones only (the chunk kernels assume finite input)."""
        good = np.isfinite(inputs[0]) & np.isfinite(inputs[1]) & np.isfinite(inputs[2])
        st_out[~good] = Status.INVALID_INPUT
        for o in outputs:
            o[~good] = np.nan
        m = int(good.sum())
        if m:
            sub = [np.empty(m) for _ in outputs]
            st = np.zeros(m, dtype=np.int8)
            chunk_fn(*(a[good] for a in inputs), *sub, st, _Work(m, n_float), *extra)
            for o, v in zip(outputs, sub):
                o[good] = v
            st_out[good] = st

    def _localize_chunk(self, r, c, h, lon_out, lat_out, st_out, work):
        n = r.size
        chk = work.f(13, n)
        np.add(r, c, out=chk)
        chk += h
        if not all_finite(chk, r, c, h):
            self._on_finite_subset(self._localize_chunk, (r, c, h), (lon_out, lat_out), st_out, 14)
            return
        V = work.fs(2, 9, n)
        self._interp_into(r, _S + _EY + _EZ, V, work, n)
        s = work.f(11, n)
        np.subtract(c, cast(float, self.instrument.principal_point_col), out=s)
        s *= self.instrument.tan_per_pixel
        S, d = V[0:3], V[3:6]
        for k in range(3):  # d = e_z + s e_y, written over e_y
            d[k] *= s
            d[k] += V[6 + k]
        X, st = self.earth.intersect(S, d, h, out=S, work=V[6:9] + [s, work.f(12, n)])
        near = self._cache.get("near")
        if near is not None:  # the Earth model has the near-reference fast path
            cast(Any, self.earth).surface_lonlat_deg_near(
                X, h, *near, out=(lon_out, lat_out), work=work.fs(0, 2, n) + work.fs(8, 2, n)
            )
        else:
            self.earth.surface_lonlat_deg(X, h, out=(lon_out, lat_out), work=work.f(0, n))
        if st.any():
            self._flag_out_of_range(r, st)
        st_out[:] = st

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
        """Projection function P: (lon_deg, lat_deg, h) -> (row, col) (eq. 15–20).

        The row is the root of ``g(t) = e_x(t) . (X - S(t))`` (the view plane at time t
        contains X): on the row table g is a quadratic per cell, solved in closed form
        in the cell of the first guess (:attr:`initial_projection`, a polynomial in
        lon, lat, h generalising the paper's P0, eq. 16–19), and again in the next cell
        for the rare points whose root lies outside; the column follows in closed form
        from the direction of X in the camera frame at that time.

        Parameters
        ----------
        lon_deg, lat_deg, h : array_like
            Ground coordinates (any broadcastable shapes).
        return_status : bool
            Also return an int8 array of :class:`Status` codes.
        errcheck : bool
            Raise :class:`ProjectionError` if any point fails.
        tol_px : float
            How far (px) outside its cell a root may lie and still be accepted.  The
            final error of the row table interpolation is far below it.
        max_iter : int
            Cell solves before a point is declared not converged.
        workers : int, optional
            Threads for the chunks (default ``PBSENSOR_NUM_THREADS`` or the cores
            available); the result does not depend on it.

        Returns
        -------
        row, col : float or ndarray
            NaN where the point is behind the sensor, hidden by the Earth or did not
            converge (status says which).
        """
        (lo_, la_, hh), shape, scalar = flatten(lon_deg, lat_deg, h)
        n = lo_.size
        row = np.empty(n)
        col = np.empty(n)
        status = np.zeros(n, dtype=np.int8)
        _ = self.table  # built once, before the threads share them
        _ = self.initial_projection
        self._near_reference()
        jit = self._kernels(n)
        if jit is not None:  # their inputs too
            _ = self.table.packed, self._compiled_reference()
            _ = self.initial_projection.compiled_params()

        def kernel(sl, work):
            args = (lo_[sl], la_[sl], hh[sl], row[sl], col[sl], status[sl])
            if jit is not None:
                self._project_compiled(jit, *args, tol_px, max_iter)
            else:
                self._project_chunk(*args, work, tol_px, max_iter)

        chunk = min(n, _CHUNK)
        scratch = (lambda: None) if jit is not None else (lambda: _Work(chunk, 20))
        run_chunks(kernel, n, _CHUNK, scratch=scratch, workers=workers)
        return finish((row, col), status, shape, scalar, return_status, errcheck, "project")

    def _project_compiled(self, jit, lon, lat, h, row_out, col_out, st_out, tol_px, max_iter):
        """:meth:`_project_chunk` by the compiled kernel, then the numpy path's tail on
        its points (rows outside the platform's range, failures blanked); the points
        whose solution leaves the row table (flagged ``FALLBACK``) by the numpy path."""
        tab = self.table
        ins = self.instrument
        K, p0 = self.initial_projection.compiled_params()
        n_fb = jit.project_sphere(
            lon,
            lat,
            h,
            tab.packed,
            tab.lo,
            tab.inv_step,
            tab.n_cells,
            tab.step,
            cast(SphericalEarth, self.earth).radius_m,
            K,
            p0,
            self._compiled_reference(),
            cast(float, ins.principal_point_col),
            ins.tan_per_pixel,
            float(tol_px),
            int(max_iter),
            row_out,
            col_out,
            st_out,
        )
        if not st_out.any():
            return
        fb = np.flatnonzero(st_out == FALLBACK) if n_fb else None
        if fb is None:
            self._project_tail(row_out, col_out, st_out)
        else:
            mine = np.flatnonzero(st_out != FALLBACK)
            r_, c_, s_ = row_out[mine], col_out[mine], st_out[mine]
            self._project_tail(r_, c_, s_)
            row_out[mine], col_out[mine], st_out[mine] = r_, c_, s_
            m = fb.size
            sub = [np.empty(m), np.empty(m)]
            st = np.zeros(m, dtype=np.int8)
            self._project_chunk(
                lon[fb], lat[fb], h[fb], sub[0], sub[1], st, _Work(m, 20), tol_px, max_iter
            )
            row_out[fb], col_out[fb], st_out[fb] = sub[0], sub[1], st

    def _compiled_reference(self):
        """The near reference for the compiled kernels
        (:func:`~pbsensor.sensor._compiled.reference_array`)."""
        return reference_array(self._cache)

    def _project_tail(self, row, col, st):
        """The end of :meth:`_project_chunk` for the compiled kernel's points: rows
        outside the platform's range flagged (every unconverged point among them, as
        there), the failures blanked."""
        if not st.any():
            return
        if self.valid_rows is not None:
            notconv = st == Status.NOT_CONVERGED
            self._flag_out_of_range(np.where(notconv, np.nan, row), st)
        bad = st != 0
        row[bad] = np.nan
        col[bad] = np.nan

    def _near_reference(self):
        """(lon_deg, lat_deg) of the image centre at h = 0 (:func:`near_reference`)."""
        return near_reference(
            self, 0.5 * (self.extent_rows - 1), cast(float, self.instrument.principal_point_col)
        )

    # -- the first guess of project (generalises P0, eq. 16-19) -------------
    @property
    def initial_projection(self):
        """The initial row estimate of :meth:`project`: a polynomial in (lon, lat, h)
        of degree 2 or 3 fitted once per model (the paper's P0, eq. 16–19, is the
        quadratic in (lon, lat) at two heights, linear in h).  Returns a callable."""
        p0 = self._cache.get("p0")
        if p0 is None:
            p0 = _InitialProjection(self)
            self._cache["p0"] = p0
        return p0

    def _project_chunk(self, lon, lat, h, row_out, col_out, st_out, work, tol_px, max_iter):
        n = lon.size
        chk = work.f(19, n)
        np.add(lon, lat, out=chk)
        chk += h
        if not all_finite(chk, lon, lat, h):
            self._on_finite_subset(
                self._project_chunk, (lon, lat, h), (row_out, col_out), st_out, 20, tol_px, max_iter
            )
            return
        X = work.fs(2, 3, n)
        near = self._cache.get("near")
        if near is not None:  # the Earth model has the near-reference fast path
            cast(Any, self.earth).to_cartesian_near(
                lon, lat, h, *near, out=X, work=work.fs(8, 7, n)
            )
        else:
            self.earth.to_cartesian(lon, lat, h, out=X, work=work.fs(17, 3, n))
        row = row_out
        self.initial_projection(lon, lat, h, out=row, work=work.fs(15, 5, n))
        conv = self._solve_rows(X, row, tol_px, max_iter, work)
        st_out[:] = 0
        if not conv.all():
            st_out[~conv] = Status.NOT_CONVERGED
            self._flag_out_of_range(row, st_out)
            row[~conv] = 0.0  # a finite placeholder for the evaluation below
        V = work.fs(6, 8, n)
        self._interp_into(row, _EY + _EZ + (_QY, _QZ), V, work, n)
        ey, ez = V[0:3], V[3:6]
        vy, vz, tmp = V[6], V[7], work.f(19, n)
        np.negative(vy, out=vy)
        np.negative(vz, out=vz)
        for k in range(3):  # vy = e_y . X - q_y, vz = e_z . X - q_z, overwriting q_y, q_z
            np.multiply(ey[k], X[k], out=tmp)
            vy += tmp
            np.multiply(ez[k], X[k], out=tmp)
            vz += tmp
        # the ray from S must *enter* the surface at X: (X - S) . up(X) < 0.  In the
        # camera axes X - S = g e_x + vy e_y + vz e_z, and g = 0 at the solved row
        # (to ~1e-6 px), so (X - S) . up = vy (e_y . up) + vz (e_z . up): no S needed.
        # only the sign counts: an Earth may give the normal's direction unscaled
        up_direction = getattr(self.earth, "up_direction", None)
        nrm = up_direction(X) if up_direction is not None else self.earth.up(np.asarray(X))
        facing, a = work.f(17, n), work.f(18, n)
        np.multiply(ey[0], nrm[0], out=facing)
        np.multiply(ez[0], nrm[0], out=a)
        for k in (1, 2):
            np.multiply(ey[k], nrm[k], out=tmp)
            facing += tmp
            np.multiply(ez[k], nrm[k], out=tmp)
            a += tmp
        facing *= vy
        a *= vz
        facing += a
        col = col_out
        np.divide(vy, vz, out=col)
        col /= self.instrument.tan_per_pixel
        col += self.instrument.principal_point_col
        behind = ~(vz > 0)
        hidden = facing > 0
        if behind.any() or hidden.any() or not conv.all():
            st_out[hidden & conv] = Status.OCCLUDED
            st_out[behind & conv] = Status.BEHIND_SENSOR
            self._flag_out_of_range(np.where(conv, row, np.nan), st_out)
            bad = st_out != 0
            row[bad] = np.nan
            col[bad] = np.nan

    def _g_terms(self, X, rows, work, n):
        """Coefficients (G0, G1, G2) of ``g = e_x . X - q_x`` in the cells of ``rows``,
        and the fraction f; buffers 0, 1, 14-16 of ``work``."""
        tab = self.table
        u, ii = self._locate(rows, work, n)
        G = work.fs(14, 3, n)
        if ii is not None:
            tmp = work.f(1, n)
            for Gj, T in zip(G, (tab.C0, tab.C1, tab.C2)):  # ii in range: "wrap" is a no-op
                np.take(T[_QX], ii, out=Gj, mode="wrap")
                np.negative(Gj, out=Gj)
                for k in range(3):
                    np.take(T[_EX[k]], ii, out=tmp, mode="wrap")
                    tmp *= X[k]
                    Gj += tmp
        else:
            _, f, C0, C1, C2 = self._cells(np.asarray(rows, dtype=float), _EX + (_QX,))
            u[...] = f
            for Gj, C in zip(G, (C0, C1, C2)):
                Gj[...] = C[0] * X[0] + C[1] * X[1] + C[2] * X[2] - C[3]
        return u, G

    def _newton_step(self, X, rows, work, n):
        """Row update ``-g / g'`` (rows) at ``rows``; buffer 13 of ``work``."""
        f, (G0, G1, G2) = self._g_terms(X, rows, work, n)
        fg2 = G2
        fg2 *= f  # f G2
        g = work.f(13, n)
        np.add(G1, fg2, out=g)
        g *= f
        g += G0  # g = G0 + f (G1 + f G2)
        fg2 *= 2.0
        fg2 += G1  # g' = G1 + 2 f G2  (per unit of f)
        with np.errstate(divide="ignore", invalid="ignore"):
            g /= fg2
        g *= -self.table.step
        return g

    def _root_step(self, X, rows, tol_px, work, n):
        """Row update to the root of ``g`` in the cells of ``rows`` and the mask of the
        points whose root lies in that cell; buffers 13 and 17-19 of ``work``.

        Inside a cell ``g(f) = G0 + f (G1 + f G2)`` is exactly quadratic, so its root is
        solved in closed form (the numerically stable form ``f = G0 / q`` with
        ``q = -(G1 + sign(G1) sqrt(G1^2 - 4 G0 G2)) / 2``, the root that tends to Newton's
        ``-G0 / G1`` as ``G2 -> 0``).  A root in ``[0, 1]`` (to ``tol_px``) is the exact
        root of the tabulated function; one outside moves the point to another cell,
        where the next iteration solves again.  A negative discriminant (no root near
        the cell) falls back to a Newton step.
        """
        f, (G0, G1, G2) = self._g_terms(X, rows, work, n)
        step = self.table.step
        disc = work.f(17, n)
        np.multiply(G0, G2, out=disc)
        disc *= -4.0
        q = work.f(18, n)
        np.multiply(G1, G1, out=q)
        disc += q
        no_root = disc < 0
        np.maximum(disc, 0.0, out=disc)
        np.sqrt(disc, out=disc)
        np.copysign(disc, G1, out=disc)
        np.add(G1, disc, out=q)
        q *= -0.5
        root = work.f(13, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(G0, q, out=root)
            if no_root.any():  # Newton from f: -g(f) / g'(f)
                k = np.flatnonzero(no_root)
                fk = f[k]
                g = G0[k] + fk * (G1[k] + fk * G2[k])
                root[k] = fk - g / (G1[k] + 2.0 * fk * G2[k])
        eps = tol_px / step
        inside = (root >= -eps) & (root <= 1.0 + eps) & ~no_root
        root -= f
        root *= step
        return root, inside

    def _solve_rows(self, X, row, tol_px, max_iter, work):
        """Root of ``g(row) = e_x(row) . X - q_x(row)`` (the view plane contains X) on
        the tabulated quadratics, cell by cell (:meth:`_root_step`).

        ``row`` holds the initial estimates and receives the solution; returns the
        boolean array of converged points.  With the initial estimate in the right cell
        (almost every point: P0 is within a row or so) one evaluation suffices;
        iterations after the first run only on the points not yet converged.
        """
        n = row.size
        conv = np.zeros(n, dtype=bool)
        act = None
        for _ in range(max_iter):
            if act is None:
                step, ok = self._root_step(X, row, tol_px, work, n)
                row += step
                if ok.all():
                    conv[:] = True
                    break
                alive = np.isfinite(row) & (np.abs(row) < 1e12)
                conv[ok & alive] = True
                act = np.flatnonzero(~ok & alive)
            else:
                m = act.size
                sub = _Work(m, 20)
                Xa = [x[act] for x in X]
                ra = row[act]
                step, ok = self._root_step(Xa, ra, tol_px, sub, m)
                ra += step
                row[act] = ra
                alive = np.isfinite(ra) & (np.abs(ra) < 1e12)
                conv[act[ok & alive]] = True
                act = act[~ok & alive]
            if act.size == 0:
                break
        return conv


class _InitialProjection:
    """The initial row estimate of :meth:`PushbroomModel.project`: a least-squares
    polynomial ``row(x, y, z)`` of total degree 2 or 3 in the normalised longitude,
    latitude and height, fitted once per model on a grid of localized points (the
    paper's P0, eq. 16–19, is a quadratic in (lon, lat) at two heights blended linearly
    in h; far off nadir the parallax is not linear in h and P0 misses by tens of rows).

    The lowest degree whose largest error on check points (between the fit nodes) is
    below :attr:`_CELL_FRACTION` of a row-table cell is kept, so that almost every point
    starts in the cell of its solution and the row solve needs one evaluation.
    """

    _CELL_FRACTION = 0.01
    _H_RANGE = (-1000.0, 10000.0)  # heights of the fit (m), Dead Sea to Everest and more

    def __init__(self, model: PushbroomModel, n: int = 11, n_h: int = 6) -> None:
        self.row_c = 0.5 * (model.extent_rows - 1)
        self.coef: Optional[list] = None  # nested z-coefficients, see _eval
        self.degree = 0
        self.max_error_rows = np.inf
        rows = np.linspace(0, model.extent_rows - 1, n)
        cols = np.linspace(0, model.instrument.n_cols - 1, n)
        hs = np.linspace(*self._H_RANGE, n_h)
        R, C, H = (a.ravel() for a in np.meshgrid(rows, cols, hs, indexing="ij"))
        lon, lat = model.localize(R, C, H, workers=1)
        ok = np.isfinite(lon) & np.isfinite(lat)
        if ok.sum() < 20:
            return
        lon_c, lat_c = model.localize(self.row_c, cast(float, model.instrument.principal_point_col))
        if not (np.isfinite(lon_c) and np.isfinite(lat_c)):
            lon_c, lat_c = float(np.mean(lon[ok])), float(np.mean(lat[ok]))
        self.lon_c, self.lat_c = float(lon_c), float(lat_c)
        x = wrap_lon_deg(lon[ok] - self.lon_c)
        y = lat[ok] - self.lat_c
        self.sx = max(float(np.abs(x).max()), 1e-9)
        self.sy = max(float(np.abs(y).max()), 1e-9)
        self.hc = 0.5 * (self._H_RANGE[0] + self._H_RANGE[1])
        self.sh = 0.5 * (self._H_RANGE[1] - self._H_RANGE[0])
        xn, yn, zn = x / self.sx, y / self.sy, (H[ok] - self.hc) / self.sh
        # check points halfway between the nodes
        rc = 0.5 * (rows[1:] + rows[:-1])
        cc = 0.5 * (cols[1:] + cols[:-1])
        hc = 0.5 * (hs[1:] + hs[:-1])
        Rk, Ck, Hk = (a.ravel() for a in np.meshgrid(rc, cc, hc, indexing="ij"))
        lk, bk = model.localize(Rk, Ck, Hk, workers=1)
        okk = np.isfinite(lk) & np.isfinite(bk)
        xk = wrap_lon_deg(lk[okk] - self.lon_c) / self.sx
        yk, zk = (bk[okk] - self.lat_c) / self.sy, (Hk[okk] - self.hc) / self.sh
        limit = self._CELL_FRACTION * model.table.step
        for degree in (2, 3):
            terms = _terms(degree)
            A = np.stack([xn**i * yn**j * zn**k for i, j, k in terms], axis=-1)
            c, *_ = np.linalg.lstsq(A, R[ok], rcond=None)
            coef = _nest(terms, c, degree)
            err = np.abs(_eval(coef, xk, yk, zk) - Rk[okk]).max() if okk.any() else 0.0
            if err < self.max_error_rows:
                self.coef, self.degree, self.max_error_rows = coef, degree, float(err)
            if err <= limit:
                break

    def compiled_params(self):
        """``(K, p)`` for the compiled kernel: the coefficients zero-padded to a
        ``(D + 1)^3`` array ``K[i, j, k]`` of ``x^i y^j z^k`` (the same nested Horner
        evaluation), and ``p = (row_c, lon_c, lat_c, 1/sx, 1/sy, hc, 1/sh, D)``, ``D =
        -1`` for the constant ``row_c``.  Cached."""
        got = getattr(self, "_compiled", None)
        if got is None:
            if self.coef is None:
                K = np.zeros((1, 1, 1))
                p = np.array([self.row_c, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, -1.0])
            else:
                D = len(self.coef) - 1
                K = np.zeros((D + 1, D + 1, D + 1))
                for i, ci in enumerate(self.coef):
                    for j, cz in enumerate(ci):
                        K[i, j, : len(cz)] = cz
                p = np.array(
                    [
                        self.row_c,
                        self.lon_c,
                        self.lat_c,
                        1.0 / self.sx,
                        1.0 / self.sy,
                        self.hc,
                        1.0 / self.sh,
                        float(D),
                    ]
                )
            got = (K, p)
            self._compiled = got
        return got

    def __call__(self, lon, lat, h, *, out=None, work=None):
        """Initial row estimate at (lon_deg, lat_deg, h), written into ``out``;
        ``work``: five scratch arrays of the same shape (optional)."""
        if out is None:
            out = np.empty(np.broadcast(lon, lat, h).shape)
        if self.coef is None:
            out[...] = self.row_c
            return out
        if work is None:
            work = [np.empty(out.shape) for _ in range(5)]
        x, y, z, t, r = work
        lon_offset_deg_into(lon, self.lon_c, x, t)
        x *= 1.0 / self.sx
        np.subtract(lat, self.lat_c, out=y)
        y *= 1.0 / self.sy
        np.subtract(h, self.hc, out=z)
        z *= 1.0 / self.sh
        return _eval(self.coef, x, y, z, out=out, t=t, r=r)


def _terms(degree):
    """Exponents (i, j, k) of the monomials x^i y^j z^k of total degree <= ``degree``."""
    return [
        (i, j, k)
        for i in range(degree + 1)
        for j in range(degree + 1 - i)
        for k in range(degree + 1 - i - j)
    ]


def _nest(terms, c, degree):
    """Coefficients as ``coef[i][j] = [c_ij0, c_ij1, ...]`` (z-coefficients of x^i y^j)."""
    coef = [
        [[0.0] * (degree + 1 - i - j) for j in range(degree + 1 - i)] for i in range(degree + 1)
    ]
    for (i, j, k), v in zip(terms, c):
        coef[i][j][k] = float(v)
    return coef


def _eval(coef, x, y, z, out=None, t=None, r=None):
    """Nested Horner evaluation of ``sum c_ijk x^i y^j z^k`` (``coef`` from
    :func:`_nest`) into ``out``, with scratch arrays ``t`` and ``r``."""
    if out is None:
        out, t, r = (np.empty(np.shape(x)) for _ in range(3))
    degree = len(coef) - 1
    for i in range(degree, -1, -1):
        q = _eval_yz(coef[i], y, z, t, r)
        if i == degree:
            out[...] = q
        else:
            out *= x
            out += q
    return out


def _eval_yz(ci, y, z, t, r):
    """``sum_j y^j R_j(z)`` (Horner in y, then z); a scalar when it is constant."""
    acc = None
    for j in range(len(ci) - 1, -1, -1):
        rz = _eval_z(ci[j], z, r)
        if acc is None:
            if not isinstance(rz, np.ndarray):
                if j == 0:
                    return rz
                t[...] = rz
            else:
                np.copyto(t, rz)
            acc = t
        else:
            acc *= y
            acc += rz
    return acc


def _eval_z(cz, z, r):
    """``sum_k cz[k] z^k`` into ``r`` (a float when of degree 0)."""
    if len(cz) == 1:
        return cz[0]
    np.multiply(z, cz[-1], out=r)
    for k in range(len(cz) - 2, 0, -1):
        r += cz[k]
        r *= z
    r += cz[0]
    return r
