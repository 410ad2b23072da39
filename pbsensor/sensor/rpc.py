"""Rational polynomial camera models (RPC00B): the model, its evaluation and its GDAL metadata.

An RPC maps ground coordinates to image coordinates with ratios of cubic polynomials
of normalised longitude ``L``, latitude ``P`` and height ``H``::

    row = LINE_OFF + LINE_SCALE * num_line(L, P, H) / den_line(L, P, H)
    col = SAMP_OFF + SAMP_SCALE * num_samp(L, P, H) / den_samp(L, P, H)
    L = (lon - LONG_OFF) / LONG_SCALE,  P = (lat - LAT_OFF) / LAT_SCALE,
    H = (h - HEIGHT_OFF) / HEIGHT_SCALE

with GDAL's (and NITF RPC00B's) term order 1, L, P, H, LP, LH, PH, L², P², H², PLH, L³,
LP², LH², L²P, P³, PH², L²H, P²H, H³.  ``row``/``col`` follow pbsensor's convention
(and RPC00B's): integer values are pixel *centres*, (0, 0) is the centre of the
top-left pixel.  GDAL's pixel space puts (0, 0) at the top-left *corner*, so GDAL's RPC
transformer reports ``pixel = col + 0.5``, ``line = row + 0.5``.

The fit of an RPC to a physical model is :func:`pbsensor.gis.rpc_fit.fit_rpc`; RPC files
are read and written by :mod:`pbsensor.io.rpc_files`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .._batch import finish, flatten
from .._limits import parse_number
from .._parallel import run_chunks
from ..enums import Status
from ..errors import RpcError
from ..geodesy.lon import wrap_lon_deg
from .terrain import localize_dem_option

__all__ = [
    "TERM_ORDER",
    "rpc_monomials",
    "RPC",
    "SCALAR_KEYS",
    "COEFF_KEYS",
    "rpc_to_gdal_metadata",
    "rpc_from_gdal_metadata",
]

#: The 20 terms in GDAL / RPC00B order.
TERM_ORDER = (
    "1",
    "L",
    "P",
    "H",
    "LP",
    "LH",
    "PH",
    "L2",
    "P2",
    "H2",
    "PLH",
    "L3",
    "LP2",
    "LH2",
    "L2P",
    "P3",
    "PH2",
    "L2H",
    "P2H",
    "H3",
)


_CHUNK = 1 << 17


def rpc_monomials(L, P, H):
    """The 20 RPC00B monomials of normalised (L, P, H), stacked first: shape (20, ...).

    Examples
    --------
    >>> m = rpc_monomials(2.0, 3.0, 5.0)
    >>> [float(v) for v in m[[0, 1, 10, 19]]]   # 1, L, PLH, H^3
    [1.0, 2.0, 30.0, 125.0]
    """
    L = np.asarray(L, dtype=float)
    P = np.asarray(P, dtype=float)
    H = np.asarray(H, dtype=float)
    L, P, H = np.broadcast_arrays(L, P, H)
    out = np.empty((20,) + L.shape)
    LL, PP, HH = L * L, P * P, H * H
    out[0] = 1.0
    out[1] = L
    out[2] = P
    out[3] = H
    out[4] = L * P
    out[5] = L * H
    out[6] = P * H
    out[7] = LL
    out[8] = PP
    out[9] = HH
    out[10] = out[4] * H
    out[11] = LL * L
    out[12] = L * PP
    out[13] = L * HH
    out[14] = LL * P
    out[15] = PP * P
    out[16] = P * HH
    out[17] = LL * H
    out[18] = PP * H
    out[19] = HH * H
    return out


def _monomial_derivatives(L, P, H):
    """d/dL and d/dP of the 20 monomials (each (20, n))."""
    z = np.zeros_like(L)
    one = np.ones_like(L)
    dL = np.stack(
        [
            z,
            one,
            z,
            z,
            P,
            H,
            z,
            2 * L,
            z,
            z,
            P * H,
            3 * L * L,
            P * P,
            H * H,
            2 * L * P,
            z,
            z,
            2 * L * H,
            z,
            z,
        ]
    )
    dP = np.stack(
        [
            z,
            z,
            one,
            z,
            L,
            z,
            H,
            z,
            2 * P,
            z,
            L * H,
            z,
            2 * L * P,
            z,
            L * L,
            3 * P * P,
            H * H,
            z,
            2 * P * H,
            z,
        ]
    )
    return dL, dP


def _coeffs(values, name):
    try:
        arr = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise RpcError(f"expected 20 numbers, got {values!r}", field=name) from None
    if arr.size != 20:
        raise RpcError(f"expected 20 coefficients, got {arr.size}", field=name)
    if not np.all(np.isfinite(arr)):
        raise RpcError("coefficients must be finite numbers", field=name)
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class RPC:
    """A rational polynomial camera (RPC00B) in pbsensor's pixel convention.

    Parameters
    ----------
    line_off, samp_off, lat_off, long_off, height_off : float
        Offsets (row and col count from the centre of the top-left pixel; degrees;
        metres).
    line_scale, samp_scale, lat_scale, long_scale, height_scale : float
        Scales (non-zero).
    line_num, line_den, samp_num, samp_den : sequence of 20 floats
        Coefficients in GDAL's term order (:data:`TERM_ORDER`).
    err_bias, err_rand : float
        RPC00B error estimates (metres; -1 when unknown).
    min_long, min_lat, max_long, max_lat : float, optional
        Validity domain of the ground coordinates (degrees), if known.
    n_rows, n_cols : int, optional
        Size of the image the RPC describes, if known.
    sensor : str
        Free-form label of the sensor/source.

    Notes
    -----
    ``project`` (ground -> image) is the closed-form rational function; ``localize``
    (image -> ground) inverts it by damped Newton iterations, vectorized, with a
    per-point status (``Status.NOT_CONVERGED`` where it fails).  So an RPC can stand in
    for a physical model wherever only ``localize``/``project`` are needed (footprints,
    refits).

    Examples
    --------
    >>> import pbsensor
    >>> rpc, report = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> row, col = rpc.project(*rpc.localize(100.0, 200.0, 50.0), 50.0)
    >>> round(row, 6), round(col, 6)
    (100.0, 200.0)
    """

    line_off: float
    samp_off: float
    lat_off: float
    long_off: float
    height_off: float
    line_scale: float
    samp_scale: float
    lat_scale: float
    long_scale: float
    height_scale: float
    line_num: Tuple[float, ...]
    line_den: Tuple[float, ...]
    samp_num: Tuple[float, ...]
    samp_den: Tuple[float, ...]
    err_bias: float = -1.0
    err_rand: float = -1.0
    min_long: Optional[float] = None
    min_lat: Optional[float] = None
    max_long: Optional[float] = None
    max_lat: Optional[float] = None
    n_rows: Optional[int] = None
    n_cols: Optional[int] = None
    sensor: str = ""
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    #: ``project`` is a closed form, much cheaper than ``localize`` (terrain.py uses it)
    closed_form_project = True

    def __post_init__(self):
        for name in (
            "line_off",
            "samp_off",
            "lat_off",
            "long_off",
            "height_off",
            "line_scale",
            "samp_scale",
            "lat_scale",
            "long_scale",
            "height_scale",
            "err_bias",
            "err_rand",
        ):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise RpcError(f"expected a number, got {v!r}", field=name.upper()) from None
            if not math.isfinite(v):
                raise RpcError(f"expected a finite number, got {v!r}", field=name.upper())
            if name.endswith("_scale") and v == 0.0:
                raise RpcError("scale must not be zero", field=name.upper())
            object.__setattr__(self, name, v)
        for name in ("line_num", "line_den", "samp_num", "samp_den"):
            object.__setattr__(self, name, _coeffs(getattr(self, name), name.upper() + "_COEFF"))
        for name in ("min_long", "min_lat", "max_long", "max_lat"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, float(v))
        for name in ("n_rows", "n_cols"):
            v = getattr(self, name)
            if v is not None:
                if int(v) != v or v < 1:
                    raise RpcError(f"expected a positive integer, got {v!r}", field=name)
                object.__setattr__(self, name, int(v))

    # -- helpers ------------------------------------------------------------
    def replace(self, **changes: Any) -> "RPC":
        """A new RPC with some fields replaced."""
        return dataclasses.replace(self, **changes)

    @property
    def _arrays(self):
        a = self._cache.get("arrays")
        if a is None:
            a = np.array([self.line_num, self.line_den, self.samp_num, self.samp_den])
            self._cache["arrays"] = a
        return a

    @property
    def extent_rows(self) -> int:
        """Rows of the image (``n_rows`` or ``2 * LINE_OFF + 1``)."""
        if self.n_rows is not None:
            return self.n_rows
        return max(1, int(round(2.0 * self.line_off + 1.0)))

    @property
    def extent_cols(self) -> int:
        """Columns of the image (``n_cols`` or ``2 * SAMP_OFF + 1``)."""
        if self.n_cols is not None:
            return self.n_cols
        return max(1, int(round(2.0 * self.samp_off + 1.0)))

    def normalise_ground(self, lon_deg, lat_deg, h):
        """Normalised (L, P, H); longitudes are taken modulo 360° around LONG_OFF."""
        L = wrap_lon_deg(np.asarray(lon_deg, dtype=float) - self.long_off) / self.long_scale
        P = (np.asarray(lat_deg, dtype=float) - self.lat_off) / self.lat_scale
        H = (np.asarray(h, dtype=float) - self.height_off) / self.height_scale
        return L, P, H

    def _ratios(self, L, P, H):
        M = rpc_monomials(L, P, H)
        v = np.tensordot(self._arrays, M, axes=(1, 0))  # (4, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            rn = v[0] / v[1]
            cn = v[2] / v[3]
        return rn, cn, M, v

    # -- ground -> image ------------------------------------------------------
    def project(
        self,
        lon_deg: ArrayLike,
        lat_deg: ArrayLike,
        h: ArrayLike = 0.0,
        *,
        return_status: bool = False,
        errcheck: bool = False,
        workers: Optional[int] = None,
    ) -> tuple:
        """Ground -> image: (lon_deg, lat_deg, h) -> (row, col), closed form.

        Parameters
        ----------
        lon_deg, lat_deg, h : array_like
            Ground coordinates (broadcast together).
        return_status : bool
            Also return int8 :class:`~pbsensor.Status` codes (INVALID_INPUT for NaN
            input, NOT_CONVERGED where a denominator vanishes).
        errcheck : bool
            Raise :class:`ProjectionError` when any point fails.
        workers : int, optional
            Threads for the chunks (default ``PBSENSOR_NUM_THREADS`` or the cores
            available); the result does not depend on it.

        Returns
        -------
        row, col : float or ndarray

        Examples
        --------
        >>> import pbsensor
        >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
        >>> row, col = rpc.project(rpc.long_off, rpc.lat_off, rpc.height_off)
        """
        (lo, la, hh), shape, scalar = flatten(lon_deg, lat_deg, h)
        n = lo.size
        row = np.empty(n)
        col = np.empty(n)
        _ = self._arrays  # cached once, before the threads share it

        def kernel(sl, _buf):
            L, P, H = self.normalise_ground(lo[sl], la[sl], hh[sl])
            rn, cn, _, _ = self._ratios(L, P, H)
            row[sl] = self.line_off + self.line_scale * rn
            col[sl] = self.samp_off + self.samp_scale * cn

        run_chunks(kernel, n, _CHUNK, workers=workers)
        status = np.zeros(n, dtype=np.int8)
        bad_in = ~(np.isfinite(lo) & np.isfinite(la) & np.isfinite(hh))
        bad_out = ~(np.isfinite(row) & np.isfinite(col)) & ~bad_in
        status[bad_in] = Status.INVALID_INPUT
        status[bad_out] = Status.NOT_CONVERGED
        row[status != 0] = np.nan
        col[status != 0] = np.nan
        return finish((row, col), status, shape, scalar, return_status, errcheck, "RPC project")

    # -- image -> ground ------------------------------------------------------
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
        tol_px: float = 1e-9,
        max_iter: int = 40,
        workers: Optional[int] = None,
    ) -> tuple:
        """Image -> ground: (row, col, h) -> (lon_deg, lat_deg) by damped Newton.

        Solves ``project(lon, lat, h) = (row, col)`` for (lon, lat) with the analytic
        Jacobian of the rational functions, started at the normalised centre, with
        step halving when the residual grows.

        Parameters
        ----------
        row, col, h : array_like
            Image coordinates (pixel centres are integers) and height (m).
        dem : path, DemGrid or sampler, optional
            Localize on this DEM instead of at the height ``h`` (which must then be
            left out): the first intersection of the line of sight with the terrain
            (:func:`pbsensor.sensor.terrain.localize_on_dem`); the result is then
            ``lon_deg, lat_deg, h``.
        geoid : str or path, optional
            With ``dem``: the geoid its heights refer to (default: the file's
            vertical CRS, if any).
        return_status : bool
            Also return int8 status codes (NOT_CONVERGED where the residual did not get
            below ``tol_px`` within ``max_iter`` iterations; INVALID_INPUT for NaN).
        errcheck : bool
            Raise :class:`ProjectionError` when any point fails.
        tol_px : float
            Convergence tolerance on the image residual (px).
        max_iter : int
            Newton iterations.
        workers : int, optional
            Threads for the chunks (default ``PBSENSOR_NUM_THREADS`` or the cores
            available); the result does not depend on it.

        Returns
        -------
        lon_deg, lat_deg : float or ndarray
            NaN where the inversion failed.

        Examples
        --------
        >>> import pbsensor
        >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
        >>> lon, lat = rpc.localize(0.0, 0.0, 0.0)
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
        lon = np.full(n, np.nan)
        lat = np.full(n, np.nan)
        status = np.zeros(n, dtype=np.int8)
        _ = self._arrays  # cached once, before the threads share it

        def kernel(sl, _buf):
            self._localize_chunk(
                r[sl], c[sl], hh[sl], lon[sl], lat[sl], status[sl], tol_px, max_iter
            )

        run_chunks(kernel, n, _CHUNK, workers=workers)
        return finish((lon, lat), status, shape, scalar, return_status, errcheck, "RPC localize")

    def _localize_chunk(self, r, c, h, lon_out, lat_out, st_out, tol_px, max_iter):
        good = np.isfinite(r) & np.isfinite(c) & np.isfinite(h)
        st_out[~good] = Status.INVALID_INPUT
        idx = np.flatnonzero(good)
        if idx.size == 0:
            return
        tr = (r[idx] - self.line_off) / self.line_scale
        tc = (c[idx] - self.samp_off) / self.samp_scale
        H = (h[idx] - self.height_off) / self.height_scale
        L = np.zeros(idx.size)
        P = np.zeros(idx.size)
        A = self._arrays
        sr, sc = abs(self.line_scale), abs(self.samp_scale)

        def residual(L_, P_, H_, tr_, tc_):
            rn, cn, M, v = self._ratios(L_, P_, H_)
            return rn - tr_, cn - tc_, M, v

        er, ec, M, v = residual(L, P, H, tr, tc)
        err = np.hypot(er * sr, ec * sc)
        done = np.zeros(idx.size, dtype=bool)
        act = np.arange(idx.size)
        for _ in range(max_iter):
            conv = err[act] <= tol_px
            done[act[conv]] = True
            act = act[~conv & np.isfinite(err[act])]
            if act.size == 0:
                break
            La, Pa, Ha = L[act], P[act], H[act]
            va = v[:, act]
            dL, dP = _monomial_derivatives(La, Pa, Ha)
            dv_L = A @ dL
            dv_P = A @ dP
            with np.errstate(divide="ignore", invalid="ignore"):
                # d(num/den) = (dnum * den - num * dden) / den^2
                jrl = (dv_L[0] * va[1] - va[0] * dv_L[1]) / (va[1] * va[1])
                jrp = (dv_P[0] * va[1] - va[0] * dv_P[1]) / (va[1] * va[1])
                jcl = (dv_L[2] * va[3] - va[2] * dv_L[3]) / (va[3] * va[3])
                jcp = (dv_P[2] * va[3] - va[2] * dv_P[3]) / (va[3] * va[3])
                det = jrl * jcp - jrp * jcl
                dLs = -(jcp * er[act] - jrp * ec[act]) / det
                dPs = -(-jcl * er[act] + jrl * ec[act]) / det
            ok = np.isfinite(dLs) & np.isfinite(dPs)
            dLs = np.where(ok, dLs, 0.0)
            dPs = np.where(ok, dPs, 0.0)
            old = err[act]
            step = np.ones(act.size)
            newL, newP = La + dLs, Pa + dPs
            ner, nec, nM, nv = residual(newL, newP, Ha, tr[act], tc[act])
            nerr = np.hypot(ner * sr, nec * sc)
            for _half in range(8):  # backtracking where the step made things worse
                worse = ~(nerr <= old) & ok
                if not worse.any():
                    break
                step[worse] *= 0.5
                w = np.flatnonzero(worse)
                newL[w] = La[w] + step[w] * dLs[w]
                newP[w] = Pa[w] + step[w] * dPs[w]
                e1, e2, m_, v_ = residual(newL[w], newP[w], Ha[w], tr[act[w]], tc[act[w]])
                ner[w], nec[w] = e1, e2
                nM[:, w], nv[:, w] = m_, v_
                nerr[w] = np.hypot(e1 * sr, e2 * sc)
            stuck = ~ok | ~(nerr <= old)
            upd = ~stuck
            ua = act[upd]
            L[ua], P[ua] = newL[upd], newP[upd]
            er[ua], ec[ua], err[ua] = ner[upd], nec[upd], nerr[upd]
            M[:, ua], v[:, ua] = nM[:, upd], nv[:, upd]
            act = act[upd]
        done |= err <= tol_px
        gi = idx[done]
        lon_out[gi] = wrap_lon_deg(self.long_off + self.long_scale * L[done])
        lat_out[gi] = self.lat_off + self.lat_scale * P[done]
        st_out[idx[~done]] = Status.NOT_CONVERGED

    # -- GDAL metadata --------------------------------------------------------
    def to_gdal(self) -> dict:
        """The GDAL RPC metadata domain (``{"LINE_OFF": "...", ...}``, values %.15g)."""
        return rpc_to_gdal_metadata(self)

    @classmethod
    def from_gdal(
        cls, metadata: dict, *, path: str | os.PathLike[str] | None = None, **extra: Any
    ) -> "RPC":
        """An RPC from a GDAL RPC metadata dict (raises :class:`RpcError` naming the key)."""
        return rpc_from_gdal_metadata(metadata, path=path, **extra)


# ---------------------------------------------------------------------------
# GDAL metadata dicts
# ---------------------------------------------------------------------------

#: scalar keys in the order GDAL writes them to ``_RPC.TXT``
SCALAR_KEYS = (
    "ERR_BIAS",
    "ERR_RAND",
    "LINE_OFF",
    "SAMP_OFF",
    "LAT_OFF",
    "LONG_OFF",
    "HEIGHT_OFF",
    "LINE_SCALE",
    "SAMP_SCALE",
    "LAT_SCALE",
    "LONG_SCALE",
    "HEIGHT_SCALE",
)


COEFF_KEYS = ("LINE_NUM_COEFF", "LINE_DEN_COEFF", "SAMP_NUM_COEFF", "SAMP_DEN_COEFF")


_REQUIRED = SCALAR_KEYS[2:] + COEFF_KEYS


_FIELD = {
    "LINE_OFF": "line_off",
    "SAMP_OFF": "samp_off",
    "LAT_OFF": "lat_off",
    "LONG_OFF": "long_off",
    "HEIGHT_OFF": "height_off",
    "LINE_SCALE": "line_scale",
    "SAMP_SCALE": "samp_scale",
    "LAT_SCALE": "lat_scale",
    "LONG_SCALE": "long_scale",
    "HEIGHT_SCALE": "height_scale",
    "LINE_NUM_COEFF": "line_num",
    "LINE_DEN_COEFF": "line_den",
    "SAMP_NUM_COEFF": "samp_num",
    "SAMP_DEN_COEFF": "samp_den",
}


def _g(x: float) -> str:
    return f"{float(x):.15g}"


def rpc_to_gdal_metadata(rpc: RPC) -> dict:
    """GDAL ``RPC`` metadata domain of ``rpc`` (all values ``%.15g`` strings).

    Examples
    --------
    >>> import pbsensor
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> md = rpc_to_gdal_metadata(rpc)
    >>> len(md["LINE_NUM_COEFF"].split())
    20
    """
    md = {}
    for key in SCALAR_KEYS:
        md[key] = _g(getattr(rpc, key.lower()))
    for key in COEFF_KEYS:
        md[key] = " ".join(_g(v) for v in getattr(rpc, _FIELD[key]))
    for key in ("MIN_LONG", "MIN_LAT", "MAX_LONG", "MAX_LAT"):
        v = getattr(rpc, key.lower())
        if v is not None:
            md[key] = _g(v)
    return md


#: the unit words a vendor RPC text may put after a value (IKONOS: ``+005124.00 pixels``)
_RPC_UNITS = {
    "pixel",
    "pixels",
    "degree",
    "degrees",
    "deg",
    "meter",
    "meters",
    "metre",
    "metres",
    "m",
}


def _number(text, key, path, record=None):
    m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z]*)\s*", str(text))
    if not m or (m.group(2) and m.group(2).lower() not in _RPC_UNITS):
        raise RpcError(
            f"expected a number, got {str(text).strip()[:40]!r}",
            path=path,
            record=record,
            field=key,
        )
    return parse_number(m.group(1), path=path, record=record, field=key, error=RpcError)


def rpc_from_gdal_metadata(
    md: dict,
    *,
    path: str | os.PathLike[str] | None = None,
    line_offset_shift: float = 0.0,
    **extra: Any,
) -> RPC:
    """Build an :class:`RPC` from a GDAL-style metadata dict.

    Raises
    ------
    RpcError
        Naming the file and the missing or malformed key.

    Examples
    --------
    >>> import pbsensor
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> rpc_from_gdal_metadata(rpc.to_gdal()).line_num == rpc.line_num
    True
    """
    md = {str(k).upper(): v for k, v in md.items()}
    missing = [k for k in _REQUIRED if k not in md]
    if missing:
        raise RpcError(
            f"missing RPC key{'s' if len(missing) > 1 else ''} {', '.join(missing)}",
            path=path,
            field=missing[0],
        )
    kw = {}
    for key in _REQUIRED[:10]:
        kw[_FIELD[key]] = _number(md[key], key, path)
    for key in ("LINE_OFF", "SAMP_OFF"):
        kw[_FIELD[key]] -= line_offset_shift
    for key in COEFF_KEYS:
        items = str(md[key]).replace(",", " ").split()
        if len(items) != 20:
            raise RpcError(f"expected 20 coefficients, got {len(items)}", path=path, field=key)
        kw[_FIELD[key]] = tuple(_number(v, key, path) for v in items)
        if key.endswith("_DEN_COEFF") and not any(kw[_FIELD[key]]):
            raise RpcError(
                "every denominator coefficient is zero (the RPC divides by zero)",
                path=path,
                field=key,
            )
    for key in ("ERR_BIAS", "ERR_RAND"):
        if key in md and str(md[key]).strip():
            kw[key.lower()] = _number(md[key], key, path)
    for key in ("MIN_LONG", "MIN_LAT", "MAX_LONG", "MAX_LAT"):
        if key in md and str(md[key]).strip():
            kw[key.lower()] = _number(md[key], key, path)
    kw.update(extra)
    for key in ("LINE_SCALE", "SAMP_SCALE", "LAT_SCALE", "LONG_SCALE", "HEIGHT_SCALE"):
        if kw[_FIELD[key]] == 0:
            raise RpcError("scale must not be zero", path=path, field=key)
    try:
        return RPC(**kw)
    except RpcError as exc:
        raise RpcError(exc.message, path=path, field=exc.field) from None
