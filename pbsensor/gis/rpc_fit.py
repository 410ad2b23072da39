"""Fit of a terrain-independent RPC to a physical model, and its check.

:func:`fit_rpc` fits a terrain-independent RPC to any model with ``localize`` (image
grid × height layers, normalised, regularised linear least squares reweighted by the
denominator — Tao & Hu 2001 —, polished by Gauss–Newton on the true residuals) and
reports its error on an independent check grid offset by half a step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from .._limits import check_height_range
from .._parallel import accepts_workers
from ..enums import Status
from ..errors import RpcError
from ..geodesy.lon import wrap_lon_deg
from ..sensor.rpc import RPC, rpc_monomials
from ._common import image_size, reference_height
from .dem import dem_height_range
from .options import RpcFitOptions, parse_height_range

__all__ = ["FitReport", "RpcFitOptions", "fit_rpc", "check_rpc"]


@dataclass(frozen=True)
class FitReport:
    """Accuracy of a fitted RPC on an independent check grid.

    The check grid is the fit grid offset by half a step in row, col and height.
    Ground->image errors compare ``rpc.project`` with the exact image point; image->
    ground errors invert the RPC and measure, in pixels, how far the exact model
    projects the result from where it started.
    """

    g2i_max_px: float
    g2i_rms_px: float
    i2g_max_px: float
    i2g_rms_px: float
    i2g_max_m: float
    fit_max_px: float
    n_fit_points: int
    n_check_points: int
    grid: Tuple[int, int, int]
    height_range: Tuple[float, float]
    n_failed: int
    iterations: int
    dem: Optional[str] = None

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["grid"] = list(self.grid)
        d["height_range"] = list(self.height_range)
        return d

    def __str__(self) -> str:
        lo, hi = self.height_range
        lines = [
            "RPC00B fit (terrain-independent)",
            f"  grid: {self.grid[0]} rows x {self.grid[1]} cols x {self.grid[2]} heights "
            f"({lo:g} .. {hi:g} m{', from the DEM' if self.dem else ''}), "
            f"{self.n_fit_points} points",
            f"  check grid (half-step offset): {self.n_check_points} points"
            + (f", {self.n_failed} failed" if self.n_failed else ""),
            "                      max (px)     RMS (px)",
            f"  ground -> image  {self.g2i_max_px:11.3e}  {self.g2i_rms_px:11.3e}",
            f"  image -> ground  {self.i2g_max_px:11.3e}  {self.i2g_rms_px:11.3e}"
            f"   (max {self.i2g_max_m:.3e} m)",
            f"  fit residual max {self.fit_max_px:11.3e} px after {self.iterations} iterations",
        ]
        return "\n".join(lines)


def _g15(x: float) -> float:
    return float(f"{x:.15g}")


#: rows per block of the incremental QR in :func:`_lstsq`: a (41 + 96) x 41 block is
#: below OpenBLAS's thresholds for spreading a BLAS call over threads
_QR_BLOCK = 96


def _lstsq(A, b):
    """``argmin ||A x - b||`` for a tall A with few columns (here 20 to 39).

    Householder QR of the column-equilibrated ``[A | b]``, accumulated block by block
    (``R = qr([R; next rows])``), then back substitution: backward stable, the same
    solution as ``numpy.linalg.lstsq`` for a full-rank A, and every LAPACK/BLAS call is
    on a matrix too small for OpenBLAS to thread, so the fit's time does not depend on
    the number of BLAS threads or on the machine's load (one ``lstsq`` of the 3087 x 39
    system was a few milliseconds alone, seconds on a loaded 2-core machine with two
    BLAS threads).
    """
    # scipy: loaded on first use, so that `import pbsensor` stays light
    from scipy.linalg import qr, solve_triangular

    Ab = np.concatenate([A, b[:, None]], axis=1)
    s = np.sqrt(np.einsum("ij,ij->j", Ab, Ab))
    s[s == 0] = 1.0
    Ab = Ab / s
    n1 = Ab.shape[1]
    R = Ab[:0]
    for i in range(0, Ab.shape[0], _QR_BLOCK):
        R = qr(np.concatenate([R, Ab[i : i + _QR_BLOCK]]), mode="r", check_finite=False)[0][:n1]
    n = n1 - 1
    x = solve_triangular(R[:n, :n], R[:n, n], check_finite=False)
    return x * (s[n] / s[:n])


def _ev(coef, M):
    """``coef @ M`` (a polynomial on every point) without a threaded BLAS call."""
    return np.einsum("i,ij->j", coef, M)


def _solve_ratio(M, y, w, lam):
    """min || w*(M a - y*(M[1:] b)) - w*y ||^2 + lam ||(a, b)||^2, den[0] = 1."""
    A = np.concatenate([M.T, -(y[:, None] * M[1:].T)], axis=1) * w[:, None]
    rhs = y * w
    if lam > 0:
        A = np.concatenate([A, np.sqrt(lam) * np.eye(A.shape[1])])
        rhs = np.concatenate([rhs, np.zeros(A.shape[1])])
    x = _lstsq(A, rhs)
    return x[:20], np.concatenate([[1.0], x[20:]])


def _pole_free(den, *Ms, margin=0.1):
    """True if the denominator stays above ``margin`` on every given design matrix."""
    return all(_ev(den, M).min() > margin for M in Ms)


def _gauss_newton(M, y, num, den, lam, guard, n_iter=3):
    """Polish (num, den) on the true residual num.M/den.M - y, never accepting a step
    that puts a pole (denominator <= 0.1) on the fit grid or the guard grid."""
    for _ in range(n_iter):
        N = _ev(num, M)
        D = _ev(den, M)
        f = N / D
        res = f - y
        J = np.concatenate([(M / D).T, (-(f / D) * M[1:]).T], axis=1)
        x0 = np.concatenate([num, den[1:]])
        if lam > 0:
            J2 = np.concatenate([J, np.sqrt(lam) * np.eye(J.shape[1])])
            r2 = np.concatenate([-res, -np.sqrt(lam) * x0])
        else:
            J2, r2 = J, -res
        dx = _lstsq(J2, r2)
        cand_num = num + dx[:20]
        cand_den = den + np.concatenate([[0.0], dx[20:]])
        if not _pole_free(cand_den, M, guard):
            break
        new = np.abs(_ev(cand_num, M) / _ev(cand_den, M) - y).max()
        if not new < np.abs(res).max():
            break
        num, den = cand_num, cand_den
    return num, den


def _fit_ratio(M, y, lam, n_iter, guard):
    """Rational fit num.M / den.M ~ y: the cubic polynomial first (den = 1), then the
    denominator reweighting of Tao & Hu (2001); a rational iterate is kept only if it
    is better and has no pole (denominator <= 0.1) on the fit grid or on ``guard``, a
    denser grid between the fit nodes.  Data a cubic cannot follow (e.g. interpolated
    noisy state vectors) would otherwise drive the free denominator through zero."""
    den = np.zeros(20)
    den[0] = 1.0
    num = _lstsq(
        np.concatenate([M.T, np.sqrt(lam) * np.eye(20)]) if lam > 0 else M.T,
        np.concatenate([y, np.zeros(20)]) if lam > 0 else y,
    )
    best = (np.abs(_ev(num, M) - y).max(), num, den)
    D = np.ones(y.size)
    it = 0
    for it in range(1, n_iter + 1):  # noqa: B007  (it is reported after the loop)
        num, den = _solve_ratio(M, y, 1.0 / D, lam)
        if not _pole_free(den, M, guard):
            break
        D = _ev(den, M)
        err = np.abs(_ev(num, M) / D - y).max()
        if err < best[0]:
            best = (err, num, den)
    _, num, den = best
    num, den = _gauss_newton(M, y, num, den, lam, guard)
    return num, den, it


@accepts_workers
def fit_rpc(
    source,
    *,
    height_range: Optional[Sequence[float]] = None,
    dem=None,
    grid_size: Tuple[int, int] = (21, 21),
    n_layers: int = 7,
    height_off: Optional[float] = None,
    regularization: float = 1e-14,
    n_iter: int = 6,
    n_rows: Optional[int] = None,
    n_cols: Optional[int] = None,
    sensor: Optional[str] = None,
) -> Tuple[RPC, FitReport]:
    """Fit a terrain-independent RPC00B to a scene or any model with ``localize``.

    Parameters
    ----------
    source : Scene, PushbroomModel or anything with ``localize``/``project``
        The rigorous model (``localize(row, col, h, return_status=True)``).
    height_range : (float, float), optional
        Heights (m) spanned by the layers of the fit grid (default −500 … 9000 m, or
        from ``dem``).
    dem : path, optional
        A DEM raster: the height range becomes the DEM's minimum and maximum over the
        ground the scene sees, nodata ignored, widened by 10 % (at least 50 m) — see
        :func:`pbsensor.gis.dem.dem_height_range`.  Not together with
        ``height_range``.
    grid_size : (int, int)
        Image grid nodes along rows and columns (edges of the outer pixels included).
    n_layers : int
        Height layers (≥ 5).
    height_off : float, optional
        HEIGHT_OFF; defaults to the scene's reference height when it lies in the range
        (so that footprints at HEIGHT_OFF agree with the scene's), else the midpoint.
    regularization : float
        Tikhonov weight (relative to normalised unknowns).
    n_iter : int
        Denominator reweighting iterations (Tao & Hu 2001).
    n_rows, n_cols : int, optional
        Image size when ``source`` does not carry it.
    sensor : str, optional
        Label stored in the RPC.

    Returns
    -------
    rpc : RPC
    report : FitReport
        Max/RMS errors (px) both ways on the half-step-offset check grid.

    Raises
    ------
    RpcError
        A bad height range, or both ``height_range`` and ``dem`` (checked once by
        :class:`~pbsensor.gis.options.RpcFitOptions`, with the other options); a model
        without data for part of the scene, or whose rays miss the Earth.
    ValueError
        A bad grid or fit option (:class:`~pbsensor.gis.options.RpcFitOptions`).

    Examples
    --------
    >>> import pbsensor
    >>> rpc, report = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> report.g2i_max_px < 1e-4
    True
    """
    opts = RpcFitOptions(
        height_range=height_range,
        dem=dem,
        grid_size=grid_size,
        n_layers=n_layers,
        height_off=height_off,
        regularization=regularization,
        n_iter=n_iter,
        n_rows=n_rows,
        n_cols=n_cols,
        sensor=sensor,
    )
    model = getattr(source, "model", source)
    if not hasattr(model, "localize"):
        raise TypeError("fit_rpc needs a scene or a model with localize/project")
    nr, nc = image_size(source, opts.n_rows, opts.n_cols)
    h_lo, h_hi = _height_range(source, opts)
    height_off, height_scale = _height_normalisation(source, opts, h_lo, h_hi)
    grid = _fit_grid(model, nr, nc, opts, h_lo, h_hi)
    norm = _normalisation(grid, nr, nc, height_off, height_scale)
    coefs, fit_err, iterations = _fit_ratios(grid, norm, opts)
    sensor_name = opts.sensor if opts.sensor is not None else _sensor_name(source)
    rpc = _assemble(norm, coefs, nr, nc, sensor_name)
    report = check_rpc(
        rpc,
        model,
        n_rows=nr,
        n_cols=nc,
        height_range=(h_lo, h_hi),
        grid_size=opts.grid_size,
        n_layers=opts.n_layers,
        _fit=(grid.n_ok, fit_err, iterations),
    )
    # ERR_RAND: the fit's largest ground error (m) on the check grid, i.e. the RPC's
    # error with respect to the physical model; ERR_BIAS -1 (unknown): the physical
    # model's own absolute accuracy is not known (0 would claim a perfect model).
    rpc = rpc.replace(err_rand=_g15(report.i2g_max_m))
    if opts.dem is not None:
        report = dataclasses.replace(report, dem=str(opts.dem))
    return rpc, report


# -- the stages of fit_rpc ---------------------------------------------------------------


def _height_range(source, opts: RpcFitOptions) -> Tuple[float, float]:
    """The heights spanned by the layers: given, from the DEM, or −500 … 9000 m."""
    if opts.dem is not None:
        return parse_height_range(dem_height_range(source, opts.dem))
    if opts.height_range is None:
        return (-500.0, 9000.0)
    # a given range: ground heights only, and the scene's own working height inside it
    check_height_range(*opts.height_range, reference=reference_height(source))
    return opts.height_range


def _height_normalisation(
    source, opts: RpcFitOptions, h_lo: float, h_hi: float
) -> Tuple[float, float]:
    """HEIGHT_OFF (given; else the source's reference height when it lies in the range,
    else the midpoint) and HEIGHT_SCALE (covering the range), rounded to 15 digits."""
    height_off = opts.height_off
    if height_off is None:
        h0 = reference_height(source)
        height_off = h0 if h_lo <= h0 < h_hi else 0.5 * (h_lo + h_hi)
    height_off = _g15(height_off)
    return height_off, _g15(max(h_hi - height_off, height_off - h_lo))


@dataclass(frozen=True)
class _Grid:
    """The fit grid's nodes that the model localizes: image points, heights, ground."""

    R: np.ndarray
    C: np.ndarray
    Hh: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    n_ok: int


def _fit_grid(model, nr: int, nc: int, opts: RpcFitOptions, h_lo: float, h_hi: float) -> _Grid:
    """Image grid (outer pixel edges included) × height layers, localized by the model;
    :class:`RpcError` when the platform has no data for part of the scene or too few
    nodes are localized."""
    gr, gc = opts.grid_size

    def nodes(n, k):
        return np.linspace(-0.5, n - 0.5, k)

    hs = np.linspace(h_lo, h_hi, opts.n_layers)
    R, C, Hh = np.meshgrid(nodes(nr, gr), nodes(nc, gc), hs, indexing="ij")
    R, C, Hh = R.ravel(), C.ravel(), Hh.ravel()
    lon, lat, st = model.localize(R, C, Hh, return_status=True)
    st = np.asarray(st)
    out = st == Status.OUT_OF_RANGE
    if out.any():
        raise RpcError(
            f"the platform has no data for rows {R[out].min():.0f} .. "
            f"{R[out].max():.0f} of the scene (outside its time range, e.g. the "
            "state vectors): an RPC there would be an extrapolation; give state "
            "vectors covering the whole acquisition"
        )
    ok = st == 0
    if ok.sum() < 60:
        raise RpcError(
            f"only {int(ok.sum())} of {ok.size} fit grid points could be "
            "localized (the rays miss the Earth?)"
        )
    return _Grid(R[ok], C[ok], Hh[ok], lon[ok], lat[ok], ok.sum())


@dataclass(frozen=True)
class _Normalisation:
    """Offsets and scales of the RPC (rounded to 15 digits) and the ground extent of
    the fit grid (longitudes unwrapped around ``lon_ref``, the centre of the scene)."""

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
    lon_ref: float
    dlon_min: float
    dlon_max: float
    lat_min: float
    lat_max: float


def _normalisation(
    grid: _Grid, nr: int, nc: int, height_off: float, height_scale: float
) -> _Normalisation:
    """The ground normalisation: longitudes unwrapped around the centre of the scene."""
    lon, lat = grid.lon, grid.lat
    lon_ref = float(lon[np.argmin(np.abs(grid.R - nr / 2) + np.abs(grid.C - nc / 2))])
    dlon = wrap_lon_deg(lon - lon_ref)
    return _Normalisation(
        line_off=_g15(0.5 * (nr - 1)),
        samp_off=_g15(0.5 * (nc - 1)),
        lat_off=_g15(0.5 * (lat.min() + lat.max())),
        long_off=_g15(float(wrap_lon_deg(lon_ref + 0.5 * (dlon.min() + dlon.max())))),
        height_off=height_off,
        line_scale=_g15(0.5 * nr),
        samp_scale=_g15(0.5 * nc),
        lat_scale=_g15(max(0.5 * (lat.max() - lat.min()), 1e-9)),
        long_scale=_g15(max(0.5 * (dlon.max() - dlon.min()), 1e-9)),
        height_scale=height_scale,
        lon_ref=lon_ref,
        dlon_min=dlon.min(),
        dlon_max=dlon.max(),
        lat_min=lat.min(),
        lat_max=lat.max(),
    )


def _guard_grid(opts: RpcFitOptions) -> np.ndarray:
    """Monomials of the guard grid for poles: a third of a step inside every cell of
    the fit grid (normalised coordinates)."""
    gr, gc = opts.grid_size
    gl = np.linspace(-1.0, 1.0, 3 * (max(gr, gc) - 1) + 1)
    gh = np.linspace(-1.0, 1.0, 3 * (opts.n_layers - 1) + 1)
    GL, GP, GH = (a.ravel() for a in np.meshgrid(gl, gl, gh, indexing="ij"))
    return rpc_monomials(GL, GP, GH)


def _fit_ratios(grid: _Grid, nm: _Normalisation, opts: RpcFitOptions) -> Tuple[tuple, float, int]:
    """The line and sample ratios fitted on the normalised grid: ``((line_num,
    line_den, samp_num, samp_den), largest fit residual (px), iterations)``."""
    L = wrap_lon_deg(grid.lon - nm.long_off) / nm.long_scale
    P = (grid.lat - nm.lat_off) / nm.lat_scale
    H = (grid.Hh - nm.height_off) / nm.height_scale
    M = rpc_monomials(L, P, H)
    yr = (grid.R - nm.line_off) / nm.line_scale
    yc = (grid.C - nm.samp_off) / nm.samp_scale
    guard = _guard_grid(opts)
    ln, ld, it1 = _fit_ratio(M, yr, opts.regularization, opts.n_iter, guard)
    sn, sd, it2 = _fit_ratio(M, yc, opts.regularization, opts.n_iter, guard)
    fit_err = max(
        np.abs(_ev(ln, M) / _ev(ld, M) - yr).max() * nm.line_scale,
        np.abs(_ev(sn, M) / _ev(sd, M) - yc).max() * nm.samp_scale,
    )
    return (ln, ld, sn, sd), fit_err, max(it1, it2)


def _assemble(nm: _Normalisation, coefs, nr: int, nc: int, sensor: str) -> RPC:
    """The RPC (coefficients rounded to 15 digits; ERR_RAND set after the check)."""
    ln, ld, sn, sd = coefs
    return RPC(
        nm.line_off,
        nm.samp_off,
        nm.lat_off,
        nm.long_off,
        nm.height_off,
        nm.line_scale,
        nm.samp_scale,
        nm.lat_scale,
        nm.long_scale,
        nm.height_scale,
        tuple(_g15(v) for v in ln),
        tuple(_g15(v) for v in ld),
        tuple(_g15(v) for v in sn),
        tuple(_g15(v) for v in sd),
        err_bias=-1.0,
        err_rand=-1.0,
        min_long=_g15(float(wrap_lon_deg(nm.lon_ref + nm.dlon_min))),
        min_lat=_g15(nm.lat_min),
        max_long=_g15(float(wrap_lon_deg(nm.lon_ref + nm.dlon_max))),
        max_lat=_g15(nm.lat_max),
        n_rows=nr,
        n_cols=nc,
        sensor=sensor,
    )


def _sensor_name(source) -> str:
    name = getattr(source, "sensor", None)
    if isinstance(name, str) and name:
        return name
    ins = getattr(getattr(source, "model", source), "instrument", None)
    return getattr(ins, "name", "") or ""


def check_rpc(
    rpc: RPC,
    model,
    *,
    n_rows=None,
    n_cols=None,
    height_range=(-500.0, 9000.0),
    grid_size=(21, 21),
    n_layers=7,
    _fit=None,
) -> FitReport:
    """Errors of ``rpc`` against ``model`` on the half-step-offset check grid.

    Examples
    --------
    >>> import pbsensor
    >>> from pbsensor.gis.rpc_fit import check_rpc
    >>> s = pbsensor.load_scene("demo")
    >>> rpc, _ = pbsensor.fit_rpc(s)
    >>> check_rpc(rpc, s.model, n_rows=s.n_rows, n_cols=s.n_cols).g2i_max_px < 1e-4
    True
    """
    model = getattr(model, "model", model)
    nr, nc = image_size(rpc if n_rows is None else model, n_rows, n_cols)
    h_lo, h_hi = height_range
    gr, gc = grid_size

    def mids(n, k):
        x = np.linspace(-0.5, n - 0.5, k)
        return 0.5 * (x[1:] + x[:-1])

    hs = np.linspace(h_lo, h_hi, n_layers)
    R, C, Hh = np.meshgrid(mids(nr, gr), mids(nc, gc), 0.5 * (hs[1:] + hs[:-1]), indexing="ij")
    R, C, Hh = R.ravel(), C.ravel(), Hh.ravel()
    lon, lat, st = model.localize(R, C, Hh, return_status=True)
    ok = np.asarray(st) == 0
    R, C, Hh, lon, lat = R[ok], C[ok], Hh[ok], lon[ok], lat[ok]
    rr, cc = rpc.project(lon, lat, Hh)
    e1 = np.hypot(rr - R, cc - C)
    lon2, lat2, st2 = rpc.localize(R, C, Hh, return_status=True)
    r2, c2 = model.project(lon2, lat2, Hh)
    e2 = np.hypot(r2 - R, c2 - C)
    # ground distance of the inverse error (local metric on the sphere of radius ~R_E)
    earth = getattr(model, "earth", None)
    if earth is not None and hasattr(earth, "distance_m"):
        d2 = earth.distance_m(lon, lat, lon2, lat2, Hh)
    else:
        # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
        from pyproj import Geod

        d2 = Geod(ellps="WGS84").inv(lon, lat, lon2, lat2)[2]
    failed = int((~ok).sum() + (np.asarray(st2) != 0).sum() + (~np.isfinite(e1)).sum())
    f1 = e1[np.isfinite(e1)]
    f2 = e2[np.isfinite(e2)]
    n_fit, fit_err, iters = _fit if _fit is not None else (0, float("nan"), 0)
    return FitReport(
        g2i_max_px=float(f1.max()) if f1.size else float("nan"),
        g2i_rms_px=float(np.sqrt(np.mean(f1**2))) if f1.size else float("nan"),
        i2g_max_px=float(f2.max()) if f2.size else float("nan"),
        i2g_rms_px=float(np.sqrt(np.mean(f2**2))) if f2.size else float("nan"),
        i2g_max_m=float(np.nanmax(d2)) if np.isfinite(d2).any() else float("nan"),
        fit_max_px=float(fit_err),
        n_fit_points=int(n_fit),
        n_check_points=int(ok.size),
        grid=(int(gr), int(gc), int(n_layers)),
        height_range=(float(h_lo), float(h_hi)),
        n_failed=failed,
        iterations=int(iters),
    )
