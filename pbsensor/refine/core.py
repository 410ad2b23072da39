"""Attitude refinement from GCPs: Algorithm 3 of the IPOL paper, and beyond it.

``refine_attitude`` runs, on the GCPs of a scene:

1. Algorithm 2 (pointwise roll/pitch) for every GCP;
2. the rejection test of Algorithm 3 line 4, with a better rule by default (below);
3. the bounded polynomial fit of eq. (36–41) for roll and pitch (an OSQP QP);
4. optionally (``method="global"``) the minimisation of energy (21) with scipy's
   ``least_squares`` started from that solution, and (``refine_yaw=True``) of the same
   energy over the roll, pitch and yaw coefficients;
5. the report (residuals before/after, RMSE, conditioning, covariance).

The options are checked once, by :class:`~pbsensor.refine.options.RefineOptions`; each
step above is a private stage function of this module (``_gcp_samples``,
``_pointwise_fit``, ``_global_fit``, ``_yaw_fit``, ``_refined_scene``, ``_report``).

Rejection and bound
-------------------
The paper discards a sample when ``|theta_hat - theta(t)| > eta`` and bounds the fitted
correction by ``eta`` on ``[0, T]``.  With the paper's own error model (a degree-d
polynomial through d + 1 values in ``[-eta, eta]`` at ``t = 0, T/d, ..., T``) the true
correction reaches ``Lambda_d eta`` between the nodes (``Lambda_d`` the Lebesgue constant,
1.63 for d = 3), so that rule throws away valid GCPs and clips valid fits.  The default
``rejection="noise", bound="nodes"`` bounds the correction by ``Lambda_d eta`` and rejects
a sample only beyond that bound plus ``k_sigma`` times its a-priori noise
(``sqrt((sigma_px w / f)^2 + (sigma_m / range)^2)``); then, while the fit has
redundancy, the GCP with the largest normalised residual is rejected if it exceeds
``k_post`` sigmas.  ``rejection="paper", bound="uniform"`` is the paper's rule exactly.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from ..attitude.polynomial import PolynomialAttitude
from ..enums import PointwiseStatus
from ..errors import Cancelled, GcpError
from ..io.gcps import GcpSet, read_gcps
from ..io.scene import load_scene
from ..sensor.instrument import Instrument
from ..sensor.model import PushbroomModel
from ..sensor.scene import Scene
from .global_ import GlobalFit, global_refine, ray_distance_residuals

# the choices live in .options; METHODS, REJECTIONS, BOUNDS stay importable from here
# (the QGIS plugin reads refine.core.METHODS)
from .options import BOUNDS, METHODS, REJECTIONS, RefineOptions  # noqa: F401
from .pointwise import orbital_directions, roll_pitch_from_directions
from .product import (
    body_samples,
    correction_of,
    edge_tan,
    is_product_model,
    pixel_angle_rad,
    tau_poly_to_time,
    time_axis,
)
from .qp import (
    constraint_matrix,
    fit_bounded_batch,
    lebesgue_constant,
    n_distinct,
    solve_bounded_lsq,
    vandermonde,
)
from .report import RefinementReport

__all__ = [
    "refine_attitude",
    "RefineOptions",
    "Refinement",
    "Cancelled",
    "algorithm3",
    "exact_localize",
    "exact_project",
    "gram_rms",
    "regular_condition_number",
]

# reason codes of algorithm3 (per sample)
USED, UNUSABLE, REJECTED_BOUND, REJECTED_RESIDUAL, DISABLED = 0, 1, 2, 3, 4


def _tick(progress: Optional[Callable], fraction: float):
    if progress is not None and progress(float(fraction)) is False:
        raise Cancelled("cancelled by the user")


@dataclass(frozen=True)
class Refinement:
    """Result of :func:`refine_attitude`: the refined scene and the report."""

    scene: "Scene"
    report: RefinementReport

    @property
    def model(self) -> "PushbroomModel":
        """The refined model (``scene.model``)."""
        return self.scene.model

    @property
    def attitude(self) -> "PolynomialAttitude":
        """The refined attitude."""
        return self.scene.model.attitude


# -- helpers shared with the simulator --------------------------------------------


def gram_rms(coef: ArrayLike) -> np.ndarray:
    """RMS over ``tau`` in [0, 1] of polynomials ``sum_k c_k tau^k`` (last axis), exact:
    ``sqrt(c^T H c)`` with ``H_jk = 1 / (j + k + 1)``.

    Examples
    --------
    >>> float(gram_rms([0.0, 1.0]) ** 2)  # mean of tau^2 over [0, 1]
    0.3333333333333333
    """
    c = np.asarray(coef, dtype=float)
    k = np.arange(c.shape[-1])
    H = 1.0 / (k[:, None] + k[None, :] + 1.0)
    return np.sqrt(np.maximum(np.einsum("...j,jk,...k->...", c, H, c), 0.0))


def regular_condition_number(n: int, degree: int) -> float:
    """Condition number of the Vandermonde matrix of ``n`` regularly spaced rows
    ``tau = (k + 1/2) / n`` (the reference for the ill-conditioning warning).

    Examples
    --------
    Rows ``[1, 1/4]`` and ``[1, 3/4]``: ``A'A = [[2, 1], [1, 5/8]]`` has eigenvalues
    ``(21 ± sqrt(377)) / 16``, so the condition number is
    ``sqrt((21 + sqrt 377) / (21 - sqrt 377))``:

    >>> bool(np.isclose(regular_condition_number(2, 1),
    ...                 np.sqrt((21 + np.sqrt(377)) / (21 - np.sqrt(377)))))
    True
    """
    if n < 1 or degree < 0:
        return float("nan")
    return float(np.linalg.cond(vandermonde((np.arange(n) + 0.5) / n, degree)))


def sample_sigma_urad(
    instrument: "Instrument", rng_m: ArrayLike, sigma_px: float, sigma_m: float
) -> np.ndarray:
    """A-priori noise (µrad) of a pointwise roll/pitch sample:
    ``sqrt((sigma_px w / f)^2 + (sigma_m / range)^2)``.

    Examples
    --------
    >>> import pbsensor
    >>> ins = pbsensor.Instrument.from_preset("pleiades")
    >>> float(np.round(sample_sigma_urad(ins, 7e5, 0.0, 0.7), 6))  # 0.7 m at 700 km
    1.0
    """
    return 1e6 * np.sqrt(
        (sigma_px * instrument.tan_per_pixel) ** 2 + (sigma_m / np.asarray(rng_m, dtype=float)) ** 2
    )


def algorithm3(
    tau: ArrayLike,
    b_roll: ArrayLike,
    b_pitch: ArrayLike,
    usable: ArrayLike,
    sigma_urad: ArrayLike,
    degree: int,
    eta_urad: float,
    *,
    rejection: str = "noise",
    bound: str = "nodes",
    k_sigma: float = 3.0,
    k_post: Optional[float] = 4.0,
    n_constraints: int = 100,
    solver: str = "auto",
    force_qp: bool = False,
) -> dict:
    """Rejection + bounded fits of Algorithm 3, batched over leading rows (trials).

    Parameters
    ----------
    tau, b_roll, b_pitch, usable, sigma_urad : ndarray, shape (K, n)
        Normalised times, pointwise-minus-measured samples (µrad), usability (Result 4),
        a-priori sample noise (µrad).
    degree : int
    eta_urad : float
    force_qp : bool
        Solve every fit with the QP solver (else only those whose bound is active;
        the results are identical).

    Returns
    -------
    dict with ``roll``, ``pitch`` (K, degree+1) µrad coefficients in ``tau``,
    ``degree`` (K,), ``reason`` (K, n) codes, ``threshold`` (K, n), ``bound`` (float),
    ``n_active`` (K,), ``used`` (K, n) and ``solver`` (what produced the fits).

    Examples
    --------
    One trial, five samples of a linear roll error and a constant pitch error, the
    fourth roll sample an outlier far beyond the bound:

    >>> tau = np.array([[0.1, 0.3, 0.5, 0.7, 0.9]])
    >>> roll = 10 + 20 * tau; roll[0, 3] = 400.0
    >>> res = algorithm3(tau, roll, np.full((1, 5), -5.0), np.ones((1, 5), bool),
    ...                  np.full((1, 5), 1.0), 1, 50.0)
    >>> res["reason"].tolist()  # 2: rejected beyond the bound
    [[0, 0, 0, 2, 0]]
    >>> (np.round(res["roll"], 6) + 0.0).tolist(), (np.round(res["pitch"], 6) + 0.0).tolist()
    ([[10.0, 20.0]], [[-5.0, 0.0]])
    """
    tau = np.asarray(tau, dtype=float)
    K, n = tau.shape
    lam = lebesgue_constant(degree) if bound == "nodes" else 1.0
    bnd = lam * eta_urad
    if rejection == "noise":
        thr = bnd + k_sigma * np.asarray(sigma_urad, dtype=float)
    else:
        thr = np.full((K, n), float(eta_urad))
    reason = np.where(usable, USED, UNUSABLE)
    with np.errstate(invalid="ignore"):
        out = usable & ((np.abs(b_roll) > thr) | (np.abs(b_pitch) > thr))
    reason[out] = REJECTED_BOUND
    used = reason == USED

    fits = _BoundedFits(tau, b_roll, b_pitch, degree, bnd, n_constraints, solver, force_qp)
    cr, cp, degs, nact = fits(used)
    if rejection == "noise" and k_post is not None:
        _post_fit_rejection(
            fits, sigma_urad, k_post, used, reason, (cr, cp, degs, nact)
        )  # updates used, reason and the fits in place
    return {
        "roll": cr,
        "pitch": cp,
        "degree": degs,
        "reason": reason,
        "threshold": thr,
        "bound": bnd,
        "n_active": nact,
        "used": used,
        "solver": fits.solver_name,
    }


class _BoundedFits:
    """The bounded roll and pitch fits of Algorithm 3 on the samples of K trials (rows),
    for a given selection of samples; remembers what produced the last fits."""

    def __init__(
        self,
        tau: np.ndarray,
        b_roll: np.ndarray,
        b_pitch: np.ndarray,
        degree: int,
        bnd: float,
        n_constraints: int,
        solver: str,
        force_qp: bool,
    ) -> None:
        self.tau, self.b_roll, self.b_pitch = tau, b_roll, b_pitch
        self.degree, self.bnd, self.m = degree, bnd, n_constraints
        self.solver, self.force_qp = solver, force_qp
        self._names: set = set()

    def __call__(self, used: np.ndarray, rows: Optional[np.ndarray] = None) -> tuple:
        """``(roll, pitch, degree, n_active)`` of the trials ``rows`` (all by default),
        fitted on the samples ``used`` (one row per trial fitted)."""
        tr = self.tau if rows is None else self.tau[rows]
        br = self.b_roll if rows is None else self.b_roll[rows]
        bp = self.b_pitch if rows is None else self.b_pitch[rows]
        if self.force_qp:
            cr, cp, dg, na, names = _fit_each(
                tr, br, bp, used, self.degree, self.bnd, self.m, self.solver
            )
            self._names = set(names)  # the last fit is the answer
            return cr, cp, dg, na
        kw = dict(n_constraints=self.m, solver=self.solver)
        cr, dr, ar = fit_bounded_batch(tr, br, used, self.degree, self.bnd, **kw)
        cp, _, ap = fit_bounded_batch(tr, bp, used, self.degree, self.bnd, **kw)
        return cr, cp, dr, ar.astype(int) + ap.astype(int)

    @property
    def solver_name(self) -> str:
        if self.force_qp:
            return " / ".join(sorted(self._names))
        return "least squares; bounded rows: " + self.solver


def _post_fit_rejection(
    fits: _BoundedFits,
    sigma_urad: ArrayLike,
    k_post: float,
    used: np.ndarray,
    reason: np.ndarray,
    fitted: tuple,
) -> None:
    """The post-fit test of the ``noise`` rule: while a fit has redundancy, reject its
    sample with the worst externally studentised residual when that exceeds ``k_post``
    against the larger of the a-priori sigma and the spread of the other residuals (so
    that a model error shared by all GCPs does not reject them); at most 20 % of the
    GCPs.  Updates ``used``, ``reason`` and the arrays of ``fitted`` in place."""
    tau, degree = fits.tau, fits.degree
    cr, cp, degs, nact = fitted
    K, n = tau.shape
    n0 = used.sum(axis=1)
    budget = np.maximum(1, (0.2 * n0).astype(int))
    for _ in range(n):  # usually no iteration at all
        V = vandermonde(tau, degree)
        Qw = np.linalg.qr(V * used[..., None])[0]
        lev = np.minimum((Qw * Qw).sum(axis=-1), 1.0 - 1e-9)
        nu = used.sum(axis=1)
        dof = (nu - degs - 1).astype(float)
        z = np.full((K, n), -np.inf)
        for b, c in ((fits.b_roll, cr), (fits.b_pitch, cp)):
            e = np.where(used, b - np.einsum("kni,ki->kn", V, c), 0.0)
            rss = (e * e).sum(axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                # externally studentised residuals: the spread of the *other*
                # samples, s_(i), floored by the a-priori sigma
                s_i = np.sqrt(
                    np.maximum(rss - e * e / (1.0 - lev), 0.0) / np.maximum(dof - 1.0, 1.0)[:, None]
                )
                zi = np.abs(e) / (np.maximum(sigma_urad, s_i) * np.sqrt(1.0 - lev))
            z = np.maximum(z, np.where(used, zi, -np.inf))
        worst = np.argmax(z, axis=1)
        zmax = z[np.arange(K), worst]
        redundant = n_distinct(tau, used) >= degs + 2
        redo = np.flatnonzero((zmax > k_post) & redundant & (degs == degree) & (n0 - nu < budget))
        if redo.size == 0:
            break
        used[redo, worst[redo]] = False
        reason[redo, worst[redo]] = REJECTED_RESIDUAL
        r2, p2, d2, a2 = fits(used[redo], redo)
        cr[redo], cp[redo], degs[redo], nact[redo] = r2, p2, d2, a2


def _fit_each(tau, b_roll, b_pitch, used, degree, bnd, m, solver):
    K = tau.shape[0]
    cr = np.zeros((K, degree + 1))
    cp = np.zeros((K, degree + 1))
    degs = np.minimum(degree, n_distinct(tau, used) - 1)
    nact = np.zeros(K, int)
    names = set()
    for k in range(K):  # K == 1 in refine_attitude
        d = int(degs[k])
        if d < 0:
            continue
        sel = used[k]
        A = vandermonde(tau[k, sel], d)
        G = constraint_matrix(d, m)
        for b, c in ((b_roll, cr), (b_pitch, cp)):
            q, info = solve_bounded_lsq(A, b[k, sel], G, bnd, solver=solver)
            c[k, : d + 1] = q
            nact[k] += info["n_active"]
            names.add(info["solver"])
    return cr, cp, degs, nact, names


# -- exact localization / projection at a few points ---------------------------------


def exact_localize(
    model: "PushbroomModel", row: ArrayLike, col: ArrayLike, h: ArrayLike
) -> Tuple[np.ndarray, np.ndarray]:
    """``L(row, col, h)`` with exact frames at each point's time: Earth-fixed points
    ``(n, 3)`` and status (no row table is built).

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> X, st = exact_localize(m, np.array([100.0]), np.array([200.0]), np.array([50.0]))
    >>> lon, lat = m.localize(100.0, 200.0, 50.0)
    >>> bool(np.abs(X - m.earth.to_cartesian(lon, lat, 50.0).T).max() < 1e-3), st.tolist()
    (True, [0])
    """
    row = np.asarray(row, dtype=float)
    t = row * model.instrument.dwell_time_s
    S, P, R = model.frames(t)
    s = model.instrument.tan_look(col)
    dcam = np.stack(np.broadcast_arrays(np.zeros_like(s), s, np.ones_like(s)), axis=-1)
    d = np.einsum("nij,nj->ni", P @ R, dcam)
    X, st = model.earth.intersect(S.T, d.T, np.asarray(h, dtype=float))
    return X.T, st


def exact_project(
    model: "PushbroomModel",
    X: np.ndarray,
    row0: ArrayLike,
    *,
    max_iter: int = 8,
    tol_px: float = 1e-9,
) -> Tuple[np.ndarray, np.ndarray]:
    """``P(X)`` by the secant method on ``e_x(t) . (X - S(t)) = 0`` with exact frames,
    started at ``row0`` (a few rows away at most).  Returns row, col (NaN if behind).

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> X, _ = exact_localize(m, np.array([1234.0]), np.array([5678.0]), np.array([0.0]))
    >>> row, col = exact_project(m, X, np.array([1230.0]))
    >>> np.round(row, 6).tolist(), np.round(col, 6).tolist()
    ([1234.0], [5678.0])
    """
    X = np.asarray(X, dtype=float)
    dt = model.instrument.dwell_time_s

    def g(r):
        S, P, R = model.frames(r * dt)
        M = P @ R
        return np.einsum("ni,ni->n", M[:, :, 0], X - S)

    # the secant method, one evaluation of g per step (the previous point is the other
    # end); it stops at tol_px, or where the steps stop shrinking (g's rounding, ~1e-9
    # px: a tolerance below it would run every iteration for nothing)
    r = np.asarray(row0, dtype=float).copy()
    r_prev = r + 0.5
    g_prev = g(r_prev)
    g0 = g(r)
    worst = np.inf
    for _ in range(max_iter):
        with np.errstate(divide="ignore", invalid="ignore"):
            dr = -g0 * (r - r_prev) / (g0 - g_prev)
        dr = np.where(np.isfinite(dr), dr, 0.0)
        r_prev, g_prev = r, g0
        r = r + dr
        big = float(np.abs(dr).max()) if dr.size else 0.0
        if big < tol_px or (big < 1e-6 and big > 0.5 * worst):
            break
        worst = big
        g0 = g(r)
    S, P, R = model.frames(r * dt)
    Xc = np.einsum("nji,nj->ni", P @ R, X - S)
    with np.errstate(divide="ignore", invalid="ignore"):
        col = model.instrument.col_from_tan(Xc[:, 1] / Xc[:, 2])
    bad = ~(Xc[:, 2] > 0)
    return np.where(bad, np.nan, r), np.where(bad, np.nan, col)


def _residuals(model, gcps, X):
    """Image (px) and ground (m) residuals of GCPs under ``model`` (a product model:
    with its own localize and project, accurate to well below 1e-3 px)."""
    if is_product_model(model):
        prow, pcol = model.project(gcps.lon_deg, gcps.lat_deg, gcps.h)
        lon, lat, st = model.localize(gcps.row, gcps.col, gcps.h, return_status=True)
        gnd = model.earth.distance_m(lon, lat, gcps.lon_deg, gcps.lat_deg, gcps.h)
        gnd = np.where(st == 0, gnd, np.nan)
        return np.hypot(prow - gcps.row, pcol - gcps.col), gnd
    prow, pcol = exact_project(model, X, gcps.row)
    img = np.hypot(prow - gcps.row, pcol - gcps.col)
    XL, st = exact_localize(model, gcps.row, gcps.col, gcps.h)
    lon, lat, _ = model.earth.to_geodetic(XL.T)
    gnd = model.earth.distance_m(lon, lat, gcps.lon_deg, gcps.lat_deg, gcps.h)
    gnd = np.where(st == 0, gnd, np.nan)
    return img, gnd


# -- the public function ----------------------------------------------------------------


def _coef_to_time(q_urad, T):
    """µrad coefficients in tau = t/T -> rad coefficients in t (seconds)."""
    q = np.asarray(q_urad, dtype=float)
    return q * 1e-6 / T ** np.arange(q.size)


def _cov_to_time(cov_urad2, T):
    c = np.asarray(cov_urad2, dtype=float)
    s = 1e-6 / T ** np.arange(c.shape[0])
    return c * s[:, None] * s[None, :]


def _fit_covariance(A, resid, sigma_prior):
    """Covariance (µrad^2) of LS coefficients: from the residuals when there is
    redundancy, else from the a-priori sample sigma."""
    n, p = A.shape
    AtA_inv = np.linalg.pinv(A.T @ A)
    if n > p:
        s2 = float(resid @ resid) / (n - p)
        return s2 * AtA_inv, "residuals"
    W = 1.0 / np.asarray(sigma_prior, float) ** 2
    return np.linalg.pinv(A.T @ (A * W[:, None])), "a priori"


def refine_attitude(
    scene: Union["Scene", str, "os.PathLike[str]"],
    gcps: Union["GcpSet", str, "os.PathLike[str]"],
    eta_urad: float = 50.0,
    degree: int = 3,
    method: str = "pointwise",
    *,
    refine_yaw: bool = False,
    yaw_degree: Optional[int] = None,
    rejection: str = "noise",
    bound: str = "nodes",
    gcp_sigma_px: float = 1.0,
    gcp_sigma_m: float = 1.0,
    k_sigma: float = 3.0,
    k_post: float = 4.0,
    n_constraints: int = 100,
    loss: str = "linear",
    solver: str = "auto",
    progress: Optional[Callable] = None,
) -> Refinement:
    """Refine a scene's roll and pitch (and optionally yaw) from GCPs.

    Parameters
    ----------
    scene : Scene or str
        The scene (or a scene file / ``"demo"``).  It is not modified.
    gcps : GcpSet or str
        GCPs (or a GCP file, read with :func:`pbsensor.read_gcps`).
    eta_urad : float
        Nominal accuracy ``eta`` of the on-board roll and pitch (µrad).
    degree : int
        Degree of the roll and pitch corrections; lowered (with a warning) when fewer
        GCPs at distinct rows are usable than ``degree + 1``.
    method : {"pointwise", "global"}
        Algorithm 3, or energy (21) minimised from Algorithm 3's solution.
    refine_yaw : bool
        Then minimise energy (21) over roll, pitch and yaw corrections together.
    yaw_degree : int, optional
        Degree of the yaw correction (default: the roll/pitch degree, lowered so that
        the unknowns do not outnumber the 2 n equations).
    rejection : {"noise", "paper"}
        Rejection rule (see the module docstring).
    bound : {"nodes", "uniform"}
        Bound of the correction on [0, T]: ``Lambda_d eta`` or ``eta`` (the paper's).
    gcp_sigma_px, gcp_sigma_m : float
        A-priori accuracy of the GCPs' image (px) and ground (m) coordinates.
    k_sigma, k_post : float
        Sigma multipliers of the rejection tests (``k_post=None`` disables the post-fit
        residual test).
    n_constraints : int
        ``m`` of eq. (38): the bound is imposed at ``m + 1`` times (≥ 50).
    loss : str
        Loss of the global fit (``"linear"`` or a robust ``least_squares`` loss).
    solver : {"auto", "osqp", "active-set"}
        QP solver (``auto``: OSQP when importable).
    progress : callable, optional
        Called with a fraction in [0, 1]; returning ``False`` cancels (:class:`Cancelled`).

    Returns
    -------
    Refinement
        ``.scene`` (a new scene with the corrected attitude) and ``.report``.

    Raises
    ------
    ValueError
        A bad option (checked once by :class:`~pbsensor.refine.options.RefineOptions`,
        before anything is read).
    GcpError
        A GCP outside the image, or no usable GCP (naming the file and the reasons).

    Examples
    --------
    >>> import numpy as np, pbsensor
    >>> from pbsensor.io.gcps import GcpSet
    >>> s = pbsensor.load_scene("demo")
    >>> truth = s.model.replace(attitude=s.model.attitude.corrected(roll=[20e-6], pitch=[-10e-6]))
    >>> r = np.array([4000.0, 13000.0, 22000.0, 31000.0])
    >>> c = np.array([3000, 11000, 19000, 27000.])
    >>> lon, lat = truth.localize(r, c, 0.0)
    >>> ref = pbsensor.refine_attitude(s, GcpSet.from_arrays(list("abcd"), r, c, lon, lat, [0] * 4))
    >>> bool(ref.report.rmse_ground_after_m < 1e-3 < 1 < ref.report.rmse_ground_before_m)
    True
    """

    opts = RefineOptions(
        eta_urad=eta_urad,
        degree=degree,
        method=method,
        refine_yaw=refine_yaw,
        yaw_degree=yaw_degree,
        rejection=rejection,
        bound=bound,
        gcp_sigma_px=gcp_sigma_px,
        gcp_sigma_m=gcp_sigma_m,
        k_sigma=k_sigma,
        k_post=k_post,
        n_constraints=n_constraints,
        loss=loss,
        solver=solver,
    )
    return _refine(scene, gcps, opts, progress)


# -- the stages of refine_attitude -----------------------------------------------------


def _refine(
    scene: Union[Scene, str, "os.PathLike[str]"],
    gcps: Union[GcpSet, str, "os.PathLike[str]"],
    opts: RefineOptions,
    progress: Optional[Callable],
) -> Refinement:
    """:func:`refine_attitude` with checked options: the stages in order, with the
    progress ticks between them."""
    scene, gcps = _read_inputs(scene, gcps)
    _tick(progress, 0.0)
    smp = _gcp_samples(scene, gcps, opts)
    _tick(progress, 0.2)
    warn: List[str] = []
    fit = _pointwise_fit(gcps, smp, opts, warn)
    _tick(progress, 0.4)
    sol = _pointwise_solution(smp, fit)
    if opts.method == "global" or opts.refine_yaw:
        problem = _EnergyProblem.of(scene, smp, fit, opts, progress)
        if opts.method == "global":
            sol = _global_fit(problem, sol, warn)
        if opts.refine_yaw:
            sol = _yaw_fit(problem, scene, gcps, fit, sol, opts, warn)
    _tick(progress, 0.7)
    new_scene, sol = _refined_scene(scene, smp, fit, sol)
    cond = _conditioning(smp, fit, warn)
    _tick(progress, 0.8)
    report = _report(scene, new_scene, gcps, smp, fit, sol, cond, opts, warn)
    _tick(progress, 1.0)
    return Refinement(new_scene, report)


def _read_inputs(
    scene: Union[Scene, str, "os.PathLike[str]"], gcps: Union[GcpSet, str, "os.PathLike[str]"]
) -> Tuple[Scene, GcpSet]:
    """The scene and the GCPs (loaded if given as files), the GCPs checked and inside
    the image."""
    scene = load_scene(scene)
    if not isinstance(gcps, GcpSet):
        gcps = read_gcps(gcps)
    gcps.validate()
    gcps.check_inside(scene.n_rows, scene.n_cols)
    return scene, gcps


@dataclass(frozen=True)
class _Samples:
    """Algorithm 2 at the GCPs: their times, ground points, the orbit state and the
    measured attitude there, the pointwise roll/pitch and the samples fitted
    (pointwise minus measured, µrad) with their a-priori noise (µrad)."""

    duration_s: float
    t: np.ndarray
    tau: np.ndarray
    X: np.ndarray
    S: np.ndarray
    P: np.ndarray
    roll_m: np.ndarray
    pitch_m: np.ndarray
    yaw_m: np.ndarray
    roll_pw: np.ndarray
    pitch_pw: np.ndarray
    pstat: np.ndarray
    b_roll: np.ndarray
    b_pitch: np.ndarray
    range_m: np.ndarray
    sigma: np.ndarray
    usable: np.ndarray
    s: np.ndarray  # look tangents of the GCP columns (product: body-frame directions)
    t0: float = 0.0  # time of row 0 (tau = (t - t0) / duration_s)


def _product_samples(scene: Scene, gcps: GcpSet, opts: RefineOptions) -> _Samples:
    """Algorithm 2 on a product model: in its body frame, for a correction composed on
    top of its own attitude (:mod:`pbsensor.refine.product`)."""
    model = scene.model
    t0, T = time_axis(model)
    X = model.earth.to_cartesian(gcps.lon_deg, gcps.lat_deg, gcps.h).T
    b = body_samples(model, gcps.row, gcps.col, X, gcps.h)
    b_roll = (b["roll_pw"] - b["roll_m"]) * 1e6
    b_pitch = (b["pitch_pw"] - b["pitch_m"]) * 1e6
    rng_m = np.sqrt(((X - b["S"]) ** 2).sum(axis=1))
    w = pixel_angle_rad(model)
    sigma = 1e6 * np.sqrt((opts.gcp_sigma_px * w) ** 2 + (opts.gcp_sigma_m / rng_m) ** 2)
    return _Samples(
        duration_s=T,
        t=b["t"],
        tau=(b["t"] - t0) / T,
        X=X,
        S=b["S"],
        P=b["B"],
        roll_m=b["roll_m"],
        pitch_m=b["pitch_m"],
        yaw_m=b["yaw_m"],
        roll_pw=b["roll_pw"],
        pitch_pw=b["pitch_pw"],
        pstat=b["pstat"],
        b_roll=b_roll,
        b_pitch=b_pitch,
        range_m=rng_m,
        sigma=sigma,
        usable=(b["pstat"] == 0) & gcps.enabled,
        s=b["u0"],
        t0=t0,
    )


def _gcp_samples(scene: Scene, gcps: GcpSet, opts: RefineOptions) -> _Samples:
    """The pointwise roll/pitch of every GCP (Algorithm 2) and its sample."""
    model = scene.model
    if is_product_model(model):
        return _product_samples(scene, gcps, opts)
    ins = model.instrument
    T = scene.n_rows * ins.dwell_time_s
    t = gcps.row * ins.dwell_time_s
    tau = t / T
    X = model.earth.to_cartesian(gcps.lon_deg, gcps.lat_deg, gcps.h).T
    S, P = model.orbit.state(t, model.earth)
    roll_m, pitch_m, yaw_m = model.attitude.angles(t)
    s = ins.tan_look(gcps.col)
    u, v = orbital_directions(S, P, X, s, yaw_m)
    roll_pw, pitch_pw, pstat = roll_pitch_from_directions(u, v)
    b_roll = (roll_pw - roll_m) * 1e6
    b_pitch = (pitch_pw - pitch_m) * 1e6
    rng_m = np.sqrt(((X - S) ** 2).sum(axis=1))
    sigma = sample_sigma_urad(ins, rng_m, opts.gcp_sigma_px, opts.gcp_sigma_m)
    usable = (pstat == 0) & gcps.enabled
    return _Samples(
        duration_s=T,
        t=t,
        tau=tau,
        X=X,
        S=S,
        P=P,
        roll_m=roll_m,
        pitch_m=pitch_m,
        yaw_m=yaw_m,
        roll_pw=roll_pw,
        pitch_pw=pitch_pw,
        pstat=pstat,
        b_roll=b_roll,
        b_pitch=b_pitch,
        range_m=rng_m,
        sigma=sigma,
        usable=usable,
        s=s,
    )


@dataclass(frozen=True)
class _PointwiseFit:
    """Algorithm 3 at the GCPs: why each GCP is used or not (``reason`` codes, with
    ``DISABLED`` for the disabled ones), the rejection thresholds, the degree fitted and
    the roll/pitch coefficients (µrad, in ``tau``)."""

    reason: np.ndarray
    used: np.ndarray
    threshold: np.ndarray
    n_used: int
    degree: int
    q_roll: np.ndarray
    q_pitch: np.ndarray
    bound: float
    n_active: int
    solver: str


def _pointwise_fit(
    gcps: GcpSet, smp: _Samples, opts: RefineOptions, warn: List[str]
) -> _PointwiseFit:
    """Rejection and bounded fits (Algorithm 3, one trial, every fit by the QP solver);
    :class:`GcpError` when no GCP is left; the warnings about the degree and the GCPs
    not used."""
    res = algorithm3(
        smp.tau[None],
        smp.b_roll[None],
        smp.b_pitch[None],
        smp.usable[None],
        smp.sigma[None],
        opts.degree,
        opts.eta_urad,
        rejection=opts.rejection,
        bound=opts.bound,
        k_sigma=opts.k_sigma,
        k_post=opts.k_post,
        n_constraints=opts.n_constraints,
        solver=opts.solver,
        force_qp=True,
    )
    reason = res["reason"][0]
    reason[~gcps.enabled] = DISABLED
    used = reason == USED
    thr = res["threshold"][0]
    n_used = int(used.sum())
    if n_used == 0:
        msg = _no_usable_message(gcps, reason, smp.pstat, smp.b_roll, smp.b_pitch, thr)
        raise GcpError(msg, path=gcps.path)
    d_eff = int(res["degree"][0])
    if d_eff < opts.degree:
        warn.append(
            f"degree lowered from {opts.degree} to {d_eff}: only {n_distinct(smp.tau, used)} "
            f"usable GCP rows (a degree-{opts.degree} fit needs {opts.degree + 1})"
        )
    n_rej = int(np.isin(reason, (REJECTED_BOUND, REJECTED_RESIDUAL)).sum())
    if n_rej:
        warn.append(f"{n_rej} GCP(s) rejected as outliers")
    n_unusable = int((reason == UNUSABLE).sum())
    if n_unusable:
        warn.append(f"{n_unusable} GCP(s) unusable (Result 4's conditions fail)")
    return _PointwiseFit(
        reason,
        used,
        thr,
        n_used,
        d_eff,
        res["roll"][0][: d_eff + 1],
        res["pitch"][0][: d_eff + 1],
        float(res["bound"]),
        int(res["n_active"][0]),
        res["solver"],
    )


@dataclass(frozen=True)
class _Solution:
    """The corrections (µrad coefficients in ``tau``; no yaw coefficient when the yaw is
    not refined), their covariances (µrad², ``tau`` basis), the energy (21) before and
    after (NaN until known) and what produced them."""

    q_roll: np.ndarray
    q_pitch: np.ndarray
    q_yaw: np.ndarray
    cov_roll: np.ndarray
    cov_pitch: np.ndarray
    cov_yaw: np.ndarray
    covariance_source: str
    energy_before_m2: float
    energy_after_m2: float
    solver: str


def _pointwise_solution(smp: _Samples, fit: _PointwiseFit) -> _Solution:
    """Algorithm 3's answer with the covariance of its least-squares fits and the
    energy (21) of the measured attitude at the used GCPs."""
    used = fit.used
    A = vandermonde(smp.tau[used], fit.degree)
    cov_r, src = _fit_covariance(A, smp.b_roll[used] - A @ fit.q_roll, smp.sigma[used])
    cov_p, _ = _fit_covariance(A, smp.b_pitch[used] - A @ fit.q_pitch, smp.sigma[used])
    energy_before = _energy(smp, used, smp.roll_m, smp.pitch_m, smp.yaw_m)
    return _Solution(
        fit.q_roll,
        fit.q_pitch,
        np.zeros(0),
        cov_r,
        cov_p,
        np.zeros((0, 0)),
        src,
        energy_before,
        float("nan"),
        fit.solver,
    )


def _energy(smp: _Samples, used: np.ndarray, roll, pitch, yaw) -> float:
    """Energy (21): mean over the used GCPs of the squared ray distances (m²)."""
    d = ray_distance_residuals(smp.S, smp.P, smp.X, smp.s, roll, pitch, yaw)
    return float((d[:, used] ** 2).sum(axis=0).mean())


@dataclass(frozen=True)
class _EnergyProblem:
    """Energy (21) at the used GCPs, for :func:`global_refine`: its positional data and
    its keyword options (loss, scale, prior, progress callback)."""

    args: tuple
    kwargs: dict

    @classmethod
    def of(
        cls,
        scene: Scene,
        smp: _Samples,
        fit: _PointwiseFit,
        opts: RefineOptions,
        progress: Optional[Callable],
    ) -> "_EnergyProblem":
        def cb():
            _tick(progress, 0.6)

        sel = fit.used
        base = (smp.roll_m[sel], smp.pitch_m[sel], smp.yaw_m[sel])
        args = (smp.S[sel], smp.P[sel], smp.X[sel], smp.s[sel], smp.tau[sel], base)
        tan_px = _tan_per_pixel(scene.model)
        sig_g = float(
            np.hypot(opts.gcp_sigma_m, opts.gcp_sigma_px * float(np.median(smp.range_m)) * tan_px)
        )
        kwargs = dict(
            loss=opts.loss,
            f_scale=3.0 * sig_g,
            callback=cb,
            prior_eta_urad=fit.bound,
            prior_scale_m=max(sig_g, 1e-3),
        )
        return cls(args, kwargs)

    def solve(self, q_roll: np.ndarray, q_pitch: np.ndarray, **extra) -> GlobalFit:
        return global_refine(*self.args, q_roll, q_pitch, **self.kwargs, **extra)


def _global_fit(problem: _EnergyProblem, sol: _Solution, warn: List[str]) -> _Solution:
    """``method="global"``: energy (21) over the roll and pitch coefficients, started
    from Algorithm 3's answer."""
    gf = problem.solve(sol.q_roll, sol.q_pitch)
    nr = gf.roll_urad.size
    cov_r, cov_p, src = sol.cov_roll, sol.cov_pitch, sol.covariance_source
    if np.all(np.isfinite(gf.covariance_urad2)):
        cov_r, cov_p = gf.covariance_urad2[:nr, :nr], gf.covariance_urad2[nr:, nr:]
        src = "residuals"
    if not gf.success:
        warn.append(f"global fit: {gf.message}")
    return dataclasses.replace(
        sol,
        q_roll=gf.roll_urad,
        q_pitch=gf.pitch_urad,
        cov_roll=cov_r,
        cov_pitch=cov_p,
        covariance_source=src,
        energy_after_m2=gf.energy_m2,
        solver=f"least_squares (from {sol.solver})",
    )


def _yaw_fit(
    problem: _EnergyProblem,
    scene: Scene,
    gcps: GcpSet,
    fit: _PointwiseFit,
    sol: _Solution,
    opts: RefineOptions,
    warn: List[str],
) -> _Solution:
    """``refine_yaw=True``: energy (21) over the roll, pitch and yaw coefficients (the
    yaw degree lowered so that the unknowns do not outnumber the 2 n equations)."""
    dy = fit.degree if opts.yaw_degree is None else opts.yaw_degree
    dy = min(dy, 2 * fit.n_used - 2 * (fit.degree + 1) - 1)
    if dy < 0:
        warn.append(
            "yaw not refined: too few GCPs (2 n must exceed the number of "
            "roll, pitch and yaw coefficients)"
        )
        return sol
    gf = problem.solve(sol.q_roll, sol.q_pitch, yaw_degree=dy)
    nr = gf.roll_urad.size
    C = gf.covariance_urad2
    cov_r, cov_p, src = sol.cov_roll, sol.cov_pitch, sol.covariance_source
    if np.all(np.isfinite(C)):
        cov_r, cov_p = C[:nr, :nr], C[nr : 2 * nr, nr : 2 * nr]
        src = "residuals"
    if not gf.success:
        warn.append(f"yaw fit: {gf.message}")
    used = fit.used
    spread = np.ptp(gcps.col[used]) / scene.n_cols if fit.n_used > 1 else 0.0
    if spread < 0.3:
        warn.append(
            f"yaw is weakly observable: the used GCPs span only {100 * spread:.0f}% of the columns"
        )
    return dataclasses.replace(
        sol,
        q_roll=gf.roll_urad,
        q_pitch=gf.pitch_urad,
        q_yaw=gf.yaw_urad,
        cov_roll=cov_r,
        cov_pitch=cov_p,
        cov_yaw=C[2 * nr :, 2 * nr :],
        covariance_source=src,
        energy_after_m2=gf.energy_m2,
        solver=sol.solver if opts.method == "global" else f"least_squares (from {sol.solver})",
    )


def _tan_per_pixel(model) -> float:
    """``w / f``: of the instrument, or the angle between neighbouring pixels' rays."""
    if is_product_model(model):
        return pixel_angle_rad(model)
    return model.instrument.tan_per_pixel


def _to_time(q_urad, smp: _Samples) -> tuple:
    """µrad coefficients in ``tau`` -> rad coefficients in ``t``."""
    if smp.t0 == 0.0:
        return tuple(_coef_to_time(q_urad, smp.duration_s))
    return tau_poly_to_time(q_urad, smp.t0, smp.duration_s)


def _cov_time(cov_urad2, smp: _Samples) -> np.ndarray:
    """Covariance (µrad², ``tau`` basis) -> rad² in powers of ``t``."""
    c = np.asarray(cov_urad2, dtype=float)
    if smp.t0 == 0.0 or c.size == 0:
        return _cov_to_time(c, smp.duration_s)
    J = np.array([tau_poly_to_time(e, smp.t0, smp.duration_s) for e in np.eye(c.shape[0])]).T
    return J @ c @ J.T


def _refined_scene(
    scene: Scene, smp: _Samples, fit: _PointwiseFit, sol: _Solution
) -> Tuple[Scene, _Solution]:
    """The scene with the corrected attitude, and the solution with its energy (21)
    after the correction (computed here when no least-squares fit gave it).  A product
    model gets the correction composed on top of its own attitude
    (``with_attitude_correction``)."""
    T = smp.duration_s
    if is_product_model(scene.model):
        att = correction_of(scene.model).corrected(
            roll=_to_time(sol.q_roll, smp),
            pitch=_to_time(sol.q_pitch, smp),
            yaw=_to_time(sol.q_yaw, smp) if sol.q_yaw.size else (),
        )
        new_scene = scene.with_model(scene.model.with_attitude_correction(att))
    else:
        att = scene.model.attitude.corrected(
            roll=_coef_to_time(sol.q_roll, T),
            pitch=_coef_to_time(sol.q_pitch, T),
            yaw=_coef_to_time(sol.q_yaw, T) if sol.q_yaw.size else (),
        )
        new_scene = scene.with_model(scene.model.replace(attitude=att))
    if not np.isfinite(sol.energy_after_m2):
        ra, pa, ya = att.angles(smp.t)
        sol = dataclasses.replace(sol, energy_after_m2=_energy(smp, fit.used, ra, pa, ya))
    return new_scene, sol


def _conditioning(smp: _Samples, fit: _PointwiseFit, warn: List[str]) -> Tuple[float, float, bool]:
    """Condition number of the Vandermonde matrix of the used GCP times, its ratio to
    that of as many regularly spaced rows, and whether that ratio says ill-conditioned
    (with the warning)."""
    A = vandermonde(smp.tau[fit.used], fit.degree)
    n_used = fit.n_used
    cond = float(np.linalg.cond(A)) if n_used else float("nan")
    ratio = cond / regular_condition_number(n_used, fit.degree)
    ill = bool(ratio > 10.0)
    if ill:
        warn.append(
            f"ill-conditioned GCP layout: the Vandermonde matrix of the used GCP "
            f"rows has condition number {cond:.3g}, {ratio:.0f} times that of "
            f"{n_used} regularly spaced rows; spread the GCPs along the image rows"
        )
    return cond, float(ratio), ill


def _yaw_warning(scene: Scene, smp: _Samples, sol: _Solution, opts: RefineOptions) -> Optional[str]:
    """The warning when the fitted yaw correction is not trustworthy: its 1-sigma above
    eta, or not significant at 2 sigma while not negligible on the ground."""
    if not sol.q_yaw.size:
        return None
    sig_y = _sigma_rms_urad(sol.cov_yaw)
    # a yaw error d_omega moves the ground point of a column of look tangent s by
    # about range * s * d_omega: its 1-sigma at the image edges, in metres
    change_y = float(gram_rms(sol.q_yaw))
    if is_product_model(scene.model):
        edge = edge_tan(scene.model)
    else:
        ins = scene.model.instrument
        edge = float(np.abs(ins.tan_look(np.array([0.0, scene.n_cols - 1.0]))).max())
    sig_y_m = 1e-6 * sig_y * float(np.median(smp.range_m)) * edge
    too_big = not sig_y <= opts.eta_urad
    insignificant = not sig_y <= 0.5 * change_y
    if not (too_big or (insignificant and not sig_y_m <= 0.1 * opts.gcp_sigma_m)):
        return None
    return (
        f"yaw is poorly determined by these GCPs: the fitted yaw correction "
        f"(RMS {change_y:.3g} µrad over the scene) has a 1-sigma of "
        f"{sig_y:.3g} µrad (~{sig_y_m:.2g} m at the image edges)"
        + (
            f", more than eta ({opts.eta_urad:g} µrad)"
            if too_big
            else ", not significant at 2 sigma"
        )
        + "; refining the yaw may add error: do not refine it (refine_yaw=False) unless "
        "more or more accurate GCPs, spread across the columns, are available"
    )


def _report(
    scene: Scene,
    new_scene: Scene,
    gcps: GcpSet,
    smp: _Samples,
    fit: _PointwiseFit,
    sol: _Solution,
    cond: Tuple[float, float, bool],
    opts: RefineOptions,
    warn: List[str],
) -> RefinementReport:
    """The report: per-GCP status, samples and residuals (exact projection and
    localization, before and after), the corrections in time with their covariances,
    and the warnings."""
    T = smp.duration_s
    img_b, gnd_b = _residuals(scene.model, gcps, smp.X)
    img_a, gnd_a = _residuals(new_scene.model, gcps, smp.X)
    reason, thr = fit.reason, fit.threshold
    status = np.array(
        [
            _status_text(reason[k], smp.pstat[k], smp.b_roll[k], smp.b_pitch[k], thr[k])
            for k in range(len(gcps))  # one text per GCP
        ],
        dtype=object,
    )
    yaw_warning = _yaw_warning(scene, smp, sol, opts)
    if yaw_warning is not None:
        warn.append(yaw_warning)
    cond_number, cond_ratio, ill = cond
    return RefinementReport(
        id=gcps.id,
        row=gcps.row,
        col=gcps.col,
        status=status.astype(str),
        used=fit.used,
        roll_rad=smp.roll_pw,
        pitch_rad=smp.pitch_pw,
        roll_sample_urad=smp.b_roll,
        pitch_sample_urad=smp.b_pitch,
        reject_threshold_urad=thr,
        image_residual_before_px=img_b,
        image_residual_after_px=img_a,
        ground_residual_before_m=gnd_b,
        ground_residual_after_m=gnd_a,
        method=opts.method + ("+yaw" if opts.refine_yaw else ""),
        eta_urad=float(opts.eta_urad),
        bound_urad=fit.bound,
        degree_requested=opts.degree,
        degree=fit.degree,
        n_used=fit.n_used,
        condition_number=cond_number,
        condition_ratio=cond_ratio,
        ill_conditioned=ill,
        roll_correction=_to_time(sol.q_roll, smp),
        pitch_correction=_to_time(sol.q_pitch, smp),
        yaw_correction=_to_time(sol.q_yaw, smp) if sol.q_yaw.size else (),
        cov_roll=_cov_time(sol.cov_roll, smp),
        cov_pitch=_cov_time(sol.cov_pitch, smp),
        cov_yaw=_cov_time(sol.cov_yaw, smp),
        covariance_source=sol.covariance_source,
        sigma_roll_urad=_sigma_rms_urad(sol.cov_roll),
        sigma_pitch_urad=_sigma_rms_urad(sol.cov_pitch),
        sigma_yaw_urad=_sigma_rms_urad(sol.cov_yaw),
        duration_s=float(T),
        solver=sol.solver,
        n_active=fit.n_active,
        energy_before_m2=sol.energy_before_m2,
        energy_after_m2=sol.energy_after_m2,
        warnings=tuple(warn),
    )


def _sigma_rms_urad(cov_urad2) -> float:
    """RMS over ``tau`` in [0, 1] of the 1-sigma of a fitted correction polynomial,
    ``sqrt(mean_tau v(tau)' C v(tau))`` = ``sqrt(trace(C H))``, ``H`` the Gram matrix of
    the monomials (µrad; NaN without coefficients)."""
    c = np.asarray(cov_urad2, dtype=float)
    if c.size == 0:
        return float("nan")
    k = np.arange(c.shape[0])
    H = 1.0 / (k[:, None] + k[None, :] + 1.0)
    return float(np.sqrt(max(float(np.sum(c * H)), 0.0)))


def _category(reason, pstat, br, bp, thr):
    """(category text without numbers, detail of this GCP) of a GCP not used."""
    if reason == DISABLED:
        return "disabled", ""
    if reason == UNUSABLE:
        if pstat == PointwiseStatus.PITCH_CONDITION:
            return "unusable: Result 4 fails for the pitch", ""
        if pstat == PointwiseStatus.ROLL_CONDITION:
            return "unusable: Result 4 fails for the roll", ""
        return "unusable: " + PointwiseStatus.describe(pstat).replace("unusable: ", ""), ""
    if reason == REJECTED_BOUND:
        which = "roll" if abs(br) >= abs(bp) else "pitch"
        return (
            f"rejected: |{which} - measured| above the bound",
            f", {max(abs(br), abs(bp)):.0f} µrad > {thr:.0f}",
        )
    return "rejected: post-fit residual above the noise level", ""


def _no_usable_message(gcps, reason, pstat, b_roll, b_pitch, thr, max_groups=3) -> str:
    """One short line (its length does not grow with the number of GCPs): the GCPs
    grouped by why they are not used, the largest groups first, with the first GCP of
    each group."""
    groups = {}
    for k in range(len(gcps)):  # builds the message of a failed run only
        cat, detail = _category(reason[k], pstat[k], b_roll[k], b_pitch[k], thr[k])
        if cat not in groups:
            name = str(gcps.id[k])
            groups[cat] = [0, (name if len(name) <= 20 else name[:19] + "…") + detail]
        groups[cat][0] += 1
    order = sorted(groups.items(), key=lambda kv: -kv[1][0])
    parts = [
        f"{n} GCP{'s' if n > 1 else ''} {cat} (first: {first})"
        for cat, (n, first) in order[:max_groups]
    ]
    rest = sum(n for _, (n, _) in order[max_groups:])
    if rest:
        parts.append(f"{rest} more for other reasons")
    return f"no usable GCP among {len(gcps)}: " + "; ".join(parts)


def _status_text(reason, pstat, br, bp, thr):
    if reason == USED:
        return "used"
    if reason == DISABLED:
        return "disabled"
    if reason == UNUSABLE:
        return PointwiseStatus.describe(pstat)
    if reason == REJECTED_BOUND:
        worst = max(abs(br), abs(bp))
        which = "roll" if abs(br) >= abs(bp) else "pitch"
        return f"rejected: |{which} - measured| = {worst:.1f} µrad > {thr:.1f} µrad"
    return "rejected: post-fit residual above the noise level"
