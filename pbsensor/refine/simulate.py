"""Monte Carlo validation of the attitude refinement (IPOL §4, Algorithm 4).

One *trial*: true attitude from the guidance algorithm; GCP image points; true ground
points ``X_k = L(x_k, h_k)`` with heights uniform in [0, 1000] m; noise on the image
points (``sigma_image_px`` on row and col) and the ground points (``sigma_world_m`` on
X, Y, Z), Gaussian or uniform on the circle/sphere of that radius (Algorithm 4 lines
6–9); a roll and pitch perturbation, the degree-``d`` polynomial through ``d + 1``
uniform samples in ``[-eta, eta]`` at ``t = 0, T/d, ..., T`` (lines 10–13); the
refinement; the errors.

Metrics per trial, before (measured attitude) and after (refined attitude):

* roll and pitch error — the true RMS over [0, T] of the error polynomial (µrad),
  computed exactly (the paper's reference code reports ``sqrt(int e^2 dt)``, which is
  ``sqrt(T)`` times larger);
* localization error — eq. (42): the distance between the ground points of the
  principal-point column at the mean GCP height seen with the true and with the
  measured/refined attitude, RMS over ``n_eval`` equispaced times in [0, T] (m).

Everything is vectorized over trials and GCPs: the orbit state at the (noisy) GCP
times, Algorithm 2 in closed form, the batched fits of Algorithm 3 (a QP is solved only
for the trials whose bound is active), the eq. (42) rays from ``S(t), P(t)`` computed
once.  The ``global`` method and yaw refinement loop over trials (scipy least_squares).
"""

from __future__ import annotations

import io
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Optional, Sequence, Tuple, Union

import numpy as np

from ..attitude.guidance import guidance
from ..attitude.polynomial import PolynomialAttitude
from ..errors import Cancelled
from ..geodesy.sphere import SphericalEarth
from ..io.atomic import write_atomic
from ..platforms.circular import CircularOrbit
from ..sensor.instrument import Instrument
from ..sensor.instrument import preset as _preset
from ..sensor.model import PushbroomModel
from .core import USED, _tick, algorithm3, gram_rms, sample_sigma_urad
from .global_ import global_refine
from .options import LAYOUTS, NOISES, SimulationOptions, n_rows_for  # noqa: F401 (re-exported)
from .pointwise import orbital_directions, roll_pitch_from_directions
from .qp import vandermonde

if TYPE_CHECKING:  # pragma: no cover
    from os import PathLike

    from numpy.typing import ArrayLike

__all__ = [
    "simulate",
    "SimulationResult",
    "plot_simulation",
    "regular_points",
    "validate_simulation",
    "METRICS",
    "Cancelled",
]

METRICS = (
    "roll_rmse_before_urad",
    "roll_rmse_after_urad",
    "pitch_rmse_before_urad",
    "pitch_rmse_after_urad",
    "loc_rmse_before_m",
    "loc_rmse_after_m",
)


def regular_points(n: int, n_rows: int, n_cols: int) -> np.ndarray:
    """The benchmark layout: GCP k at row ``(k + 1/2) / n * n_rows``, col
    ``(k + 1/2) / n * n_cols`` (shape ``(n, 2)``).

    Examples
    --------
    >>> regular_points(2, 100, 40).tolist()
    [[25.0, 10.0], [75.0, 30.0]]
    """
    f = (np.arange(n) + 0.5) / n
    return np.stack([f * n_rows, f * n_cols], axis=-1)


@dataclass(frozen=True)
class SimulationResult:
    """Per-trial metrics of :func:`simulate` and a worked example (trial 0)."""

    config: dict
    roll_rmse_before_urad: np.ndarray
    roll_rmse_after_urad: np.ndarray
    pitch_rmse_before_urad: np.ndarray
    pitch_rmse_after_urad: np.ndarray
    loc_rmse_before_m: np.ndarray
    loc_rmse_after_m: np.ndarray
    yaw_rmse_before_urad: Optional[np.ndarray] = None
    yaw_rmse_after_urad: Optional[np.ndarray] = None
    n_used: Optional[np.ndarray] = None
    example: dict = field(default_factory=dict, repr=False)
    elapsed_s: float = 0.0

    @property
    def trials(self) -> int:
        return int(self.loc_rmse_after_m.size)

    def summary(self) -> dict:
        """``{metric: {"median": .., "p90": ..}}``."""
        out = {}
        empty = []
        for k in self._keys():
            v = np.asarray(getattr(self, k), dtype=float)
            v = v[np.isfinite(v)]  # no numpy "All-NaN slice" warning when none is left
            if v.size == 0:
                empty.append(k)
                out[k] = {"median": float("nan"), "p90": float("nan")}
                continue
            out[k] = {"median": float(np.median(v)), "p90": float(np.percentile(v, 90))}
        if empty:
            warnings.warn(
                f"no trial gave a finite {', '.join(empty)} (reported as nan): the "
                "simulated lines of sight missed the Earth or the fits failed",
                stacklevel=1,  # one location: shown once however often it is asked
            )
        return out

    def _keys(self):
        keys = list(METRICS)
        if self.yaw_rmse_before_urad is not None:
            keys += ["yaw_rmse_before_urad", "yaw_rmse_after_urad"]
        return keys

    def to_json_dict(self) -> dict:
        """The ``--json`` document: each metric as ``{"median", "p90", "values"}``."""
        doc = {}
        for k, s in self.summary().items():
            doc[k] = dict(s, values=[float(x) for x in getattr(self, k)])
        doc["config"] = self.config
        return doc

    def table(self) -> str:
        """Median and 90th percentile before/after, as Tables 2–4 of the paper."""
        c = self.config
        lines = [
            f"{self.trials} trials, {c['preset']}, view {tuple(c['view_deg'])}, "
            f"{c['n_gcp']} GCPs ({c['layout']}), sigma = ({c['sigma_image_px']:g} px, "
            f"{c['sigma_world_m']:g} m, {c['noise']}), d = {c['degree']}, "
            f"eta = {c['eta_urad']:g} µrad, method {c['method']}"
            + (" + yaw" if c.get("refine_yaw") else "")
        ]
        lines.append(f"{'':18s}{'before median':>14s}{'p90':>10s}{'after median':>14s}{'p90':>10s}")
        s = self.summary()
        names = [("roll", "roll (µrad)"), ("pitch", "pitch (µrad)"), ("loc", "loc. (m)")]
        if self.yaw_rmse_before_urad is not None:
            names.insert(2, ("yaw", "yaw (µrad)"))
        for key, label in names:
            unit = "m" if key == "loc" else "urad"
            b = s[f"{key}_rmse_before_{unit}"]
            a = s[f"{key}_rmse_after_{unit}"]
            lines.append(
                f"{label:18s}{b['median']:14.3f}{b['p90']:10.3f}{a['median']:14.3f}{a['p90']:10.3f}"
            )
        return "\n".join(lines)


def _poly_tau(c, tau):
    """Evaluate ``sum_k c[..., k] tau^k`` (c: (..., d+1), tau broadcast to (..., m))."""
    out = np.zeros(np.broadcast_shapes(c.shape[:-1] + (1,), np.shape(tau)))
    for k in range(c.shape[-1] - 1, -1, -1):
        out = out * tau + c[..., k : k + 1]
    return out


def _center_ground(S, P, roll, pitch, earth, h0):
    """Ground points of the principal-point column: ``S + r P (sin psi, -sin phi cos psi,
    cos phi cos psi)`` on the sphere at ``h0``.  roll/pitch (K, m), S (m, 3), P (m, 3, 3)."""
    cp = np.cos(pitch)
    d_orb = np.stack([np.sin(pitch), -np.sin(roll) * cp, np.cos(roll) * cp], axis=-1)
    d = np.einsum("mij,kmj->kmi", P, d_orb)
    K, m = roll.shape
    Sb = np.broadcast_to(S, (K, m, 3)).reshape(-1, 3).T
    hh = np.broadcast_to(h0[:, None], (K, m)).ravel()
    X, st = earth.intersect(np.ascontiguousarray(Sb), d.reshape(-1, 3).T.copy(), hh)
    return X, hh


def _loc_error(S, P, roll_true, pitch_true, roll, pitch, earth, h0):
    Xt, hh = _center_ground(S, P, roll_true, pitch_true, earth, h0)
    Xm, _ = _center_ground(S, P, roll, pitch, earth, h0)
    lt, bt, _ = earth.to_geodetic(Xt)
    lm, bm, _ = earth.to_geodetic(Xm)
    return earth.distance_m(lt, bt, lm, bm, hh).reshape(roll.shape)


def _check_progress(progress: Optional[Callable]) -> None:
    if progress is not None and not callable(progress):
        raise ValueError("progress: expected a callable")


def validate_simulation(
    preset: str = "pleiades",
    view_deg: Sequence[float] = (5.0, 1.0, 192.0),
    *,
    points: Optional[ArrayLike] = None,
    n_gcp: Optional[int] = None,
    layout: str = "regular",
    sigma_image_px: float = 0.5,
    sigma_world_m: float = 0.2,
    degree: int = 3,
    fit_degree: Optional[int] = None,
    eta_urad: float = 50.0,
    yaw_eta_urad: float = 0.0,
    trials: int = 100,
    seed: int = 0,
    method: str = "pointwise",
    refine_yaw: bool = False,
    noise: str = "gaussian",
    rejection: str = "noise",
    bound: str = "nodes",
    duration_s: float = 2.5,
    node_lon_deg: float = 30.0,
    initial_position_deg: float = 180.0,
    n_eval: int = 201,
    n_constraints: int = 100,
    chunk: Optional[int] = None,
    solver: str = "auto",
    progress: Optional[Callable] = None,
) -> None:
    """Check every input of :func:`simulate` without running it.

    Takes the arguments of :func:`simulate` and builds their
    :class:`~pbsensor.refine.options.SimulationOptions` (which does the checks), then
    checks ``progress``.  Raises ``ValueError`` whose message starts with the name of the
    bad argument (``"points: point 2 (90000, 1) is outside the image ..."``), so that a
    front end can check everything before it starts (and map the name to its own
    option).

    Examples
    --------
    >>> validate_simulation(n_gcp=4)
    >>> try:
    ...     validate_simulation(points=[(100, 200), (90000, 1)])
    ... except ValueError as exc:
    ...     print(exc)
    points: point 2 (90000, 1) is outside the image (rows 0 .. 35713, cols 0 .. 29999)
    """
    SimulationOptions(
        preset,
        view_deg,
        points=points,
        n_gcp=n_gcp,
        layout=layout,
        sigma_image_px=sigma_image_px,
        sigma_world_m=sigma_world_m,
        degree=degree,
        fit_degree=fit_degree,
        eta_urad=eta_urad,
        yaw_eta_urad=yaw_eta_urad,
        trials=trials,
        seed=seed,
        method=method,
        refine_yaw=refine_yaw,
        noise=noise,
        rejection=rejection,
        bound=bound,
        duration_s=duration_s,
        node_lon_deg=node_lon_deg,
        initial_position_deg=initial_position_deg,
        n_eval=n_eval,
        n_constraints=n_constraints,
        chunk=chunk,
        solver=solver,
    )
    _check_progress(progress)


# -- the stages of a run -------------------------------------------------------------------


@dataclass(frozen=True)
class _Geometry:
    """What every trial shares: the instrument, orbit and guidance attitude of the
    scene, and the eq. (42) geometry (times ``te``, ``S(te)``, ``P(te)``, true roll and
    pitch at ``te``)."""

    instrument: Instrument
    earth: SphericalEarth
    orbit: CircularOrbit
    attitude: PolynomialAttitude
    model: PushbroomModel
    n_rows: int
    duration_s: float
    te: np.ndarray
    S_e: np.ndarray
    P_e: np.ndarray
    roll_e: np.ndarray
    pitch_e: np.ndarray

    @property
    def tau_e(self) -> np.ndarray:
        return self.te / self.duration_s


def _geometry(opts: SimulationOptions) -> _Geometry:
    """The simulated scene (preset, circular orbit, guidance) and the eq. (42) rays."""
    pe = _preset(opts.preset)
    ins = pe["instrument"]
    earth = SphericalEarth()
    orbit = CircularOrbit(
        pe["altitude_m"], pe["inclination_deg"], opts.node_lon_deg, opts.initial_position_deg
    )
    n_rows = n_rows_for(ins, opts.duration_s)
    T = n_rows * ins.dwell_time_s
    roll_deg, pitch_deg, heading_deg = opts.view_deg
    att = guidance(ins, orbit, earth, roll_deg, pitch_deg, heading_deg, T, 3)
    model = PushbroomModel(ins, orbit, att, earth, n_rows=n_rows)
    te = np.linspace(0.0, T, opts.n_eval)
    S_e, P_e = orbit.state(te, earth)
    r_e, p_e, _ = att.angles(te)
    return _Geometry(ins, earth, orbit, att, model, n_rows, T, te, S_e, P_e, r_e, p_e)


@dataclass(frozen=True)
class _Trials:
    """The random draws of every trial (Algorithm 4 lines 2–13), shape ``(K, n, ...)``:
    true GCP image points and heights, image and ground noise, and the roll, pitch and
    yaw perturbations (µrad coefficients in ``tau``)."""

    layout: str
    rows: np.ndarray
    cols: np.ndarray
    h_true: np.ndarray
    img_noise: np.ndarray
    gnd_noise: np.ndarray
    pert_r: np.ndarray
    pert_p: np.ndarray
    pert_y: np.ndarray

    @property
    def n_gcp(self) -> int:
        return self.rows.shape[1]


def _draw_trials(opts: SimulationOptions, geom: _Geometry) -> _Trials:
    """Every random number of the run, from one generator seeded with ``seed``, in a fixed
    order (layout, heights, noise, perturbations): the results do not depend on the
    chunking."""
    rng = np.random.default_rng(opts.seed)
    layout, rows, cols = _gcp_layout(opts, geom, rng)
    K, n = rows.shape
    h_true = rng.uniform(0.0, 1000.0, (K, n))
    img_noise, gnd_noise = _noise(opts, rng, K, n)
    pert_r, pert_p, pert_y = _perturbations(opts, rng)
    return _Trials(layout, rows, cols, h_true, img_noise, gnd_noise, pert_r, pert_p, pert_y)


def _gcp_layout(
    opts: SimulationOptions, geom: _Geometry, rng: np.random.Generator
) -> Tuple[str, np.ndarray, np.ndarray]:
    """``(layout name, rows (K, n), cols (K, n))`` of the true GCP image points."""
    K, n_rows, n_cols = opts.trials, geom.n_rows, geom.instrument.n_cols
    if opts.points is not None:
        pts = np.asarray(opts.points, dtype=float).reshape(-1, 2)
        return "given", _repeat(pts[:, 0], K), _repeat(pts[:, 1], K)
    n = opts.n_gcp
    if opts.layout == "regular":
        pts = regular_points(n, n_rows, n_cols)
        return opts.layout, _repeat(pts[:, 0], K), _repeat(pts[:, 1], K)
    if opts.layout == "random":
        rows = rng.uniform(0, n_rows - 1, (K, n))
        cols = rng.uniform(0, n_cols - 1, (K, n))
        return opts.layout, rows, cols
    centre = rng.uniform(0.1, 0.9, (K, 1)) * n_rows
    rows = centre + rng.uniform(-0.01, 0.01, (K, n)) * n_rows
    cols = _repeat((np.arange(n) + 0.5) / n * n_cols, K)
    return opts.layout, rows, cols


def _repeat(a: np.ndarray, K: int) -> np.ndarray:
    """``a`` (n,) repeated on K rows (a writable copy)."""
    return np.broadcast_to(a, (K, a.shape[0])).copy()


def _noise(
    opts: SimulationOptions, rng: np.random.Generator, K: int, n: int
) -> Tuple[np.ndarray, np.ndarray]:
    """Image (K, n, 2) and ground (K, n, 3) noise: Gaussian, or uniform on the circle /
    sphere of radius sigma (Algorithm 4 lines 6–9)."""
    if opts.noise == "gaussian":
        img = rng.standard_normal((K, n, 2)) * opts.sigma_image_px
        gnd = rng.standard_normal((K, n, 3)) * opts.sigma_world_m
        return img, gnd
    ang = rng.uniform(0, 2 * np.pi, (K, n))
    img = np.stack([np.cos(ang), np.sin(ang)], axis=-1) * opts.sigma_image_px
    g = rng.standard_normal((K, n, 3))
    gnd = g / np.linalg.norm(g, axis=-1, keepdims=True) * opts.sigma_world_m
    return img, gnd


def _perturbations(
    opts: SimulationOptions, rng: np.random.Generator
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw perturbations (K, degree + 1): the degree-d polynomials through
    d + 1 uniform values in [-eta, eta] at tau = 0, 1/d, ..., 1 (lines 10–13)."""
    K, degree = opts.trials, opts.degree
    nodes = np.linspace(0.0, 1.0, degree + 1) if degree > 0 else np.zeros(1)
    Vinv = np.linalg.inv(vandermonde(nodes, degree))
    eta, yaw_eta = opts.eta_urad, opts.yaw_eta_urad
    pert_r = rng.uniform(-eta, eta, (K, degree + 1)) @ Vinv.T
    pert_p = rng.uniform(-eta, eta, (K, degree + 1)) @ Vinv.T
    pert_y = (
        rng.uniform(-yaw_eta, yaw_eta, (K, degree + 1)) @ Vinv.T
        if yaw_eta > 0
        else np.zeros((K, degree + 1))
    )
    return pert_r, pert_p, pert_y


@dataclass(frozen=True)
class _Samples:
    """The pointwise samples of a chunk of trials (Algorithm 2 on the noisy GCPs)."""

    X: np.ndarray  # noisy ground points (k, n, 3)
    S: np.ndarray
    P: np.ndarray
    s: np.ndarray  # look tangents of the noisy columns
    t: np.ndarray  # times of the noisy rows
    tau: np.ndarray
    roll_true: np.ndarray
    pitch_true: np.ndarray
    roll_meas: np.ndarray
    pitch_meas: np.ndarray
    yaw_meas: np.ndarray
    roll_pw: np.ndarray
    pitch_pw: np.ndarray
    status: np.ndarray
    b_roll: np.ndarray  # pointwise minus measured (µrad)
    b_pitch: np.ndarray
    range_m: np.ndarray
    sigma_urad: np.ndarray


def _samples(opts: SimulationOptions, geom: _Geometry, tr: _Trials, sl: slice) -> _Samples:
    """Noisy GCPs of the trials ``sl``, the measured attitude at their times and the
    pointwise roll/pitch samples with their a-priori noise."""
    ins, earth, orbit = geom.instrument, geom.earth, geom.orbit
    lon, lat = geom.model.localize(tr.rows[sl], tr.cols[sl], tr.h_true[sl])
    X = np.moveaxis(earth.to_cartesian(lon, lat, tr.h_true[sl]), 0, -1) + tr.gnd_noise[sl]
    rn = tr.rows[sl] + tr.img_noise[sl, :, 0]
    cn = tr.cols[sl] + tr.img_noise[sl, :, 1]
    t = rn * ins.dwell_time_s
    tau = t / geom.duration_s
    S, P = orbit.state(t, earth)
    rt, pt, yt = geom.attitude.angles(t)
    roll_meas = rt + 1e-6 * _poly_tau(tr.pert_r[sl], tau)
    pitch_meas = pt + 1e-6 * _poly_tau(tr.pert_p[sl], tau)
    yaw_meas = yt + 1e-6 * _poly_tau(tr.pert_y[sl], tau)
    s = ins.tan_look(cn)
    u, v = orbital_directions(S, P, X, s, yaw_meas)
    rh, ph, st = roll_pitch_from_directions(u, v)
    b_r = (rh - roll_meas) * 1e6
    b_p = (ph - pitch_meas) * 1e6
    rng_m = np.linalg.norm(X - S, axis=-1)
    sig = np.maximum(sample_sigma_urad(ins, rng_m, opts.sigma_image_px, opts.sigma_world_m), 1e-3)
    return _Samples(
        X,
        S,
        P,
        s,
        t,
        tau,
        rt,
        pt,
        roll_meas,
        pitch_meas,
        yaw_meas,
        rh,
        ph,
        st,
        b_r,
        b_p,
        rng_m,
        sig,
    )


def _estimate(
    opts: SimulationOptions,
    geom: _Geometry,
    smp: _Samples,
    progress: Optional[Callable],
    first: int,
    K: int,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Algorithm 3 on a chunk, then (``global`` method or yaw) energy (21) per trial:
    ``(roll, pitch, yaw coefficients (µrad, tau), used (k, n))``."""
    res = algorithm3(
        smp.tau,
        smp.b_roll,
        smp.b_pitch,
        smp.status == 0,
        smp.sigma_urad,
        opts.fit_deg,
        opts.eta_urad,
        rejection=opts.rejection,
        bound=opts.bound,
        n_constraints=opts.n_constraints,
        solver=opts.solver,
    )
    c_r, c_p = res["roll"], res["pitch"]
    used = res["reason"] == USED
    if opts.method == "global" or opts.refine_yaw:
        c_y = _global_per_trial(opts, geom, smp, res, used, c_r, c_p, progress, first, K)
    else:
        c_y = np.zeros((c_r.shape[0], 1))
    return c_r, c_p, c_y, used


def _global_per_trial(
    opts: SimulationOptions,
    geom: _Geometry,
    smp: _Samples,
    res: dict,
    used: np.ndarray,
    c_r: np.ndarray,
    c_p: np.ndarray,
    progress: Optional[Callable],
    first: int,
    K: int,
) -> np.ndarray:
    """Energy (21) by least squares, trial by trial (not the default method): updates
    ``c_r``, ``c_p`` in place, returns the yaw coefficients."""
    k = c_r.shape[0]
    c_y = np.zeros((k, opts.fit_deg + 1))
    for j in range(k):  # least_squares per trial
        if j:
            _tick(progress, (first + j) / K)
        sel = used[j]
        dj = int(res["degree"][j])
        if dj < 0:
            continue
        dy = min(dj, 2 * int(sel.sum()) - 2 * (dj + 1) - 1) if opts.refine_yaw else None
        if dy is not None and dy < 0:
            dy = None
        sig_g = float(
            np.hypot(
                opts.sigma_world_m,
                opts.sigma_image_px
                * geom.instrument.tan_per_pixel
                * float(np.median(smp.range_m[j])),
            )
        )
        gf = global_refine(
            smp.S[j, sel],
            smp.P[j, sel],
            smp.X[j, sel],
            smp.s[j, sel],
            smp.tau[j, sel],
            (smp.roll_meas[j, sel], smp.pitch_meas[j, sel], smp.yaw_meas[j, sel]),
            c_r[j, : dj + 1],
            c_p[j, : dj + 1],
            yaw_degree=dy,
            prior_eta_urad=float(res["bound"]),
            prior_scale_m=max(sig_g, 1e-3),
        )
        if opts.method == "global" or dy is not None:
            c_r[j, : dj + 1] = gf.roll_urad
            c_p[j, : dj + 1] = gf.pitch_urad
            c_y[j, : gf.yaw_urad.size] = gf.yaw_urad
    return c_y


class _Metrics:
    """Per-trial metrics of the run, filled chunk by chunk."""

    def __init__(self, K: int) -> None:
        self.values = {k: np.empty(K) for k in METRICS}
        self.yaw_before = np.empty(K)
        self.yaw_after = np.empty(K)
        self.n_used = np.empty(K, int)

    def add(
        self,
        opts: SimulationOptions,
        geom: _Geometry,
        tr: _Trials,
        sl: slice,
        c_r: np.ndarray,
        c_p: np.ndarray,
        c_y: np.ndarray,
        used: np.ndarray,
    ) -> dict:
        """Metrics of the trials ``sl`` from their fitted corrections; returns the error
        polynomials and eq. (42) curves (for the worked example)."""
        m = max(opts.degree, opts.fit_deg) + 1

        def pad(a):
            return np.pad(a, ((0, 0), (0, m - a.shape[1])))

        out = self.values
        err_r = pad(tr.pert_r[sl]) + pad(c_r)
        err_p = pad(tr.pert_p[sl]) + pad(c_p)
        out["roll_rmse_before_urad"][sl] = gram_rms(tr.pert_r[sl])
        out["roll_rmse_after_urad"][sl] = gram_rms(err_r)
        out["pitch_rmse_before_urad"][sl] = gram_rms(tr.pert_p[sl])
        out["pitch_rmse_after_urad"][sl] = gram_rms(err_p)
        self.yaw_before[sl] = gram_rms(tr.pert_y[sl])
        self.yaw_after[sl] = gram_rms(pad(tr.pert_y[sl]) + pad(c_y))
        self.n_used[sl] = used.sum(axis=1)
        h0 = tr.h_true[sl].mean(axis=1)
        loc_b, loc_a = _loc_errors(geom, tr.pert_r[sl], tr.pert_p[sl], err_r, err_p, h0)
        out["loc_rmse_before_m"][sl] = np.sqrt(np.mean(loc_b**2, axis=1))
        out["loc_rmse_after_m"][sl] = np.sqrt(np.mean(loc_a**2, axis=1))
        return {"err_r": err_r, "err_p": err_p, "loc_b": loc_b, "loc_a": loc_a, "h0": h0}


def _loc_errors(
    geom: _Geometry, pert_r, pert_p, err_r, err_p, h0: np.ndarray
) -> Tuple[np.ndarray, np.ndarray]:
    """Eq. (42) before (measured attitude) and after (refined attitude), (k, n_eval) m."""
    tau_e, r_e, p_e = geom.tau_e, geom.roll_e, geom.pitch_e
    e_rb = r_e + 1e-6 * _poly_tau(pert_r, tau_e)
    e_pb = p_e + 1e-6 * _poly_tau(pert_p, tau_e)
    e_ra = r_e + 1e-6 * _poly_tau(err_r, tau_e)
    e_pa = p_e + 1e-6 * _poly_tau(err_p, tau_e)
    shape = (pert_r.shape[0], tau_e.size)
    rb = np.broadcast_to(r_e, shape)
    pb = np.broadcast_to(p_e, shape)
    loc_b = _loc_error(geom.S_e, geom.P_e, rb, pb, e_rb, e_pb, geom.earth, h0)
    loc_a = _loc_error(geom.S_e, geom.P_e, rb, pb, e_ra, e_pa, geom.earth, h0)
    return loc_b, loc_a


def _example(geom: _Geometry, tr: _Trials, smp: _Samples, used: np.ndarray, curves: dict) -> dict:
    """Trial 0, for :func:`plot_simulation` (Figure 9)."""
    tau_e = geom.tau_e
    return {
        "t_s": geom.te,
        "loc_before_m": curves["loc_b"][0],
        "loc_after_m": curves["loc_a"][0],
        "roll_before_urad": _poly_tau(tr.pert_r[:1], tau_e)[0],
        "roll_after_urad": _poly_tau(curves["err_r"][:1], tau_e)[0],
        "pitch_before_urad": _poly_tau(tr.pert_p[:1], tau_e)[0],
        "pitch_after_urad": _poly_tau(curves["err_p"][:1], tau_e)[0],
        "sample_t_s": smp.t[0],
        "used": used[0],
        "roll_sample_urad": (smp.roll_pw[0] - smp.roll_true[0]) * 1e6,
        "pitch_sample_urad": (smp.pitch_pw[0] - smp.pitch_true[0]) * 1e6,
        "rows": tr.rows[0],
        "cols": tr.cols[0],
        "n_rows": geom.n_rows,
        "n_cols": geom.instrument.n_cols,
        "h_mean_m": float(curves["h0"][0]),
    }


def _config(opts: SimulationOptions, geom: _Geometry, tr: _Trials) -> dict:
    """The ``config`` of the result (what was run, with the values as given)."""
    config = {
        "preset": opts.preset,
        "view_deg": list(opts.view_deg),
        "n_gcp": tr.n_gcp,
        "layout": tr.layout,
        "sigma_image_px": opts.sigma_image_px,
        "sigma_world_m": opts.sigma_world_m,
        "degree": opts.degree,
        "fit_degree": opts.fit_deg,
        "eta_urad": opts.eta_urad,
        "yaw_eta_urad": opts.yaw_eta_urad,
        "trials": opts.trials,
        "seed": opts.seed,
        "method": opts.method,
        "refine_yaw": opts.refine_yaw,
        "noise": opts.noise,
        "rejection": opts.rejection,
        "bound": opts.bound,
        "duration_s": geom.duration_s,
        "node_lon_deg": opts.node_lon_deg,
        "initial_position_deg": opts.initial_position_deg,
        "n_eval": opts.n_eval,
    }
    if opts.points is not None:
        config["points"] = np.asarray(opts.points, dtype=float).reshape(-1, 2).tolist()
    return config


def _run(opts: SimulationOptions, progress: Optional[Callable]) -> SimulationResult:
    """The simulation of validated options: draws, then chunk by chunk the pointwise
    samples, the estimation and the metrics, with a progress tick after every chunk."""
    t_start = time.perf_counter()
    geom = _geometry(opts)
    tr = _draw_trials(opts, geom)
    K, chunk = opts.trials, opts.chunk_size
    metrics = _Metrics(K)
    example = {}
    _tick(progress, 0.0)
    for lo in range(0, K, chunk):  # chunks of trials (bounded memory, progress)
        sl = slice(lo, min(K, lo + chunk))
        smp = _samples(opts, geom, tr, sl)
        c_r, c_p, c_y, used = _estimate(opts, geom, smp, progress, sl.start, K)
        curves = metrics.add(opts, geom, tr, sl, c_r, c_p, c_y, used)
        if lo == 0:
            example = _example(geom, tr, smp, used, curves)
        _tick(progress, sl.stop / K)
    yaw = opts.yaw_eta_urad > 0 or opts.refine_yaw
    return SimulationResult(
        _config(opts, geom, tr),
        n_used=metrics.n_used,
        example=example,
        yaw_rmse_before_urad=metrics.yaw_before if yaw else None,
        yaw_rmse_after_urad=metrics.yaw_after if yaw else None,
        elapsed_s=time.perf_counter() - t_start,
        **metrics.values,
    )


def simulate(
    preset: str = "pleiades",
    view_deg: Sequence[float] = (5.0, 1.0, 192.0),
    *,
    points: Optional[ArrayLike] = None,
    n_gcp: Optional[int] = None,
    layout: str = "regular",
    sigma_image_px: float = 0.5,
    sigma_world_m: float = 0.2,
    degree: int = 3,
    fit_degree: Optional[int] = None,
    eta_urad: float = 50.0,
    yaw_eta_urad: float = 0.0,
    trials: int = 100,
    seed: int = 0,
    method: str = "pointwise",
    refine_yaw: bool = False,
    noise: str = "gaussian",
    rejection: str = "noise",
    bound: str = "nodes",
    duration_s: float = 2.5,
    node_lon_deg: float = 30.0,
    initial_position_deg: float = 180.0,
    n_eval: int = 201,
    n_constraints: int = 100,
    chunk: Optional[int] = None,
    solver: str = "auto",
    progress: Optional[Callable] = None,
) -> SimulationResult:
    """Run Algorithm 4 for ``trials`` seeded trials (vectorized).

    Parameters
    ----------
    preset : str
        Instrument and orbit preset (:func:`pbsensor.sensor.instrument.preset`).
    view_deg : (roll, pitch, heading)
        Initial pointing and ground heading of the guidance (degrees).
    points : array_like (n, 2), optional
        True image points (row, col); else ``n_gcp`` points in ``layout``:
        ``regular`` (the benchmark diagonal), ``random`` (uniform, new per trial) or
        ``clustered`` (rows within 2 % of the image height around a random row).
    sigma_image_px, sigma_world_m : float
        Noise on row and col (px) and on each ground coordinate (m).
    degree : int
        Degree ``d`` of the roll/pitch perturbation (and of the fit, unless
        ``fit_degree``).
    eta_urad : float
        Amplitude of the perturbation and the ``eta`` of the refinement.
    yaw_eta_urad : float
        Amplitude of a yaw perturbation of the same kind (0: none, as in the paper).
    trials, seed : int
    method : {"pointwise", "global"}
    refine_yaw : bool
    noise : {"gaussian", "sphere"}
    rejection, bound : str
        As in :func:`pbsensor.refine_attitude`; the a-priori GCP sigmas are the true ones.
    duration_s, node_lon_deg, initial_position_deg : float
        Scene duration, lambda_0, alpha_0.
    n_eval : int
        Times at which eq. (42) is evaluated.
    n_constraints : int
        ``m`` of eq. (38).
    chunk : int, optional
        Trials per vectorized chunk (default: at least 25 chunks, at most 250 trials
        each); the results do not depend on it.
    solver : {"auto", "osqp", "active-set"}
        QP solver of the bounded fits.
    progress : callable, optional
        Fraction in [0, 1], called after every chunk (and every trial of the
        ``global``/yaw methods); returning ``False`` cancels (:class:`Cancelled`).

    Raises
    ------
    ValueError
        A bad input, named first in the message (:func:`validate_simulation`).

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> res = simulate(n_gcp=4, degree=3, trials=20, seed=1)
    >>> s = res.summary()
    >>> s["loc_rmse_after_m"]["median"] < 0.2 * s["loc_rmse_before_m"]["median"]
    True
    """

    opts = SimulationOptions(
        preset,
        view_deg,
        points=points,
        n_gcp=n_gcp,
        layout=layout,
        sigma_image_px=sigma_image_px,
        sigma_world_m=sigma_world_m,
        degree=degree,
        fit_degree=fit_degree,
        eta_urad=eta_urad,
        yaw_eta_urad=yaw_eta_urad,
        trials=trials,
        seed=seed,
        method=method,
        refine_yaw=refine_yaw,
        noise=noise,
        rejection=rejection,
        bound=bound,
        duration_s=duration_s,
        node_lon_deg=node_lon_deg,
        initial_position_deg=initial_position_deg,
        n_eval=n_eval,
        n_constraints=n_constraints,
        chunk=chunk,
        solver=solver,
    )
    _check_progress(progress)
    return _run(opts, progress)


def plot_simulation(
    result: SimulationResult, path: Union[str, "PathLike[str]", None] = None
) -> bytes:
    """Figure 9 of the paper for trial 0 of a simulation.

    Four panels: the GCP image points, the localization error (eq. 42) over time before
    and after the refinement, and the roll and pitch errors over time with the
    pointwise samples (used: dots, rejected: crosses).  Needs matplotlib (imported
    here; the pyplot state and backend are not touched).

    Parameters
    ----------
    result : SimulationResult
        From :func:`simulate` (its ``example``).
    path : str or path-like, optional
        Also write the PNG there (atomically: temporary file + rename).

    Returns
    -------
    bytes
        The PNG image.

    Examples
    --------
    >>> png = plot_simulation(simulate(n_gcp=4, degree=3, trials=3, seed=1))
    >>> png[:4] == b"\\x89PNG"
    True
    """
    # matplotlib: optional extra [plot], only plots need it
    from matplotlib.figure import Figure

    ex = result.example
    fig = Figure(figsize=(11, 8), dpi=90)
    axs = fig.subplots(2, 2)
    ax = axs[0, 0]
    ax.plot(ex["cols"], ex["rows"], "ko")
    ax.set_xlim(0, ex["n_cols"])
    ax.set_ylim(ex["n_rows"], 0)
    ax.set_xlabel("col")
    ax.set_ylabel("row")
    ax.set_title("(a) GCP image points")
    ax = axs[0, 1]
    ax.plot(ex["t_s"], ex["loc_before_m"], "r-", label="measured attitude")
    ax.plot(ex["t_s"], ex["loc_after_m"], "b-", label="refined attitude")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("localization error (m)")
    ax.set_title("(b) localization error, eq. (42)")
    ax.legend()
    for ax, name, label in (
        (axs[1, 0], "roll", "(c) roll error"),
        (axs[1, 1], "pitch", "(d) pitch error"),
    ):
        ax.plot(ex["t_s"], ex[f"{name}_before_urad"], "r-", label="measured")
        ax.plot(ex["t_s"], ex[f"{name}_after_urad"], "b-", label="refined")
        used = ex["used"]
        # pointwise sample errors: sample - true attitude
        ax.plot(
            ex["sample_t_s"][used], ex[f"{name}_sample_urad"][used], "bo", label="pointwise samples"
        )
        if (~used).any():
            ax.plot(
                ex["sample_t_s"][~used], ex[f"{name}_sample_urad"][~used], "rx", label="rejected"
            )
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("µrad")
        ax.set_title(label)
        ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    data = buf.getvalue()
    if path is not None:
        write_atomic(path, data)
    return data
