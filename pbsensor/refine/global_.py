"""Global refinement: minimise energy (21) over the attitude correction coefficients.

``E(Phi) = 1/n sum_i d(X_i, L_Phi(x_i, .))^2`` — the squared distance from each GCP's
ground point to its back-projected ray — is minimised with scipy's ``least_squares``
(``trf``; optional robust loss), started from the pointwise (Algorithm 3) solution.  The
unknowns are the roll and pitch corrections, and with ``refine_yaw`` also the yaw
correction, each a polynomial in normalised time ``tau = t / T`` with µrad coefficients
(the scaling of :mod:`pbsensor.refine.qp`).  The orbit is known (IPOL §3.1), so the
satellite positions and orbital frames at the GCP times are computed once.

Residuals: in the camera frame the ray of column ``col`` is ``lambda (0, s, 1)``
(``s = w (col - y0) / f``); with ``Xc = M^T (X - S)`` the two components of the
perpendicular from ``X`` to the ray are ``Xc_x`` and
``(Xc_y - s Xc_z) / sqrt(1 + s^2)`` (metres), whose squared sum is ``d(X, ray)^2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..geodesy.rotations import roll_pitch_yaw_matrix
from .qp import vandermonde

__all__ = ["ray_distance_residuals", "global_refine", "GlobalFit"]

_DELTA = 1e-7  # rad, central-difference step of the per-GCP angle derivatives


def ray_distance_residuals(
    S: np.ndarray,
    P: np.ndarray,
    X: np.ndarray,
    tan_look: ArrayLike,
    roll: ArrayLike,
    pitch: ArrayLike,
    yaw: ArrayLike,
) -> np.ndarray:
    """Perpendicular components (m) from ground points to their rays, shape ``(2, n)``.

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> t = np.array([0.5]); lon, lat = m.localize(t / m.instrument.dwell_time_s, 100.0, 0.0)
    >>> S, P = m.orbit.state(t, m.earth)
    >>> X = m.earth.to_cartesian(lon, lat, 0.0).T
    >>> r = ray_distance_residuals(S, P, X, m.instrument.tan_look(100.0), *m.attitude.angles(t))
    >>> bool(np.abs(r).max() < 1e-4)
    True
    """
    R = roll_pitch_yaw_matrix(roll, pitch, yaw)
    M = P @ R
    Xc = np.einsum("...ji,...j->...i", M, X - S)
    s = np.asarray(tan_look, dtype=float)
    if s.ndim and s.shape == np.shape(X):  # camera-frame unit directions (a product)
        e1, e2 = _perpendicular_basis(s)
        return np.stack([(Xc * e1).sum(axis=-1), (Xc * e2).sum(axis=-1)])
    r1 = Xc[..., 0]
    r2 = (Xc[..., 1] - s * Xc[..., 2]) / np.sqrt(1.0 + s * s)
    return np.stack([r1, r2])


def _perpendicular_basis(u: np.ndarray) -> tuple:
    """Two unit vectors perpendicular to unit directions ``u`` (``(..., 3)``): the
    camera X axis made orthogonal to ``u``, and ``u`` cross it (for ``u`` along
    ``(0, s, 1)`` these are the IPOL residual axes ``(1, 0, 0)`` and
    ``(0, 1, -s) / sqrt(1 + s^2)``)."""
    e1 = np.zeros_like(u)
    e1[..., 0] = 1.0
    e1 = e1 - u * u[..., :1]
    e1 /= np.linalg.norm(e1, axis=-1)[..., None]
    return e1, np.cross(u, e1)


@dataclass(frozen=True)
class GlobalFit:
    """Result of :func:`global_refine` (coefficients in µrad, powers of ``tau``)."""

    roll_urad: np.ndarray
    pitch_urad: np.ndarray
    yaw_urad: np.ndarray
    covariance_urad2: np.ndarray  #: of the concatenated (roll, pitch, yaw) coefficients
    residuals_m: np.ndarray  #: (2, n) at the solution
    energy_m2: float  #: E of eq. (21) at the solution
    success: bool
    message: str
    nfev: int


def global_refine(
    S: np.ndarray,
    P: np.ndarray,
    X: np.ndarray,
    tan_look: ArrayLike,
    tau: ArrayLike,
    base_angles: Sequence[ArrayLike],
    roll0_urad: ArrayLike,
    pitch0_urad: ArrayLike,
    *,
    yaw_degree: Optional[int] = None,
    loss: str = "linear",
    f_scale: float = 1.0,
    prior_eta_urad: Optional[float] = None,
    prior_scale_m: float = 1.0,
    callback: Optional[Callable[[], object]] = None,
) -> GlobalFit:
    """Minimise energy (21) over polynomial roll/pitch (and optionally yaw) corrections.

    Parameters
    ----------
    S, P, X : ndarray
        Satellite positions ``(n, 3)``, orbital frames ``(n, 3, 3)`` at the GCP times
        and ground points ``(n, 3)`` (Earth-fixed, m).
    tan_look : ndarray, shape (n,) or (n, 3)
        ``w (col - y0) / f``, or (a product model) the unit camera-frame directions of
        the GCP pixels, ``P`` then being the body -> Earth-fixed matrices.
    tau : ndarray, shape (n,)
        Normalised GCP times ``t / T``.
    base_angles : tuple of 3 ndarray
        The measured roll, pitch, yaw at the GCP times (rad).
    roll0_urad, pitch0_urad : ndarray
        Starting correction coefficients (their length sets the degree).
    yaw_degree : int, optional
        Also fit a yaw correction of this degree (``None``: keep the yaw).
    loss : str
        ``least_squares`` loss (``"linear"``, ``"soft_l1"``, ``"huber"``, ``"cauchy"``...).
    f_scale : float
        Residual scale of a robust loss (m).
    prior_eta_urad : float, optional
        Soft version of the ball ``B(Phi, eta)`` of eq. (22): each correction
        polynomial's values at ``d + 1`` equispaced nodes, divided by
        ``prior_eta_urad`` and multiplied by ``prior_scale_m``, are added as residuals
        (a Gaussian prior of standard deviation ``eta`` on the attitude error).  It keeps
        unobservable combinations (typically the yaw with GCPs on a line) near zero.
    prior_scale_m : float
        Metres one ``eta`` of correction costs (the GCP accuracy on the ground).
    callback : callable, optional
        Called with no argument at every residual evaluation (progress/cancel hook).

    Returns
    -------
    GlobalFit
        ``covariance_urad2`` is ``s^2 (J'J)^-1`` at the solution (``s^2`` from the
        residuals when ``2 n`` exceeds the unknowns; with the prior rows in ``J``, so
        that it is the posterior covariance of a Gaussian prior of sigma ``eta``).

    Examples
    --------
    Four noiseless GCPs of a scene whose true roll and pitch are off by constants:

    >>> import pbsensor
    >>> sc = pbsensor.load_scene("demo"); m = sc.model
    >>> rows = np.array([3000.0, 12000, 21000, 32000])
    >>> cols = np.array([2000.0, 9000, 20000, 27000])
    >>> truth = m.replace(attitude=m.attitude.corrected(roll=[20e-6], pitch=[-10e-6]))
    >>> lon, lat = truth.localize(rows, cols, 0.0)
    >>> t = rows * m.instrument.dwell_time_s
    >>> S, P = m.orbit.state(t, m.earth)
    >>> X = m.earth.to_cartesian(lon, lat, 0.0).T
    >>> fit = global_refine(S, P, X, m.instrument.tan_look(cols), t / sc.duration_s,
    ...                     m.attitude.angles(t), np.zeros(1), np.zeros(1))
    >>> np.round(fit.roll_urad, 4).tolist(), np.round(fit.pitch_urad, 4).tolist()
    ([20.0], [-10.0])
    >>> bool(fit.energy_m2 < 1e-8)
    True
    """
    # scipy: loaded on first use, so that `import pbsensor` stays light
    from scipy.optimize import least_squares

    tau = np.asarray(tau, dtype=float)
    n = tau.size
    dr = len(roll0_urad) - 1
    dp = len(pitch0_urad) - 1
    dy = -1 if yaw_degree is None else int(yaw_degree)
    Vr = vandermonde(tau, dr) * 1e-6
    Vp = vandermonde(tau, dp) * 1e-6
    Vy = vandermonde(tau, dy) * 1e-6 if dy >= 0 else np.zeros((n, 0))
    nr, npi = dr + 1, dp + 1
    r0, p0, y0 = (np.asarray(a, dtype=float) for a in base_angles)

    def angles(x):
        roll = r0 + Vr @ x[:nr]
        pitch = p0 + Vp @ x[nr : nr + npi]
        yaw = y0 + (Vy @ x[nr + npi :] if dy >= 0 else 0.0)
        return roll, pitch, yaw

    nx = nr + npi + dy + 1
    if prior_eta_urad is not None:
        blocks = [
            vandermonde(np.linspace(0, 1, k) if k > 1 else np.zeros(1), k - 1)
            for k in (nr, npi, dy + 1)
            if k > 0
        ]
        Jp = np.zeros((sum(b.shape[0] for b in blocks), nx))
        i = 0
        for b in blocks:
            Jp[i : i + b.shape[0], i : i + b.shape[1]] = b
            i += b.shape[0]
        Jp *= prior_scale_m / prior_eta_urad
    else:
        Jp = np.zeros((0, nx))

    def fun(x):
        if callback is not None:
            callback()
        return np.concatenate(
            [ray_distance_residuals(S, P, X, tan_look, *angles(x)).ravel(), Jp @ x]
        )

    def jac(x):
        a = list(angles(x))
        cols = []
        for k, V in enumerate((Vr, Vp, Vy)):
            if V.shape[1] == 0:
                continue
            hi = list(a)
            lo = list(a)
            hi[k] = a[k] + _DELTA
            lo[k] = a[k] - _DELTA
            dres = (
                ray_distance_residuals(S, P, X, tan_look, *hi)
                - ray_distance_residuals(S, P, X, tan_look, *lo)
            ) / (2 * _DELTA)
            cols.append((dres[:, :, None] * V[None]).reshape(2 * n, V.shape[1]))
        return np.concatenate([np.concatenate(cols, axis=1), Jp])

    x0 = np.concatenate(
        [np.asarray(roll0_urad, float), np.asarray(pitch0_urad, float), np.zeros(dy + 1)]
    )
    res = least_squares(
        fun,
        x0,
        jac=jac,
        method="trf",
        loss=loss,
        f_scale=f_scale,
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )
    r = res.fun[: 2 * n].reshape(2, n)
    J = res.jac
    dof = 2 * n - x0.size
    if dof > 0:
        s2 = float((r * r).sum()) / dof
        cov = s2 * np.linalg.pinv(J.T @ J)
    elif Jp.shape[0]:
        cov = prior_scale_m**2 * np.linalg.pinv(J.T @ J)
    else:
        cov = np.full((x0.size, x0.size), np.nan)
    x = res.x
    return GlobalFit(
        x[:nr],
        x[nr : nr + npi],
        x[nr + npi :],
        cov,
        r,
        float((r * r).sum(axis=0).mean()),
        bool(res.success),
        str(res.message),
        int(res.nfev),
    )
