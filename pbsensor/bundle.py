"""Bundle adjustment of the Orbit-Attitude model (Rodrigues & Machado 2019, §3).

Collinearity equations (7)–(8) in pbsensor's camera frame (z along the optical axis
towards the ground, so the physical focal plane is at ``z = -f``)::

    x_c = -f (r1 . (X - S(t))) / (r3 . (X - S(t)))   = 0 (the line is at x_c = 0)
    y_c = -f (r2 . (X - S(t))) / (r3 . (X - S(t)))

with ``r1, r2, r3`` the rows of ``R(t) = (P(t) A(t) B)^T`` (eq. 9: Earth-fixed ->
camera), ``t = row * dwell_time_s`` and the observed focal-plane coordinate of
detector ``col`` ``y_c = -w (col - y0)`` (mm).  Unknowns (Table 7):

* Modified UCL Kepler platform: ``X0, Y0, Z0, V0X, V0Y, V0Z, R0, P0, PSI0, d1, d2``;
* 2nd-order polynomial platform: ``X0, a1, b1, Y0, a2, b2, Z0, a3, b3, R0, P0, PSI0,
  a9, b9`` (the velocity polynomials stay fixed, as 001 prescribes).

Parametric least squares with weighted constraints: each constrained parameter is a
pseudo-observation of its initial (metadata) value with weight ``sigma0^2 / sigma^2``
(001: 3000 m, 1000 m/s, 4 degrees; ``d1, d2, a9, b9`` free).  Outputs: adjusted
parameters with a-posteriori standard deviations, ``sigma0_hat^2`` and the chi-square
test at 95 % (Table 8), image residual RMSE in mm and px; check points: RMSE in the
Local Geodetic System (E, N, planimetric; eq. 14–15, Table 9) and the Z-test for trends
(Table 10).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Sequence

import numpy as np

from .errors import GcpError, InputError

__all__ = ["BundleError", "BundleResult", "CheckPointStats", "Adjustment", "adjust",
           "bundle_adjust", "check_point_stats", "rmse_lgs", "z_score", "chi2_test",
           "validate_sigma", "parse_sigmas", "parameter_names", "bundle_command",
           "format_tables", "DEFAULT_SIGMAS"]

_DEG = math.pi / 180.0


class BundleError(InputError):
    """The adjustment cannot be done (singular normal matrix, too few GCPs ...)."""


#: name -> (unit shown, factor internal -> shown, sigma key)
PARAMETERS = {
    "X0": ("m", 1.0, "X0_m"), "Y0": ("m", 1.0, "Y0_m"), "Z0": ("m", 1.0, "Z0_m"),
    "V0X": ("m/s", 1.0, "V0X_m_s"), "V0Y": ("m/s", 1.0, "V0Y_m_s"),
    "V0Z": ("m/s", 1.0, "V0Z_m_s"),
    "a1": ("m/s", 1.0, "a1_m_s"), "a2": ("m/s", 1.0, "a2_m_s"), "a3": ("m/s", 1.0, "a3_m_s"),
    "b1": ("m/s2", 1.0, "b1_m_s2"), "b2": ("m/s2", 1.0, "b2_m_s2"),
    "b3": ("m/s2", 1.0, "b3_m_s2"),
    "R0": ("deg", 1 / _DEG, "R0_deg"), "P0": ("deg", 1 / _DEG, "P0_deg"),
    "PSI0": ("deg", 1 / _DEG, "PSI0_deg"),
    "d1": ("deg/s", 1 / _DEG, "d1_deg_s"), "d2": ("deg/s2", 1 / _DEG, "d2_deg_s2"),
    "a9": ("deg/s", 1 / _DEG, "a9_deg_s"), "b9": ("deg/s2", 1 / _DEG, "b9_deg_s2"),
}
#: group sigma keys -> parameters
GROUPS = {
    "position_m": ("X0", "Y0", "Z0"),
    "velocity_m_s": ("V0X", "V0Y", "V0Z", "a1", "a2", "a3"),
    "acceleration_m_s2": ("b1", "b2", "b3"),
    "attitude_deg": ("R0", "P0", "PSI0"),
    "attitude_rate_deg_s": ("d1", "a9"),
    "attitude_acceleration_deg_s2": ("d2", "b9"),
}
#: Rodrigues & Machado's a-priori standard deviations (§3.1)
DEFAULT_SIGMAS = {"position_m": 3000.0, "velocity_m_s": 1000.0, "attitude_deg": 4.0,
                  "image_px": 1.0}
_SIGMA_KEYS = {spec[2]: name for name, spec in PARAMETERS.items()}

KEPLER_PARAMETERS = ("X0", "Y0", "Z0", "V0X", "V0Y", "V0Z", "R0", "P0", "PSI0", "d1", "d2")
POLYNOMIAL_PARAMETERS = ("X0", "a1", "b1", "Y0", "a2", "b2", "Z0", "a3", "b3", "R0", "P0",
                         "PSI0", "a9", "b9")


def validate_sigma(d, fail: Callable[[str], None]) -> dict:
    """Check a sigma mapping (keys such as ``X0_m``, ``position_m``, ``image_px``; values
    positive numbers, or null for a free parameter).  Calls ``fail(message)`` on error.

    Examples
    --------
    >>> validate_sigma({"position_m": 3000, "d1_deg_s": None}, print)
    {'position_m': 3000.0, 'd1_deg_s': None}
    """
    if not isinstance(d, dict):
        fail("expected an object of standard deviations")
        return {}
    allowed = set(_SIGMA_KEYS) | set(GROUPS) | {"image_px"}
    out = {}
    for k, v in d.items():
        if k not in allowed:
            fail(f"unknown key {k!r}; expected one of {', '.join(sorted(allowed))}")
        if v is None:
            if k == "image_px":
                fail("image_px must be a positive number")
            out[k] = None
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            fail(f"{k}: expected a positive number (or null for a free parameter), got {v!r}")
        out[k] = float(v)
    return out


def parse_sigmas(text: str) -> dict:
    """Parse ``"position_m=3000,velocity_m_s=1000,attitude_deg=4,d1_deg_s=free"``.

    Raises :class:`BundleError` on a bad entry.

    Examples
    --------
    >>> parse_sigmas("position_m=3000, image_px=3, d1_deg_s=free")
    {'position_m': 3000.0, 'image_px': 3.0, 'd1_deg_s': None}
    """
    def fail(msg):
        raise BundleError(f"bad --sigma value: {msg}", field="sigma")
    out = {}
    for item in filter(None, (s.strip() for s in str(text).split(","))):
        if "=" not in item:
            fail(f"{item!r} is not KEY=VALUE")
        k, v = (s.strip() for s in item.split("=", 1))
        if v.lower() in ("free", "none", "null", "inf"):
            out[k] = None
        else:
            try:
                out[k] = float(v)
            except ValueError:
                fail(f"{k}: {v!r} is not a number")
    return validate_sigma(out, fail)


def parameter_names(platform) -> tuple:
    """The unknowns of Table 7 for a platform (Kepler or polynomial)."""
    from .platforms import PolynomialPlatform, UCLKeplerPlatform
    if isinstance(platform, UCLKeplerPlatform):
        return KEPLER_PARAMETERS
    if isinstance(platform, PolynomialPlatform):
        return POLYNOMIAL_PARAMETERS
    raise BundleError(f"the bundle adjustment needs a 'ucl_kepler' or 'polynomial' platform, "
                      f"not {type(platform).__name__} (convert state vectors with "
                      "UCLKeplerPlatform.from_ephemeris or PolynomialPlatform.fit)",
                      field="orbit.model")


def _resolve_sigmas(names, sources):
    """A-priori sigma of each parameter (internal units; inf = free) and of the image."""
    merged = {}
    img = DEFAULT_SIGMAS["image_px"]
    for src in sources:
        if not src:
            continue
        for k, v in src.items():  # groups first, then specific keys
            if k in GROUPS:
                for p in GROUPS[k]:
                    merged[p] = v
        for k, v in src.items():
            if k in _SIGMA_KEYS:
                merged[_SIGMA_KEYS[k]] = v
        if src.get("image_px") is not None:
            img = float(src["image_px"])
    sig = np.full(len(names), np.inf)
    for i, n in enumerate(names):
        v = merged.get(n)
        if v is not None:
            sig[i] = v / PARAMETERS[n][1]
    return sig, img


# ---------------------------------------------------------------------- parameterization
def _pad(c, n):
    c = list(c)
    return c + [0.0] * (n - len(c)) if len(c) < n else c


def _get_params(platform, attitude, names):
    roll, pitch, yaw = (_pad(a, 3) for a in (attitude.roll, attitude.pitch, attitude.yaw))
    att = [roll[0], pitch[0], yaw[0], yaw[1], yaw[2]]
    if names == KEPLER_PARAMETERS:
        return np.array(list(platform.x0) + list(platform.v0) + att)
    rows = [_pad(r, 3) for r in platform.position]
    return np.array(rows[0][:3] + rows[1][:3] + rows[2][:3] + att)


def _build(platform, attitude, names, x):
    x = [float(v) for v in x]
    roll, pitch, yaw = (_pad(a, 3) for a in (attitude.roll, attitude.pitch, attitude.yaw))
    roll[0], pitch[0] = x[-5], x[-4]
    yaw[0], yaw[1], yaw[2] = x[-3], x[-2], x[-1]
    att = dataclasses.replace(attitude, roll=tuple(roll), pitch=tuple(pitch), yaw=tuple(yaw))
    if names == KEPLER_PARAMETERS:
        plat = dataclasses.replace(platform, x0=tuple(x[0:3]), v0=tuple(x[3:6]))
    else:
        rows = [_pad(r, 3) for r in platform.position]
        for k in range(3):
            rows[k][:3] = x[3 * k:3 * k + 3]
        plat = dataclasses.replace(platform, position=tuple(tuple(r) for r in rows))
    return plat, att


_STEPS = {"X0": 1.0, "Y0": 1.0, "Z0": 1.0, "V0X": 1e-2, "V0Y": 1e-2, "V0Z": 1e-2,
          "a1": 1e-2, "a2": 1e-2, "a3": 1e-2, "b1": 1e-3, "b2": 1e-3, "b3": 1e-3,
          "R0": 1e-7, "P0": 1e-7, "PSI0": 1e-7, "d1": 1e-7, "d2": 1e-7, "a9": 1e-7,
          "b9": 1e-7}


def collinearity(model, platform, attitude, t, X):
    """Image coordinates (x_c, y_c) in mm predicted by eq. (7)–(8).

    Parameters
    ----------
    model : PushbroomModel
        Gives the instrument and Earth.
    platform, attitude
        The components to evaluate (may differ from the model's).
    t : ndarray, shape (n,)
        Acquisition times (s).
    X : ndarray, shape (3, n)
        Earth-fixed ground points.
    """
    S, P = platform.state(t, model.earth)
    R = attitude.matrix(t)
    M = P @ R  # camera -> Earth-fixed
    d = X.T - S
    c = np.einsum("nji,nj->ni", M, d)  # M^T d: camera-frame coordinates
    f_mm = model.instrument.focal_length_m * 1e3
    return -f_mm * c[:, 0] / c[:, 2], -f_mm * c[:, 1] / c[:, 2]


# ---------------------------------------------------------------------- generic adjustment
@dataclass(frozen=True)
class Adjustment:
    """Result of :func:`adjust` (parametric least squares with weighted constraints).

    Attributes
    ----------
    x : ndarray
        Adjusted parameters.
    cov : ndarray
        A-posteriori covariance ``sigma0_hat^2 N^-1``.
    residuals : ndarray
        ``observed - predicted`` at the solution.
    constraint_residuals : ndarray
        ``prior - x`` for every parameter (weight 0 for free ones).
    omega : float
        ``v^T P v + v_x^T P_x v_x``.
    dof : int
        ``n_obs + n_constraints - n_unknowns``.
    sigma0_sq : float
        A-posteriori variance factor ``omega / dof``.
    chi2, chi2_critical : float
        ``omega / sigma0_prior^2`` and its 95 % one-sided critical value (001 Table 8).
    chi2_accepted : bool
    iterations : int
    chi2_lower_critical : float
        The lower (1 - confidence) / 2 quantile: a chi2 below it means the residuals
        are far smaller than the observations' accuracy — the GCPs do not determine the
        solution (too few of them for the free parameters), see :attr:`too_small`.
    """

    x: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray
    constraint_residuals: np.ndarray
    omega: float
    dof: int
    sigma0_sq: float
    chi2: float
    chi2_critical: float
    chi2_accepted: bool
    iterations: int
    n_obs: int
    n_constraints: int
    chi2_lower_critical: float = float("nan")

    @property
    def too_small(self) -> bool:
        """True if sigma0_hat^2 is implausibly small (chi2 below the lower quantile)."""
        return bool(self.chi2 < self.chi2_lower_critical)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))


def chi2_test(omega: float, dof: int, sigma0_prior_sq: float = 1.0, confidence: float = 0.95):
    """Chi-square test of ``sigma0_hat^2 = sigma0^2`` as in 001 (one-sided, upper).

    Returns ``(chi2_calc, chi2_critical, accepted)`` with ``chi2_calc = omega / sigma0^2``.

    Examples
    --------
    >>> c, k, ok = chi2_test(89.1743, 138)
    >>> round(k, 4), ok
    (166.4153, True)
    """
    from scipy.stats import chi2
    calc = float(omega / sigma0_prior_sq)
    crit = float(chi2.ppf(confidence, dof))
    return calc, crit, bool(calc <= crit)


def adjust(fun, x0, obs, sigma_obs, prior=None, sigma_prior=None, *, steps=None,
           names=None, max_iter: int = 30, tol: float = 1e-4, confidence: float = 0.95,
           sigma0_prior_sq: float = 1.0, progress=None) -> Adjustment:
    """Gauss–Newton parametric adjustment with weighted constraints.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> predicted observations`` (1-D, length n_obs).
    x0 : array_like
        Initial parameters.
    obs : array_like
        Observations (length n_obs).
    sigma_obs : float or array_like
        Standard deviations of the observations.
    prior, sigma_prior : array_like, optional
        Pseudo-observed parameter values and their standard deviations (``inf`` = free;
        default: ``x0`` and all free).
    steps : array_like, optional
        Central-difference steps per parameter (default ``1e-6 (1 + |x0|)``).
    names : sequence of str, optional
        Parameter names for error messages.

    Raises
    ------
    BundleError
        Singular normal matrix (names the undetermined parameters), fewer equations than
        unknowns, no convergence.

    Examples
    --------
    >>> import numpy as np
    >>> r = adjust(lambda x: np.full(4, x[0]), [0.0], [1.0, 2.0, 3.0, 6.0], 1.0,
    ...            prior=[0.0], sigma_prior=[1.0])
    >>> round(float(r.x[0]), 6), r.dof, round(r.sigma0_sq, 6)
    (2.4, 4, 5.3)
    """
    x = np.array(x0, dtype=float)
    u = x.size
    names = list(names) if names is not None else [f"p{k}" for k in range(u)]
    obs = np.asarray(obs, dtype=float)
    n = obs.size
    w = 1.0 / np.broadcast_to(np.asarray(sigma_obs, float), (n,)) ** 2
    prior = x.copy() if prior is None else np.asarray(prior, dtype=float)
    sp = np.full(u, np.inf) if sigma_prior is None else np.asarray(sigma_prior, dtype=float)
    wx = np.where(np.isfinite(sp), 1.0 / np.where(np.isfinite(sp), sp, 1.0) ** 2, 0.0)
    n_con = int(np.count_nonzero(wx))
    dof = n + n_con - u
    if dof < 0 or n + n_con < u:
        raise BundleError(f"too few observations: {n} image equations and {n_con} "
                          f"constraints for {u} unknowns")
    steps = (1e-6 * (1.0 + np.abs(x))) if steps is None else np.asarray(steps, float)
    it = 0
    N = None
    for it in range(1, max_iter + 1):  # noqa: B007  (it is reported after the loop)
        if progress is not None and progress(min(0.9, 0.15 * it)) is False:
            from .refine.core import Cancelled
            raise Cancelled("bundle adjustment cancelled")
        F = np.asarray(fun(x), dtype=float)
        A = np.empty((n, u))
        for j in range(u):  # a loop over parameters, not points
            e = np.zeros(u)
            e[j] = steps[j]
            A[:, j] = (np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2 * steps[j])
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(F)):
            raise BundleError("the model could not be evaluated at some GCPs (a ray misses "
                              "the Earth or a point is behind the sensor)")
        N = A.T @ (A * w[:, None]) + np.diag(wx)
        rhs = A.T @ (w * (obs - F)) + wx * (prior - x)
        dx = _solve_normal(N, rhs, names)
        x = x + dx
        scale = np.sqrt(np.abs(np.diag(np.linalg.inv(N))))
        if np.all(np.abs(dx) <= tol * np.maximum(scale, 1e-300)):
            break
    else:
        raise BundleError(f"the adjustment did not converge in {max_iter} iterations")
    F = np.asarray(fun(x), dtype=float)
    v = obs - F
    vx = prior - x
    omega = float(np.sum(w * v * v) + np.sum(wx * vx * vx))
    s02 = omega / dof if dof > 0 else float("nan")
    Ninv = np.linalg.inv(N)
    cov = (s02 if dof > 0 else sigma0_prior_sq) * Ninv
    calc, crit, ok = chi2_test(omega, dof, sigma0_prior_sq, confidence) if dof > 0 else \
        (omega, float("nan"), False)
    from scipy.stats import chi2 as _chi2
    lower = float(_chi2.ppf((1.0 - confidence) / 2.0, dof)) if dof > 0 else float("nan")
    return Adjustment(x, cov, v, vx, omega, dof, s02, calc, crit, ok, it, n, n_con, lower)


def _solve_normal(N, rhs, names):
    d = np.sqrt(np.abs(np.diag(N)))
    if np.any(d == 0):
        k = int(np.argmax(d == 0))
        raise BundleError(f"singular normal matrix: parameter {names[k]} is not determined "
                          "by the GCPs and has no constraint")
    Ns = N / np.outer(d, d)
    evals, evecs = np.linalg.eigh(Ns)
    if not evals[0] > 1e-13 * evals[-1]:
        vec = np.abs(evecs[:, 0])
        worst = [names[k] for k in np.argsort(vec)[::-1][:3] if vec[k] > 0.2]
        raise BundleError("singular normal matrix (condition number "
                          f"{evals[-1] / max(evals[0], 1e-300):.3g}): parameters "
                          f"{', '.join(worst)} cannot be separated by these GCPs; add GCPs "
                          "or constrain them (sigma)")
    return np.linalg.solve(Ns, rhs / d) / d


# ---------------------------------------------------------------------- bundle
@dataclass(frozen=True)
class BundleResult:
    """Result of :func:`bundle_adjust`.

    Attributes
    ----------
    model : PushbroomModel
        The adjusted model.
    names : tuple of str
        Estimated parameters (Table 7).
    initial, adjusted, std : ndarray
        In display units (m, m/s, m/s^2, deg, deg/s, deg/s^2; see :data:`PARAMETERS`).
    sigma_prior : ndarray
        A-priori standard deviations in display units (inf = free).
    adjustment : Adjustment
    vx_mm, vy_mm : ndarray
        Image residuals (observed - adjusted model), mm, per enabled GCP.
    ids : ndarray of str
    pixel_size_mm, sigma_image_px : float
    """

    model: object
    names: tuple
    initial: np.ndarray
    adjusted: np.ndarray
    std: np.ndarray
    sigma_prior: np.ndarray
    adjustment: Adjustment
    vx_mm: np.ndarray
    vy_mm: np.ndarray
    ids: np.ndarray
    pixel_size_mm: float
    sigma_image_px: float

    @property
    def rmse_x_mm(self) -> float:
        return float(np.sqrt(np.mean(self.vx_mm ** 2)))

    @property
    def rmse_y_mm(self) -> float:
        return float(np.sqrt(np.mean(self.vy_mm ** 2)))

    @property
    def rmse_x_px(self) -> float:
        return self.rmse_x_mm / self.pixel_size_mm

    @property
    def rmse_y_px(self) -> float:
        return self.rmse_y_mm / self.pixel_size_mm

    def to_dict(self) -> dict:
        a = self.adjustment
        return {
            "parameters": [{"name": n, "unit": PARAMETERS[n][0], "initial": float(i),
                            "adjusted": float(v), "std": float(s),
                            "sigma_prior": None if not np.isfinite(p) else float(p)}
                           for n, i, v, s, p in zip(self.names, self.initial, self.adjusted,
                                                    self.std, self.sigma_prior)],
            "n_gcps": int(self.vx_mm.size), "n_observations": a.n_obs,
            "n_constraints": a.n_constraints, "n_unknowns": len(self.names),
            "degrees_of_freedom": a.dof, "sigma0_sq": a.sigma0_sq, "chi2": a.chi2,
            "chi2_critical_95": a.chi2_critical, "chi2_accepted": a.chi2_accepted,
            "chi2_lower_critical_2_5": a.chi2_lower_critical,
            "sigma0_sq_too_small": a.too_small,
            "iterations": a.iterations, "sigma_image_px": self.sigma_image_px,
            "rmse_vx_mm": self.rmse_x_mm, "rmse_vy_mm": self.rmse_y_mm,
            "rmse_vx_px": self.rmse_x_px, "rmse_vy_px": self.rmse_y_px,
            "residuals": [{"id": str(i), "vx_mm": float(x), "vy_mm": float(y)}
                          for i, x, y in zip(self.ids, self.vx_mm, self.vy_mm)],
        }


def _check_gcps_in_scene(model, row, col, lon, lat, h, ids, path, margin=0.1):
    n_rows, n_cols = model.extent_rows, model.instrument.n_cols
    for name, a, n in (("row", row, n_rows), ("col", col, n_cols)):
        bad = np.flatnonzero((a < -0.5 - margin * n) | (a > n - 0.5 + margin * n))
        if bad.size:
            k = bad[0]
            raise GcpError(f"{name} {a[k]:g} is far outside the image (0 .. {n - 1})",
                           path=path, record=f"id {ids[k]}", field=name)
    pr, pc, st = model.project(lon, lat, h, return_status=True)
    far = (st != 0) | ~((pr > -0.5 - margin * n_rows) & (pr < n_rows - 0.5 + margin * n_rows)
                        & (pc > -0.5 - margin * n_cols) & (pc < n_cols - 0.5 + margin * n_cols))
    if far.any():
        k = int(np.argmax(far))
        where = (f"projects to row {pr[k]:.0f}, col {pc[k]:.0f}" if st[k] == 0 else
                 "cannot be projected into the image")
        raise GcpError(f"ground point ({lon[k]:.6f}, {lat[k]:.6f}, {h[k]:g} m) {where}: far "
                       f"outside the scene ({n_rows} x {n_cols} px); check its coordinates "
                       "and CRS", path=path, record=f"id {ids[k]}", field="lon/lat")


def bundle_adjust(model, row, col, lon_deg, lat_deg, h, *, ids=None, sigmas=None,
                  fixed: Sequence[str] = (), path=None, check_inside: bool = True,
                  max_iter: int = 30, progress=None) -> BundleResult:
    """Bundle adjustment of a model's platform and attitude from GCPs (001 §3).

    Parameters
    ----------
    model : PushbroomModel
        Its platform must be :class:`~pbsensor.platforms.UCLKeplerPlatform` or
        :class:`~pbsensor.platforms.PolynomialPlatform`; its attitude any attitude with
        ``roll``, ``pitch``, ``yaw`` coefficient fields (e.g.
        :class:`~pbsensor.lookangles.OrbitAttitude`).  Its current parameters are the
        initial values and the constrained (pseudo-observed) values.
    row, col, lon_deg, lat_deg, h : array_like
        GCPs: image coordinates and ground coordinates (h above the Earth model).
    ids : array_like of str, optional
        GCP identifiers (for messages and the report).
    sigmas : dict, optional
        A-priori standard deviations (see :func:`validate_sigma`), on top of the
        defaults (001's 3000 m, 1000 m/s, 4 deg; image 1 px) and of the ``sigma``
        fields of the platform and attitude.
    fixed : sequence of str
        Parameters kept at their initial values.
    path : str, optional
        GCP file name for error messages.
    check_inside : bool
        Refuse GCPs far outside the scene (image coordinates or projected ground
        coordinates more than 10 % of the image size outside it).

    Returns
    -------
    BundleResult

    Raises
    ------
    GcpError, BundleError

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> model = pbsensor.load_scene(ex / "scene_kepler.json").model
    >>> g = pbsensor.read_gcps(ex / "gcp70.csv")
    >>> res = bundle_adjust(model, g.row, g.col, g.lon_deg, g.lat_deg, g.h)
    >>> res.adjustment.dof, res.adjustment.chi2_accepted
    (138, True)
    """
    plat, att = model.orbit, model.attitude
    names_all = parameter_names(plat)
    row, col, lon, lat, h = (np.asarray(a, dtype=float).ravel()
                             for a in (row, col, lon_deg, lat_deg, h))
    n = row.size
    ids = np.arange(1, n + 1).astype(str) if ids is None else np.asarray(ids).astype(str)
    for name, a in (("row", row), ("col", col), ("lon", lon), ("lat", lat), ("h", h)):
        if a.size != n:
            raise GcpError(f"{name} has {a.size} values, expected {n}", path=path, field=name)
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise GcpError(f"{name} is not a finite number", path=path,
                           record=f"id {ids[bad[0]]}", field=name)
    unknown = [f for f in fixed if f not in names_all]
    if unknown:
        raise BundleError(f"cannot fix {unknown[0]!r}: not a parameter of this platform "
                          f"({', '.join(names_all)})", field="fixed")
    if check_inside and n:
        _check_gcps_in_scene(model, row, col, lon, lat, h, ids, path)
    sig_all, sig_px = _resolve_sigmas(names_all, [DEFAULT_SIGMAS, getattr(plat, "sigma", None),
                                                  getattr(att, "sigma", None), sigmas])
    x_all = _get_params(plat, att, names_all)
    free = np.array([nm not in fixed for nm in names_all])
    names = tuple(nm for nm in names_all if nm not in fixed)
    X = model.earth.to_cartesian(lon, lat, h)
    t = row * model.instrument.dwell_time_s
    w_mm = model.instrument.pixel_size_m * 1e3
    yc_obs = -w_mm * (col - model.instrument.principal_point_col)
    obs = np.concatenate([np.zeros(n), yc_obs])

    def full(xf):
        xa = x_all.copy()
        xa[free] = xf
        return xa

    def fun(xf):
        p, a = _build(plat, att, names_all, full(xf))
        xc, yc = collinearity(model, p, a, t, X)
        return np.concatenate([xc, yc])

    steps = np.array([_STEPS[nm] for nm in names])
    adj = adjust(fun, x_all[free], obs, sig_px * w_mm, x_all[free], sig_all[free],
                 progress=progress,
                 steps=steps, names=names, max_iter=max_iter)
    new_plat, new_att = _build(plat, att, names_all, full(adj.x))
    new_model = model.replace(orbit=new_plat, attitude=new_att)
    fac = np.array([PARAMETERS[nm][1] for nm in names])
    return BundleResult(new_model, names, x_all[free] * fac, adj.x * fac, adj.std * fac,
                        sig_all[free] * fac, adj, adj.residuals[:n], adj.residuals[n:], ids,
                        w_mm, sig_px)


# ---------------------------------------------------------------------- check points
def rmse_lgs(d) -> float:
    """Eq. (14)–(15): ``sqrt(sum d^2 / (n - 1))``.

    Examples
    --------
    >>> round(rmse_lgs([1.0, 2.0, 3.0, -1.0]), 6)
    2.236068
    """
    d = np.asarray(d, dtype=float)
    return float(np.sqrt(np.sum(d * d) / (d.size - 1)))


def z_score(d) -> float:
    """Z statistic of ``H0: mu = 0`` for discrepancies d: ``mean / (s / sqrt(n))``
    (s with ``n - 1``; 001 Table 10).

    Examples
    --------
    >>> round(z_score([1.0, 2.0, 3.0, -1.0]), 4)
    1.4639
    """
    d = np.asarray(d, dtype=float)
    return float(np.mean(d) / (np.std(d, ddof=1) / np.sqrt(d.size)))


@dataclass(frozen=True)
class CheckPointStats:
    """Check-point accuracy in the Local Geodetic System (001 eq. 14–15, Tables 9–10).

    Attributes
    ----------
    ids : ndarray of str
    dE_m, dN_m : ndarray
        Discrepancies (model minus check point) along the LGS E (X_L) and N (Y_L) axes.
    origin_lon_deg, origin_lat_deg : float
        Origin of the LGS (centroid of the check points).
    rmse_E_m, rmse_N_m, rmse_planimetric_m : float
    z_E, z_N, z_critical : float
        Z scores and the two-sided 95 % critical value (1.96).
    """

    ids: np.ndarray
    dE_m: np.ndarray
    dN_m: np.ndarray
    origin_lon_deg: float
    origin_lat_deg: float
    rmse_E_m: float
    rmse_N_m: float
    rmse_planimetric_m: float
    z_E: float
    z_N: float
    z_critical: float
    n_failed: int = 0

    @property
    def trend_E(self) -> bool:
        return abs(self.z_E) > self.z_critical

    @property
    def trend_N(self) -> bool:
        return abs(self.z_N) > self.z_critical

    def to_dict(self) -> dict:
        return {"n": int(self.ids.size), "origin_lon_deg": self.origin_lon_deg,
                "origin_lat_deg": self.origin_lat_deg, "rmse_E_m": self.rmse_E_m,
                "rmse_N_m": self.rmse_N_m, "rmse_planimetric_m": self.rmse_planimetric_m,
                "z_E": self.z_E, "z_N": self.z_N, "z_critical": self.z_critical,
                "trend_E": self.trend_E, "trend_N": self.trend_N,
                "points": [{"id": str(i), "dE_m": float(e), "dN_m": float(nn)}
                           for i, e, nn in zip(self.ids, self.dE_m, self.dN_m)]}


def check_point_stats(model, row, col, lon_deg, lat_deg, h, *, ids=None, path=None,
                      confidence: float = 0.95) -> CheckPointStats:
    """Localize check points with ``model`` at their own heights and compare them with
    their ground coordinates in the LGS (E, N at the check points' centroid).

    Raises
    ------
    GcpError
        Fewer than 2 check points, or check points the model cannot localize.

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> model = pbsensor.load_scene(ex / "scene_kepler.json").model
    >>> c = pbsensor.read_gcps(ex / "check43.csv")
    >>> st = check_point_stats(model, c.row, c.col, c.lon_deg, c.lat_deg, c.h)
    >>> st.ids.size, st.rmse_planimetric_m > 0
    (43, True)
    """
    from scipy.stats import norm
    row, col, lon, lat, h = (np.asarray(a, dtype=float).ravel()
                             for a in (row, col, lon_deg, lat_deg, h))
    n = row.size
    ids = np.arange(1, n + 1).astype(str) if ids is None else np.asarray(ids).astype(str)
    if n < 2:
        raise GcpError(f"{n} check point(s); at least 2 are needed for the statistics",
                       path=path)
    elon, elat, st = model.localize(row, col, h, return_status=True)
    if np.any(st != 0):
        k = int(np.argmax(st != 0))
        from .earth import Status
        raise GcpError(f"check point cannot be localized: {Status.describe(st[k])}",
                       path=path, record=f"id {ids[k]}", field="row/col")
    earth = model.earth
    Xt = earth.to_cartesian(lon, lat, h)
    Xe = earth.to_cartesian(elon, elat, h)
    lon0, lat0, _ = earth.to_geodetic(Xt.mean(axis=1))
    E, N, _U = earth.enu_basis(float(lon0), float(lat0))
    D = Xe - Xt
    dE = E @ D
    dN = N @ D
    rE, rN = rmse_lgs(dE), rmse_lgs(dN)
    zc = float(norm.ppf(1 - (1 - confidence) / 2))
    return CheckPointStats(ids, dE, dN, float(lon0), float(lat0), rE, rN,
                           float(np.hypot(rE, rN)), z_score(dE), z_score(dN), zc)


# ---------------------------------------------------------------------- report
def format_tables(results: Dict[str, BundleResult],
                  checks: Optional[Dict[str, CheckPointStats]] = None,
                  title: str = "") -> str:
    """001-style text tables (parameters, Table 8, Table 9, Table 10) for one or more
    experiments ``{label: result}``."""
    lines = []
    if title:
        lines += [title, "=" * len(title), ""]
    for label, r in results.items():
        lines.append(f"Adjusted parameters - {label}")
        lines.append(f"  {'parameter':<10}{'unit':<8}{'initial':>18}{'adjusted':>18}"
                     f"{'std dev':>14}{'sigma prior':>13}")
        for nm, i, v, s, p in zip(r.names, r.initial, r.adjusted, r.std, r.sigma_prior):
            unit = PARAMETERS[nm][0]
            ps = "free" if not np.isfinite(p) else f"{p:.4g}"
            lines.append(f"  {nm:<10}{unit:<8}{i:>18.9g}{v:>18.9g}{s:>14.4g}{ps:>13}")
        lines.append("")
    labels = list(results)
    w = max(26, max(len(s) for s in labels) + 2)
    lines.append("Table 8 - results of the adjustments of observations")
    lines.append(" " * 28 + "".join(f"{s:>{w}}" for s in labels))

    def row(name, fmt):
        return f"  {name:<26}" + "".join(f"{fmt(results[s]):>{w}}" for s in labels)
    lines.append(row("GCPs / equations", lambda r: f"{r.vx_mm.size} / {r.adjustment.n_obs}"))
    lines.append(row("unknowns / constraints",
                     lambda r: f"{len(r.names)} / {r.adjustment.n_constraints}"))
    lines.append(row("degrees of freedom", lambda r: f"{r.adjustment.dof}"))
    lines.append(row("chi2(gl; 0.95)", lambda r: f"{r.adjustment.chi2_critical:.4f}"))
    lines.append(row("chi2 calc", lambda r: f"{r.adjustment.chi2:.4f}"))
    lines.append(row("sigma0^2 a posteriori", lambda r: f"{r.adjustment.sigma0_sq:.4f}"))
    lines.append(row("sigma0^2 a priori", lambda r: "1"))
    lines.append(row("H0 accepted (95 %)",
                     lambda r: "yes" if r.adjustment.chi2_accepted else "NO"))
    lines.append(row("RMSE Vxc (mm)", lambda r: f"{r.rmse_x_mm:.4f}"))
    lines.append(row("RMSE Vyc (mm)", lambda r: f"{r.rmse_y_mm:.4f}"))
    lines.append(row("RMSE Vxc / Vyc (px)",
                     lambda r: f"{r.rmse_x_px:.3f} / {r.rmse_y_px:.3f}"))
    lines.append("")
    for label, r in results.items():
        a = r.adjustment
        if a.too_small:
            lines.append(f"WARNING ({label}): sigma0^2 = {a.sigma0_sq:.4g} is far below its "
                         f"a-priori value (chi2 {a.chi2:.4g} < {a.chi2_lower_critical:.4g}, "
                         "the 2.5 % quantile): the GCPs do not determine the free "
                         "parameters and the adjusted values are not meaningful; add GCPs "
                         "or constrain the free parameters (--sigmas).")
            lines.append("")
    if checks:
        cl = [s for s in labels if s in checks]
        lines.append("Table 9 - planimetric accuracy at the check points (LGS)")
        lines.append(" " * 28 + "".join(f"{s:>{w}}" for s in cl))

        def crow(name, fmt):
            return f"  {name:<26}" + "".join(f"{fmt(checks[s]):>{w}}" for s in cl)
        lines.append(crow("check points", lambda c: f"{c.ids.size}"))
        lines.append(crow("RMSE X_L (E) (m)", lambda c: f"{c.rmse_E_m:.2f}"))
        lines.append(crow("RMSE Y_L (N) (m)", lambda c: f"{c.rmse_N_m:.2f}"))
        lines.append(crow("Resulting RMSE (m)", lambda c: f"{c.rmse_planimetric_m:.2f}"))
        lines.append("")
        lines.append("Table 10 - Z test for trends (H0: mean discrepancy = 0, 95 %)")
        lines.append(" " * 28 + "".join(f"{s:>{w}}" for s in cl))
        lines.append(crow("Z score X_L (E)", lambda c: f"{c.z_E:.4f}"))
        lines.append(crow("Z score Y_L (N)", lambda c: f"{c.z_N:.4f}"))
        lines.append(crow("+-Z(1 - alpha/2)", lambda c: f"+-{c.z_critical:.2f}"))
        lines.append(crow("trend E / N", lambda c: f"{'yes' if c.trend_E else 'no'} / "
                                                   f"{'yes' if c.trend_N else 'no'}"))
        lines.append("")
    return "\n".join(lines)


def _gcp_arrays(g):
    m = g.enabled
    return (g.row[m], g.col[m], g.lon_deg[m], g.lat_deg[m], g.h[m], g.id[m])


def bundle_input(model):
    """``(model, note)``: the model a bundle adjustment starts from.  Sampled state
    vectors are replaced by the Modified UCL Kepler platform of the sample at or before
    row 0, as 001 §3.1 does; other platforms are used as they are.

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> m, note = bundle_input(pbsensor.load_scene(ex / "scene_state_vectors.json").model)
    >>> type(m.orbit).__name__, note.startswith("state vectors replaced")
    ('UCLKeplerPlatform', True)
    """
    from .platforms import StateVectorEphemeris, UCLKeplerPlatform
    if isinstance(model.orbit, StateVectorEphemeris):
        k = UCLKeplerPlatform.from_ephemeris(model.orbit, 0.0)
        return (model.replace(orbit=k), "state vectors replaced by the Modified UCL Kepler "
                f"platform of the sample at t = {k.t0:g} s")
    return model, ""


def bundle_command(scene, gcp, check=None, output=None, report=None, gcp_crs=None,
                   sigmas=None, fixed: Sequence[str] = ()) -> str:
    """``pbsensor refine --method bundle``: adjust a scene from a GCP file.

    Parameters
    ----------
    scene : str or Scene
        Scene file (or "demo").  A ``state_vectors`` platform is replaced by the Modified
        UCL Kepler platform of the last state vector at or before row 0 (001 §3.1).
    gcp : str
        GCP file (any format :func:`pbsensor.gcps.read_gcps` reads).
    check : str, optional
        Check-point file (same formats) for Tables 9–10.
    output : str, optional
        Where to write the adjusted scene (atomically).
    report : str, optional
        Where to write the JSON report (atomically).
    gcp_crs : str, optional
        CRS of the GCP/check-point coordinates (default WGS 84 lon/lat).
    sigmas : dict or str, optional
        A-priori standard deviations (see :func:`validate_sigma`), or the CLI's
        ``--sigmas`` text (``"position_m=3000,image_px=3"``, see :func:`parse_sigmas`).
    fixed : sequence of str
        Parameters to keep fixed.

    Returns
    -------
    str
        The 001-style text report.

    Raises
    ------
    PbsensorError
        Bad scene, GCPs, sigmas, or an impossible adjustment (the CLI exits with 2).

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> text = bundle_command(ex / "scene_kepler.json", ex / "gcp35.csv",
    ...                       check=ex / "check43.csv", sigmas="image_px=3")
    >>> "Table 8" in text and "Table 10" in text
    True
    """
    from .fileio import write_atomic
    from .gcps import read_gcps
    from .platforms import UCLKeplerPlatform
    from .scene import load_scene, save_scene
    sc = load_scene(scene)
    model, note = bundle_input(sc.model)
    note = f"({note})\n" if note else ""
    if isinstance(sigmas, str):
        sigmas = parse_sigmas(sigmas)  # the CLI's --sigmas text
    elif sigmas is not None:
        sigmas = validate_sigma(sigmas, _raise_sigma)
    g = read_gcps(gcp, crs=gcp_crs)
    cp = None
    if check is not None:  # read and validate everything before adjusting anything
        cp = read_gcps(check, crs=gcp_crs)
        _check_gcps_in_scene(model, *_gcp_arrays(cp), cp.path)
    r, c, lo, la, hh, ids = _gcp_arrays(g)
    res = bundle_adjust(model, r, c, lo, la, hh, ids=ids, sigmas=sigmas, fixed=fixed,
                        path=g.path)
    label = "Modified UCL Kepler" if isinstance(model.orbit, UCLKeplerPlatform) else \
        "Polynomial"
    checks = None
    if cp is not None:
        r, c, lo, la, hh, ids = _gcp_arrays(cp)
        checks = {label: check_point_stats(res.model, r, c, lo, la, hh, ids=ids,
                                           path=cp.path)}
    text = note + format_tables({label: res}, checks,
                                title=f"Bundle adjustment of {sc.name or scene}")
    if report is not None:
        doc = {"scene": str(scene), "platform": label, "adjustment": res.to_dict()}
        if checks:
            doc["check_points"] = checks[label].to_dict()
        write_atomic(report, json.dumps(doc, indent=2) + "\n")
    if output is not None:
        save_scene(sc.with_model(res.model), output)
    return text


def _raise_sigma(message):
    raise BundleError(f"bad sigma: {message}", field="sigma")
