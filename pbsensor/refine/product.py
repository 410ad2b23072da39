"""The refinement's geometry on a vendor product model (a roll/pitch/yaw **correction**).

A product model (:class:`~pbsensor.sensor.product_model.ProductModel`) has the
vendor's own attitude ``B(t)`` (body -> Earth-fixed: interpolated quaternions, or
yaw/pitch/roll in the orbital frame) and a per-column line of sight in the body frame.
Its refinement estimates a correction ``R(phi, psi, omega) = Rx(phi) Ry(psi) Rz(omega)``
composed in the body frame, ``M(t) = B(t) R(t)`` (``ProductModel.attitude_correction``,
a :class:`~pbsensor.attitude.polynomial.PolynomialAttitude`), the way the IPOL model's
roll and pitch are refined in the orbital frame:

* the role of the orbital frame ``P(t)`` is played by ``B(t)``
  (``model.with_attitude_correction(None).attitude_matrix(t)``);
* the role of the camera direction ``(0, s, 1)`` by the body-frame direction of the
  pixel's ray, ``u0 = M(t)^T d`` with ``d`` the model's own ray (so that the ray
  corrections of the product, velocity aberration and refraction, are kept: a
  µrad change of the attitude changes them at second order only);
* Algorithm 2 is then the same closed form (Result 4) on ``u = Rz(omega) u0`` and
  ``v = B^T (X - S) / |X - S|``: ``Rx(phi) Ry(psi) u = v``; where the camera looks
  along ``-Z`` of its frame (SPOT 1–5) both vectors are negated, which leaves the
  rotation unchanged;
* energy (21) is the distance from each ground point to the ray whose body direction
  is ``R u0`` (:func:`pbsensor.refine.global_.ray_distance_residuals` with directions).

Times: the samples are placed on ``tau = (t - t0) / T`` in ``[0, 1]``, ``t0 = t(row 0)``
and ``T = t(n_rows) - t(0)`` (negative for a reverse scan, so that ``tau`` still runs
from row 0 to the last row); the fitted polynomials are converted to powers of ``t``
(seconds from the product's epoch), the time axis of ``attitude_correction``.
"""

from __future__ import annotations

from typing import Any, Tuple

import numpy as np

from ..attitude.polynomial import PolynomialAttitude
from ..errors import BundleError
from ..geodesy.rotations import roll_pitch_yaw_matrix, rot_z
from ..sensor.scene import is_ipol_model, model_n_cols
from .pointwise import roll_pitch_from_directions

__all__ = [
    "is_product_model",
    "require_ipol_model",
    "time_axis",
    "correction_of",
    "pixel_angle_rad",
    "edge_tan",
    "body_samples",
    "tau_poly_to_time",
]


def is_product_model(model: Any) -> bool:
    """True for a product model (no IPOL instrument: a vendor line of sight)."""
    return not is_ipol_model(model)


def require_ipol_model(model: Any, what: str) -> None:
    """Raise :class:`BundleError` naming ``what`` when ``model`` is a product model."""
    if is_product_model(model):
        raise BundleError(
            f"{what} needs the IPOL model (an orbit, roll/pitch/yaw polynomials and a "
            "focal length); a product model has the vendor's own attitude and line of "
            "sight, which it cannot adjust: refine its attitude with refine_attitude "
            "(pointwise or global) instead",
            field="scene",
        )


def time_axis(model: Any) -> Tuple[float, float]:
    """``(t0, T)``: the time of row 0 and the signed duration to row ``n_rows``."""
    t = np.asarray(model.time_s(np.array([0.0, float(model.n_rows)])), dtype=float)
    return float(t[0]), float(t[1] - t[0])


def correction_of(model: Any) -> PolynomialAttitude:
    """The model's attitude correction (zero when it has none)."""
    c = getattr(model, "attitude_correction", None)
    return c if c is not None else PolynomialAttitude()


def _mid_rays(model: Any, cols: np.ndarray) -> np.ndarray:
    row = 0.5 * (model.n_rows - 1)
    _, d = model.ray(np.full(cols.shape, row), cols)
    return np.asarray(d, dtype=float).reshape(-1, 3)


def pixel_angle_rad(model: Any) -> float:
    """Angle between the rays of two neighbouring pixels at the image centre (rad): the
    product's ``w / f``."""
    c = 0.5 * (model_n_cols(model) - 1)
    d = _mid_rays(model, np.array([c - 0.5, c + 0.5]))
    return float(np.linalg.norm(np.cross(d[0], d[1])))


def edge_tan(model: Any) -> float:
    """The largest tangent of the angle between the ray of an image edge column and the
    centre column's (the product's largest ``|s|``)."""
    n = model_n_cols(model)
    d = _mid_rays(model, np.array([0.5 * (n - 1), 0.0, n - 1.0]))
    cos = d[1:] @ d[0]
    sin = np.linalg.norm(np.cross(d[1:], d[0]), axis=1)
    return float(np.max(sin / cos))


def body_samples(model: Any, row: np.ndarray, col: np.ndarray, X: np.ndarray, h: Any = 0.0) -> dict:
    """Algorithm 2 in the body frame at GCPs (``X`` ``(n, 3)``, Earth-fixed, at heights
    ``h``: the ray corrections of the product depend weakly on the ground height).

    Returns a dict: ``t`` (s), ``S`` ray origins and ``B`` body -> Earth-fixed matrices
    at the GCP times, ``u0`` the body-frame directions of the GCP pixels before the
    correction, ``roll_m, pitch_m, yaw_m`` the current correction, ``roll_pw,
    pitch_pw, pstat`` the pointwise roll/pitch of Result 4 (rad) and their status.
    """
    t = np.asarray(model.time_s(row), dtype=float)
    S, d = model.ray(row, col, h=h)
    S = np.asarray(S, dtype=float).reshape(-1, 3)
    d = np.asarray(d, dtype=float).reshape(-1, 3)
    B = np.asarray(model.with_attitude_correction(None).attitude_matrix(t), dtype=float)
    roll_m, pitch_m, yaw_m = correction_of(model).angles(t)
    M = B @ roll_pitch_yaw_matrix(roll_m, pitch_m, yaw_m)
    u0 = np.einsum("nji,nj->ni", M, d)
    u0 /= np.linalg.norm(u0, axis=1)[:, None]
    u = np.einsum("nij,nj->ni", rot_z(yaw_m), u0)
    v = np.einsum("nji,nj->ni", B, X - S)
    v /= np.linalg.norm(v, axis=1)[:, None]
    flip = u[:, 2] < 0  # a camera looking along -Z of its frame (SPOT 1-5)
    u[flip] *= -1.0
    v[flip] *= -1.0
    roll_pw, pitch_pw, pstat = roll_pitch_from_directions(u, v)
    return dict(
        t=t,
        S=S,
        B=B,
        u0=u0,
        roll_m=roll_m,
        pitch_m=pitch_m,
        yaw_m=yaw_m,
        roll_pw=roll_pw,
        pitch_pw=pitch_pw,
        pstat=pstat,
    )


def tau_poly_to_time(q_urad: Any, t0: float, T: float) -> tuple:
    """µrad coefficients of a polynomial in ``tau = (t - t0) / T`` -> rad coefficients
    in powers of ``t`` (exact binomial expansion).

    Examples
    --------
    >>> c = tau_poly_to_time([1.0, 2.0], 10.0, 4.0)  # 1 + 2 (t - 10) / 4  (µrad)
    >>> [round(x * 1e6, 12) for x in c]
    [-4.0, 0.5]
    """
    q = np.asarray(q_urad, dtype=float) * 1e-6
    out = np.zeros(q.size)
    # p(t) = sum_k q_k ((t - t0) / T)^k, expanded with Horner's scheme in t
    for qk in q[::-1]:
        out = np.concatenate([[0.0], out[:-1]]) / T - out * (t0 / T)
        out[0] += qk
    return tuple(float(v) for v in out)
