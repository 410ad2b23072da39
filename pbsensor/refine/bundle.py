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
  a9, b9`` (the velocity polynomials stay fixed, as Rodrigues & Machado (2019) prescribe).

Parametric least squares with weighted constraints: each constrained parameter is a
pseudo-observation of its initial (metadata) value with weight ``sigma0^2 / sigma^2``
(Rodrigues & Machado 2019: 3000 m, 1000 m/s, 4 degrees; ``d1, d2, a9, b9`` free).  Outputs: adjusted
parameters with a-posteriori standard deviations, ``sigma0_hat^2`` and the chi-square
test at 95 % (Table 8), image residual RMSE in mm and px; check points: RMSE in the
Local Geodetic System (E, N, planimetric; eq. 14–15, Table 9) and the Z-test for trends
(Table 10).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Dict, Optional, Sequence

import numpy as np

from .._limits import MIN_BUNDLE_GCPS
from ..errors import BundleError, GcpError
from ..io.sigmas import _SIGMA_KEYS, DEFAULT_SIGMAS, GROUPS, PARAMETERS
from ..platforms import PolynomialPlatform, StateVectorEphemeris, UCLKeplerPlatform
from .adjustment import Adjustment, adjust
from .checkpoints import CheckPointStats
from .product import require_ipol_model

__all__ = [
    "KEPLER_PARAMETERS",
    "POLYNOMIAL_PARAMETERS",
    "parameter_names",
    "collinearity",
    "BundleResult",
    "bundle_adjust",
    "format_tables",
    "bundle_input",
]

KEPLER_PARAMETERS = ("X0", "Y0", "Z0", "V0X", "V0Y", "V0Z", "R0", "P0", "PSI0", "d1", "d2")


POLYNOMIAL_PARAMETERS = (
    "X0",
    "a1",
    "b1",
    "Y0",
    "a2",
    "b2",
    "Z0",
    "a3",
    "b3",
    "R0",
    "P0",
    "PSI0",
    "a9",
    "b9",
)


def parameter_names(platform) -> tuple:
    """The unknowns of Table 7 for a platform (Kepler or polynomial)."""
    if isinstance(platform, UCLKeplerPlatform):
        return KEPLER_PARAMETERS
    if isinstance(platform, PolynomialPlatform):
        return POLYNOMIAL_PARAMETERS
    raise BundleError(
        f"the bundle adjustment needs a 'ucl_kepler' or 'polynomial' platform, "
        f"not {type(platform).__name__} (convert state vectors with "
        "UCLKeplerPlatform.from_ephemeris or PolynomialPlatform.fit)",
        field="orbit.model",
    )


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
            rows[k][:3] = x[3 * k : 3 * k + 3]
        plat = dataclasses.replace(platform, position=tuple(tuple(r) for r in rows))
    return plat, att


_STEPS = {
    "X0": 1.0,
    "Y0": 1.0,
    "Z0": 1.0,
    "V0X": 1e-2,
    "V0Y": 1e-2,
    "V0Z": 1e-2,
    "a1": 1e-2,
    "a2": 1e-2,
    "a3": 1e-2,
    "b1": 1e-3,
    "b2": 1e-3,
    "b3": 1e-3,
    "R0": 1e-7,
    "P0": 1e-7,
    "PSI0": 1e-7,
    "d1": 1e-7,
    "d2": 1e-7,
    "a9": 1e-7,
    "b9": 1e-7,
}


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
        return float(np.sqrt(np.mean(self.vx_mm**2)))

    @property
    def rmse_y_mm(self) -> float:
        return float(np.sqrt(np.mean(self.vy_mm**2)))

    @property
    def rmse_x_px(self) -> float:
        return self.rmse_x_mm / self.pixel_size_mm

    @property
    def rmse_y_px(self) -> float:
        return self.rmse_y_mm / self.pixel_size_mm

    def to_dict(self) -> dict:
        a = self.adjustment
        return {
            "parameters": [
                {
                    "name": n,
                    "unit": PARAMETERS[n][0],
                    "initial": float(i),
                    "adjusted": float(v),
                    "std": float(s),
                    "sigma_prior": None if not np.isfinite(p) else float(p),
                }
                for n, i, v, s, p in zip(
                    self.names, self.initial, self.adjusted, self.std, self.sigma_prior
                )
            ],
            "n_gcps": int(self.vx_mm.size),
            "n_observations": a.n_obs,
            "n_constraints": a.n_constraints,
            "n_unknowns": len(self.names),
            "degrees_of_freedom": a.dof,
            "sigma0_sq": a.sigma0_sq,
            "chi2": a.chi2,
            "chi2_critical_95": a.chi2_critical,
            "chi2_accepted": a.chi2_accepted,
            "chi2_lower_critical_2_5": a.chi2_lower_critical,
            "sigma0_sq_too_small": a.too_small,
            "iterations": a.iterations,
            "sigma_image_px": self.sigma_image_px,
            "rmse_vx_mm": self.rmse_x_mm,
            "rmse_vy_mm": self.rmse_y_mm,
            "rmse_vx_px": self.rmse_x_px,
            "rmse_vy_px": self.rmse_y_px,
            "residuals": [
                {"id": str(i), "vx_mm": float(x), "vy_mm": float(y)}
                for i, x, y in zip(self.ids, self.vx_mm, self.vy_mm)
            ],
        }


def _check_gcps_in_scene(model, row, col, lon, lat, h, ids, path, margin=0.1):
    n_rows, n_cols = model.extent_rows, model.instrument.n_cols
    for name, a, n in (("row", row, n_rows), ("col", col, n_cols)):
        bad = np.flatnonzero((a < -0.5 - margin * n) | (a > n - 0.5 + margin * n))
        if bad.size:
            k = bad[0]
            raise GcpError(
                f"{name} {a[k]:g} is far outside the image (0 .. {n - 1})",
                path=path,
                record=f"id {ids[k]}",
                field=name,
            )
    pr, pc, st = model.project(lon, lat, h, return_status=True)
    far = (st != 0) | ~(
        (pr > -0.5 - margin * n_rows)
        & (pr < n_rows - 0.5 + margin * n_rows)
        & (pc > -0.5 - margin * n_cols)
        & (pc < n_cols - 0.5 + margin * n_cols)
    )
    if far.any():
        k = int(np.argmax(far))
        where = (
            f"projects to row {pr[k]:.0f}, col {pc[k]:.0f}"
            if st[k] == 0
            else "cannot be projected into the image"
        )
        raise GcpError(
            f"ground point ({lon[k]:.6f}, {lat[k]:.6f}, {h[k]:g} m) {where}: far "
            f"outside the scene ({n_rows} x {n_cols} px); check its coordinates "
            "and CRS",
            path=path,
            record=f"id {ids[k]}",
            field="lon/lat",
        )


def bundle_adjust(
    model,
    row,
    col,
    lon_deg,
    lat_deg,
    h,
    *,
    ids=None,
    sigmas=None,
    fixed: Sequence[str] = (),
    path=None,
    check_inside: bool = True,
    max_iter: int = 30,
    progress=None,
) -> BundleResult:
    """Bundle adjustment of a model's platform and attitude from GCPs.

    Rodrigues & Machado (2019), §3.

    Parameters
    ----------
    model : PushbroomModel
        Its platform must be :class:`~pbsensor.platforms.UCLKeplerPlatform` or
        :class:`~pbsensor.platforms.PolynomialPlatform`; its attitude any attitude with
        ``roll``, ``pitch``, ``yaw`` coefficient fields (e.g.
        :class:`~pbsensor.attitude.orbit_attitude.OrbitAttitude`).  Its current parameters are the
        initial values and the constrained (pseudo-observed) values.
    row, col, lon_deg, lat_deg, h : array_like
        GCPs: image coordinates and ground coordinates (h above the Earth model).
    ids : array_like of str, optional
        GCP identifiers (for messages and the report).
    sigmas : dict, optional
        A-priori standard deviations (see :func:`validate_sigma`), on top of the
        defaults (Rodrigues & Machado's 3000 m, 1000 m/s, 4 deg; image 1 px) and of the ``sigma``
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
    require_ipol_model(model, "bundle adjustment")
    plat, att = model.orbit, model.attitude
    names_all = parameter_names(plat)
    row, col, lon, lat, h = (
        np.asarray(a, dtype=float).ravel() for a in (row, col, lon_deg, lat_deg, h)
    )
    n = row.size
    ids = np.arange(1, n + 1).astype(str) if ids is None else np.asarray(ids).astype(str)
    for name, a in (("row", row), ("col", col), ("lon", lon), ("lat", lat), ("h", h)):
        if a.size != n:
            raise GcpError(f"{name} has {a.size} values, expected {n}", path=path, field=name)
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise GcpError(
                f"{name} is not a finite number", path=path, record=f"id {ids[bad[0]]}", field=name
            )
    if n < MIN_BUNDLE_GCPS:
        raise BundleError(
            f"too few observations: {n} GCPs; a bundle adjustment needs at least "
            f"{MIN_BUNDLE_GCPS} (the 6 "
            "exterior-orientation unknowns of a resection need 3 points, 2 observations "
            "each)",
            path=path,
        )
    unknown = [f for f in fixed if f not in names_all]
    if unknown:
        raise BundleError(
            f"cannot fix {unknown[0]!r}: not a parameter of this platform ({', '.join(names_all)})",
            field="fixed",
        )
    if check_inside and n:
        _check_gcps_in_scene(model, row, col, lon, lat, h, ids, path)
    sig_all, sig_px = _resolve_sigmas(
        names_all,
        [DEFAULT_SIGMAS, getattr(plat, "sigma", None), getattr(att, "sigma", None), sigmas],
    )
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
    adj = adjust(
        fun,
        x_all[free],
        obs,
        sig_px * w_mm,
        x_all[free],
        sig_all[free],
        progress=progress,
        steps=steps,
        names=names,
        max_iter=max_iter,
    )
    new_plat, new_att = _build(plat, att, names_all, full(adj.x))
    new_model = model.replace(orbit=new_plat, attitude=new_att)
    fac = np.array([PARAMETERS[nm][1] for nm in names])
    return BundleResult(
        new_model,
        names,
        x_all[free] * fac,
        adj.x * fac,
        adj.std * fac,
        sig_all[free] * fac,
        adj,
        adj.residuals[:n],
        adj.residuals[n:],
        ids,
        w_mm,
        sig_px,
    )


# ---------------------------------------------------------------------- report
def format_tables(
    results: Dict[str, BundleResult],
    checks: Optional[Dict[str, CheckPointStats]] = None,
    title: str = "",
) -> str:
    """Text tables in the style of Rodrigues & Machado (2019): parameters, Table 8,
    Table 9, Table 10, for one or more experiments ``{label: result}``."""
    lines = []
    if title:
        lines += [title, "=" * len(title), ""]
    for label, r in results.items():
        lines.append(f"Adjusted parameters - {label}")
        lines.append(
            f"  {'parameter':<10}{'unit':<8}{'initial':>18}{'adjusted':>18}"
            f"{'std dev':>14}{'sigma prior':>13}"
        )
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
    lines.append(
        row("unknowns / constraints", lambda r: f"{len(r.names)} / {r.adjustment.n_constraints}")
    )
    lines.append(row("degrees of freedom", lambda r: f"{r.adjustment.dof}"))
    lines.append(row("chi2(gl; 0.95)", lambda r: f"{r.adjustment.chi2_critical:.4f}"))
    lines.append(row("chi2 calc", lambda r: f"{r.adjustment.chi2:.4f}"))
    lines.append(row("sigma0^2 a posteriori", lambda r: f"{r.adjustment.sigma0_sq:.4f}"))
    lines.append(row("sigma0^2 a priori", lambda r: "1"))
    lines.append(row("H0 accepted (95 %)", lambda r: "yes" if r.adjustment.chi2_accepted else "NO"))
    lines.append(row("RMSE Vxc (mm)", lambda r: f"{r.rmse_x_mm:.4f}"))
    lines.append(row("RMSE Vyc (mm)", lambda r: f"{r.rmse_y_mm:.4f}"))
    lines.append(row("RMSE Vxc / Vyc (px)", lambda r: f"{r.rmse_x_px:.3f} / {r.rmse_y_px:.3f}"))
    lines.append("")
    for label, r in results.items():
        a = r.adjustment
        if a.too_small:
            lines.append(
                f"WARNING ({label}): sigma0^2 = {a.sigma0_sq:.4g} is far below its "
                f"a-priori value (chi2 {a.chi2:.4g} < {a.chi2_lower_critical:.4g}, "
                "the 2.5 % quantile): the GCPs do not determine the free "
                "parameters and the adjusted values are not meaningful; add GCPs "
                "or constrain the free parameters (a-priori sigmas)."
            )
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
        lines.append(
            crow(
                "trend E / N",
                lambda c: f"{'yes' if c.trend_E else 'no'} / {'yes' if c.trend_N else 'no'}",
            )
        )
        lines.append("")
    return "\n".join(lines)


def _gcp_arrays(g):
    m = g.enabled
    return (g.row[m], g.col[m], g.lon_deg[m], g.lat_deg[m], g.h[m], g.id[m])


def bundle_input(model):
    """``(model, note)``: the model a bundle adjustment starts from.  Sampled state
    vectors are replaced by the Modified UCL Kepler platform of the sample at or before
    row 0, as Rodrigues & Machado (2019) §3.1 does; other platforms are used as they are.

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> m, note = bundle_input(pbsensor.load_scene(ex / "scene_state_vectors.json").model)
    >>> type(m.orbit).__name__, note.startswith("state vectors replaced")
    ('UCLKeplerPlatform', True)
    """
    require_ipol_model(model, "bundle adjustment")
    if isinstance(model.orbit, StateVectorEphemeris):
        k = UCLKeplerPlatform.from_ephemeris(model.orbit, 0.0)
        return (
            model.replace(orbit=k),
            "state vectors replaced by the Modified UCL Kepler "
            f"platform of the sample at t = {k.t0:g} s",
        )
    return model, ""
