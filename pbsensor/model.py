"""The pushbroom camera model: localization L and projection P (IPOL §2.4).

Speed comes from one observation: every time-dependent quantity of the model (satellite
position S, camera axes in the Earth-fixed frame) depends on the row only.  The model
tabulates them exactly at a fine row spacing (one row by default, refined automatically
until linear interpolation is exact to < 1e-6 mm and < 1e-12 rad) and interpolates
linearly, so ``localize`` costs a handful of array operations per point and ``project``
solves the 1-D equation "the view plane at time t contains X" by Newton's method on the
(piecewise-linear) tabulated plane, then gets the column in closed form.  Rows outside
the tabulated span are evaluated exactly (slower, same results).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .attitude import PolynomialAttitude
from .earth import SphericalEarth, Status
from .errors import ProjectionError
from .instrument import Instrument

__all__ = ["PushbroomModel", "Status"]

# Column layout of the row table (component-first rows of a (15, n) array).
_S = (0, 1, 2)
_EX = (3, 4, 5)
_EY = (6, 7, 8)
_EZ = (9, 10, 11)
_QX, _QY, _QZ = 12, 13, 14
_NCOL = 15

_CHUNK = 1 << 16
_POS_TOL_M = 1e-6  # table interpolation tolerance on S (m)
_DIR_TOL = 1e-12  # table interpolation tolerance on camera axes (rad)


class _RowTable:
    """Exact per-row quantities at nodes ``lo + k * step`` (k = 0 … n-1)."""

    def __init__(self, model, lo, hi, step):
        self.step = float(step)
        n = int(np.ceil((hi - lo) / step)) + 1
        self.n = n
        self.lo = float(lo)
        self.inv_step = 1.0 / self.step
        rows = self.lo + self.step * np.arange(n)
        self.v = model._exact_columns(rows)
        self.dv = np.diff(self.v, axis=1)

    def interpolation_error(self, model):
        """Largest position (m) and axis (rad) error at cell midpoints (sampled)."""
        k = np.unique(np.linspace(0, self.n - 2, min(self.n - 1, 4096)).astype(int))
        rows = self.lo + self.step * (k + 0.5)
        exact = model._exact_columns(rows)
        approx = self.v[:, k] + 0.5 * self.dv[:, k]
        err = np.abs(exact - approx)
        return err[list(_S)].max(), err[3:12].max()


@dataclass(frozen=True)
class PushbroomModel:
    """Physical model of an orbiting pushbroom camera.

    Parameters
    ----------
    instrument : Instrument
        Focal length, pixel size, number of columns, dwell time, principal point.
    orbit : platform
        Any platform with ``state(t, earth) -> (S, P)``, e.g. :class:`CircularOrbit`.
    attitude : PolynomialAttitude
        Roll, pitch, yaw of the camera in the local orbital frame.
    earth : SphericalEarth, optional
        Earth model (default: the paper's sphere).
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
    orbit: object
    attitude: PolynomialAttitude
    earth: SphericalEarth = SphericalEarth()
    n_rows: Optional[int] = None
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.n_rows is not None:
            if int(self.n_rows) != self.n_rows or self.n_rows < 1:
                raise ValueError(f"n_rows must be a positive integer, got {self.n_rows!r}")
            object.__setattr__(self, "n_rows", int(self.n_rows))

    # -- derived models ----------------------------------------------------
    def replace(self, **changes) -> "PushbroomModel":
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
        tab = self._cache.get("table")
        if tab is None:
            n = self.extent_rows
            margin = max(512.0, 0.25 * n)
            step = 1.0
            for _ in range(8):
                tab = _RowTable(self, -margin, n - 1 + margin, step)
                pos_err, dir_err = tab.interpolation_error(self)
                if pos_err <= _POS_TOL_M and dir_err <= _DIR_TOL:
                    break
                step /= 2.0
            self._cache["table"] = tab
        return tab

    def _cells(self, rows, cols):
        """Cell index data for ``rows`` (1-D finite): (node row, f, V0, DV) for ``cols``.

        ``value = V0 + f * DV`` interpolates linearly inside the cell; ``f`` in [0, 1)
        for rows inside the table.  Rows outside it get exact two-node cells.
        """
        tab = self.table
        u = (rows - tab.lo) * tab.inv_step
        i = np.floor(u)
        inside = (i >= 0) & (i <= tab.n - 2)
        if inside.all():
            ii = i.astype(np.intp)
            V0 = [tab.v[c].take(ii) for c in cols]
            DV = [tab.dv[c].take(ii) for c in cols]
        else:
            ii = np.where(inside, i, 0).astype(np.intp)
            V0 = [tab.v[c].take(ii) for c in cols]
            DV = [tab.dv[c].take(ii) for c in cols]
            out = ~inside
            nodes = tab.lo + tab.step * i[out]
            e0 = self._exact_columns(nodes)
            e1 = self._exact_columns(nodes + tab.step)
            for k, c in enumerate(cols):
                V0[k][out] = e0[c]
                DV[k][out] = e1[c] - e0[c]
        f = u - i
        return i, f, V0, DV

    def _interp(self, rows, cols):
        _, f, V0, DV = self._cells(rows, cols)
        for v0, dv in zip(V0, DV):
            dv *= f
            v0 += dv
        return V0

    # -- public API --------------------------------------------------------
    def ray(self, row, col, *, exact: bool = False):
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

    def localize(self, row, col, h=0.0, *, return_status: bool = False,
                 errcheck: bool = False):
        """Localization function L: (row, col, h) -> (lon_deg, lat_deg) (eq. 12–14).

        Parameters
        ----------
        row, col : array_like
            Image coordinates (any broadcastable shapes).
        h : array_like
            Height above the Earth model (m).
        return_status : bool
            Also return an int8 array of :class:`Status` codes.
        errcheck : bool
            Raise :class:`ProjectionError` if any point fails instead of returning NaN.

        Returns
        -------
        lon_deg, lat_deg : float or ndarray
            NaN where the ray misses the Earth (status says why).
        """
        arrays = [np.asarray(a, dtype=float) for a in (row, col, h)]
        scalar = all(a.ndim == 0 for a in arrays)
        b = np.broadcast(*arrays)
        shape = b.shape
        n = b.size
        r, c, hh = (np.broadcast_to(a, shape).ravel() for a in arrays)
        lon = np.empty(n)
        lat = np.empty(n)
        status = np.zeros(n, dtype=np.int8)
        for lo in range(0, n, _CHUNK):
            sl = slice(lo, min(n, lo + _CHUNK))
            self._localize_chunk(r[sl], c[sl], hh[sl], lon[sl], lat[sl], status[sl])
        return self._finish((lon, lat), status, shape, scalar, return_status, errcheck,
                            "localize")

    def _localize_chunk(self, r, c, h, lon_out, lat_out, st_out):
        good = np.isfinite(r) & np.isfinite(c) & np.isfinite(h)
        if not good.all():
            st_out[~good] = Status.INVALID_INPUT
            lon_out[~good] = np.nan
            lat_out[~good] = np.nan
            if not good.any():
                return
            r, c, h = r[good], c[good], h[good]
        V = self._interp(r, _S + _EY + _EZ)
        s = self.instrument.tan_look(c)
        d = np.empty((3, r.size))
        for k in range(3):
            np.multiply(V[3 + k], s, out=d[k])
            d[k] += V[6 + k]
        S = np.array(V[0:3])
        X, st = self.earth.intersect(S, d, h)
        lon, lat = self.earth.surface_lonlat_deg(X, h)
        if good.all():
            lon_out[:] = lon
            lat_out[:] = lat
            st_out[:] = st
        else:
            lon_out[good] = lon
            lat_out[good] = lat
            st_out[good] = st

    def project(self, lon_deg, lat_deg, h=0.0, *, return_status: bool = False,
                errcheck: bool = False, tol_px: float = 1e-6, max_iter: int = 30):
        """Projection function P: (lon_deg, lat_deg, h) -> (row, col) (eq. 15–20).

        The row is the root of ``g(t) = e_x(t) . (X - S(t))`` (the view plane at time t
        contains X), found by Newton's method started from the paper's quadratic
        estimate P0 (eq. 16–19); the column follows in closed form from the direction of
        X in the camera frame at that time.

        Parameters
        ----------
        lon_deg, lat_deg, h : array_like
            Ground coordinates (any broadcastable shapes).
        return_status : bool
            Also return an int8 array of :class:`Status` codes.
        errcheck : bool
            Raise :class:`ProjectionError` if any point fails.
        tol_px : float
            Stopping tolerance on the row update (px).  The final error of the row
            table interpolation is far below it.
        max_iter : int
            Newton iterations before a point is declared not converged.

        Returns
        -------
        row, col : float or ndarray
            NaN where the point is behind the sensor, hidden by the Earth or did not
            converge (status says which).
        """
        arrays = [np.asarray(a, dtype=float) for a in (lon_deg, lat_deg, h)]
        scalar = all(a.ndim == 0 for a in arrays)
        b = np.broadcast(*arrays)
        shape = b.shape
        n = b.size
        lo_, la_, hh = (np.broadcast_to(a, shape).ravel() for a in arrays)
        row = np.empty(n)
        col = np.empty(n)
        status = np.zeros(n, dtype=np.int8)
        for lo in range(0, n, _CHUNK):
            sl = slice(lo, min(n, lo + _CHUNK))
            self._project_chunk(lo_[sl], la_[sl], hh[sl], row[sl], col[sl], status[sl],
                                tol_px, max_iter)
        return self._finish((row, col), status, shape, scalar, return_status, errcheck,
                            "project")

    # -- P0, eq. (16)-(19) -------------------------------------------------
    @property
    def initial_projection(self):
        """The paper's initial estimate P0 (eq. 16–19): a quadratic in (lon, lat) of the
        row at two heights, interpolated linearly in h.  Returns a callable."""
        p0 = self._cache.get("p0")
        if p0 is None:
            p0 = _InitialProjection(self)
            self._cache["p0"] = p0
        return p0

    def _project_chunk(self, lon, lat, h, row_out, col_out, st_out, tol_px, max_iter):
        good = np.isfinite(lon) & np.isfinite(lat) & np.isfinite(h)
        st = np.zeros(lon.size, dtype=np.int8)
        st[~good] = Status.INVALID_INPUT
        row = np.full(lon.size, np.nan)
        col = np.full(lon.size, np.nan)
        idx = np.flatnonzero(good)
        if idx.size:
            X = self.earth.to_cartesian(lon[idx], lat[idx], h[idx])
            r0 = self.initial_projection(lon[idx], lat[idx], h[idx])
            r_fin, f_fin, conv = self._solve_rows(X, r0, tol_px, max_iter)
            st[idx[~conv]] = Status.NOT_CONVERGED
            ok = np.flatnonzero(conv)
            if ok.size:
                Xo = X[:, ok]
                i, f, V0, DV = self._cells(r_fin[ok], _S + _EY + _EZ + (_QY, _QZ))
                for v0, dv in zip(V0, DV):
                    dv *= f
                    v0 += dv
                S = V0[0:3]
                vy = V0[3] * Xo[0] + V0[4] * Xo[1] + V0[5] * Xo[2] - V0[9]
                vz = V0[6] * Xo[0] + V0[7] * Xo[1] + V0[8] * Xo[2] - V0[10]
                behind = ~(vz > 0)
                # the ray from S must *enter* the surface at X: (X - S) . normal < 0
                nrm = self.earth.up(Xo)
                hidden = ((Xo[0] - S[0]) * nrm[0] + (Xo[1] - S[1]) * nrm[1]
                          + (Xo[2] - S[2]) * nrm[2]) > 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    c = self.instrument.col_from_tan(vy / vz)
                bad = behind | hidden
                gi = idx[ok]
                row[gi] = np.where(bad, np.nan, r_fin[ok])
                col[gi] = np.where(bad, np.nan, c)
                st[gi[hidden]] = Status.OCCLUDED
                st[gi[behind]] = Status.BEHIND_SENSOR
        row_out[:] = row
        col_out[:] = col
        st_out[:] = st

    def _solve_rows(self, X, r0, tol_px, max_iter):
        """Newton on g(row) = e_x . X - q_x, with the exact slope of the tabulated cell."""
        n = r0.size
        row = np.where(np.isfinite(r0), r0, 0.5 * self.extent_rows)
        conv = np.zeros(n, dtype=bool)
        act = np.arange(n)
        Xa = X
        ra = row.copy()
        tab = self.table
        eps = 1e-9
        for _ in range(max_iter):
            i, _f, V0, DV = self._cells(ra, _EX + (_QX,))
            g0 = V0[0] * Xa[0] + V0[1] * Xa[1] + V0[2] * Xa[2] - V0[3]
            g1 = DV[0] * Xa[0] + DV[1] * Xa[1] + DV[2] * Xa[2] - DV[3]
            with np.errstate(divide="ignore", invalid="ignore"):
                fn = -g0 / g1
            new = tab.lo + tab.step * (i + fn)
            done = ((fn >= -eps) & (fn <= 1.0 + eps)) | (np.abs(new - ra) < tol_px)
            finite = np.isfinite(new) & (np.abs(new) < 1e12)
            row[act] = np.where(finite, new, np.nan)
            conv[act] = done & finite
            keep = ~done & finite
            if not keep.any():
                break
            act = act[keep]
            Xa = Xa[:, keep]
            ra = new[keep]
        return row, None, conv

    # -- helpers -----------------------------------------------------------
    @staticmethod
    def _finish(values, status, shape, scalar, return_status, errcheck, what):
        if errcheck and status.any():
            bad = np.flatnonzero(status)
            code = status[bad[0]]
            raise ProjectionError(
                f"{what}: {bad.size} of {status.size} points failed; first at index "
                f"{int(bad[0])}: {Status.describe(code)}")
        if scalar:
            out = tuple(float(v[0]) for v in values)
            st = int(status[0])
        else:
            out = tuple(v.reshape(shape) for v in values)
            st = status.reshape(shape)
        return out + (st,) if return_status else out


class _InitialProjection:
    """P0 of eq. (16)–(19): least-squares quadratic row(lon, lat) at two heights."""

    def __init__(self, model: PushbroomModel, n: int = 9, heights=(0.0, 5000.0)):
        rows = np.linspace(0, model.extent_rows - 1, n)
        cols = np.linspace(0, model.instrument.n_cols - 1, n)
        R, C = np.meshgrid(rows, cols, indexing="ij")
        self.h1, self.h2 = heights
        self.mats = []
        lon_c, lat_c = model.localize(0.5 * (model.extent_rows - 1),
                                      model.instrument.principal_point_col, 0.0)
        self.lon_c = 0.0 if not np.isfinite(lon_c) else lon_c
        self.lat_c = 0.0 if not np.isfinite(lat_c) else lat_c
        self.row_c = 0.5 * (model.extent_rows - 1)
        for hh in heights:
            lon, lat = model.localize(R.ravel(), C.ravel(), hh)
            ok = np.isfinite(lon)
            if ok.sum() < 6:
                self.mats.append(None)
                continue
            A = self._design(lon[ok], lat[ok])
            coef, *_ = np.linalg.lstsq(A, R.ravel()[ok], rcond=None)
            self.mats.append(coef)

    def _design(self, lon, lat):
        x = (lon - self.lon_c + 180.0) % 360.0 - 180.0
        y = lat - self.lat_c
        return np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=-1)

    def __call__(self, lon, lat, h):
        if self.mats[0] is None or self.mats[1] is None:
            return np.full(np.shape(lon), self.row_c)
        x = (lon - self.lon_c + 180.0) % 360.0 - 180.0
        y = lat - self.lat_c
        def ev(c):
            return c[0] + x * (c[1] + c[3] * x + c[5] * y) + y * (c[2] + c[4] * y)
        w = (h - self.h1) / (self.h2 - self.h1)
        r1 = ev(self.mats[0])
        return r1 + w * (ev(self.mats[1]) - r1)
