"""Real-orbit platforms: sampled state vectors, Modified UCL Kepler, 2nd-order polynomial.

A *platform* gives, for times ``t`` (seconds from row 0), the satellite position ``S``
in the Earth-fixed frame and the local orbital frame ``P`` (columns = orbital X, Y, Z
axes in Earth-fixed coordinates): ``state(t, earth) -> (S, P)``.  The platforms here
also give the velocity: ``position_velocity(t, earth) -> (S, V)`` (Earth-fixed, m, m/s).

Local orbital frame from S and V (:func:`orbital_frame`), selectable per platform:

* ``"nadir"`` (nadir-exact): ``Z = -S/|S|``, ``Y = Z x V / |Z x V|``, ``X = Y x Z``
  (IPOL paper; Rodrigues & Machado eq. 3).  As printed, eq. 3 divides by ``|S| |V|``
  instead of ``|S x V|`` (unit vectors only when V is perpendicular to S), and its first
  column is ``S x (S x V) / (|S||V|)``: minus X, and a length (a factor ``1/|S|`` is
  missing), so the printed matrix is left-handed.  We use ``X = Y x Z`` (tested).
* ``"velocity"`` (velocity-exact): ``X = V/|V|``, ``Y = V x S / |V x S|``, ``Z = X x Y``
  (Popescu's matrix D, normalized).
* ``"geodetic"``: ``Z`` = minus the ellipsoid normal through S (the JPSS orbital frame
  Popescu describes), ``Y = Z x V / |Z x V|``, ``X = Y x Z``.

The two first frames differ by a rotation about Y by the flight-path angle
``asin(S.V / (|S||V|))``.  ``inertial_velocity=True`` uses the inertial velocity
``V + Omega x S`` (in Earth-fixed coordinates) for the frame, as the IPOL circular orbit
does; the default uses the Earth-fixed V, as Rodrigues & Machado's eq. (3).

Modified UCL Kepler model (Rodrigues & Machado eq. 12, physics corrected, design.md
errata): in the Earth-fixed frame the acceleration is
``a = -GM r/|r|^3 + Omega^2 (x, y, 0) + 2 Omega (v_y, -v_x, 0)`` and the model is
uniformly accelerated, ``r(t) = r0 + v0 tau + a tau^2 / 2``, ``v(t) = v0 + a tau``
(``tau = t - t0``).  As printed, the Omega^2 and Coriolis terms lack the 1/2, the Y
Coriolis term has the wrong sign and the velocity's gravity term is halved
(:func:`ucl_kepler_as_printed` evaluates the printed version for comparison).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from .errors import InputError

__all__ = ["orbital_frame", "FRAME_CONVENTIONS", "StateVectorEphemeris",
           "UCLKeplerPlatform", "PolynomialPlatform", "PolynomialFit", "EphemerisError",
           "ucl_kepler_acceleration", "ucl_kepler_as_printed"]

FRAME_CONVENTIONS = ("nadir", "velocity", "geodetic")


class EphemerisError(InputError, ValueError):
    """Invalid state vectors (non-monotonic times, too few samples, bad shapes ...)."""


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def orbital_frame(S, V, convention: str = "nadir", earth=None):
    """Local orbital frame P (columns X, Y, Z in Earth-fixed coordinates) from S and V.

    Parameters
    ----------
    S, V : array_like, shape (..., 3)
        Position and velocity (Earth-fixed).
    convention : {"nadir", "velocity", "geodetic"}
        Which axis is exact (see the module notes).  ``"geodetic"`` needs ``earth``.
    earth : Earth model, optional
        Its ``up(X)`` gives the ellipsoid normal for ``"geodetic"``.

    Returns
    -------
    P : ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> import numpy as np
    >>> P = orbital_frame([7e6, 0, 0], [0, 7.5e3, 10.0], "nadir")
    >>> [abs(round(float(v), 12)) for v in P[:, 2]]
    [1.0, 0.0, 0.0]
    """
    S = np.asarray(S, dtype=float)
    V = np.asarray(V, dtype=float)
    if convention == "nadir":
        z = -_unit(S)
        y = _unit(np.cross(z, V))
        x = np.cross(y, z)
    elif convention == "velocity":
        x = _unit(V)
        y = _unit(np.cross(V, S))
        z = np.cross(x, y)
    elif convention == "geodetic":
        if earth is None:
            raise ValueError("orbital_frame: the 'geodetic' convention needs an Earth model")
        flat = S.reshape(-1, 3)
        z = -np.asarray(earth.up(flat.T)).T.reshape(S.shape)
        y = _unit(np.cross(z, V))
        x = np.cross(y, z)
    else:
        raise ValueError(f"unknown frame convention {convention!r}; expected one of "
                         f"{', '.join(FRAME_CONVENTIONS)}")
    return np.stack([x, y, z], axis=-1)


class _FramedPlatform:
    """Mixin: ``state`` from ``position_velocity`` and the frame options."""

    def _check_frame(self):
        if self.frame not in FRAME_CONVENTIONS:
            raise ValueError(f"{type(self).__name__}.frame must be one of "
                             f"{', '.join(FRAME_CONVENTIONS)}, got {self.frame!r}")
        object.__setattr__(self, "inertial_velocity", bool(self.inertial_velocity))

    def state(self, t, earth):
        """Position S (``t.shape + (3,)``) and local orbital frame P (``t.shape+(3,3)``)."""
        S, V = self.position_velocity(t, earth)
        if self.inertial_velocity:
            w = earth.rotation_rate
            V = V + np.stack([-w * S[..., 1], w * S[..., 0], np.zeros_like(S[..., 0])], -1)
        return S, orbital_frame(S, V, self.frame, earth)

    def _frame_dict(self):
        return {"frame": self.frame, "inertial_velocity": self.inertial_velocity}


def _vec3(v, name):
    arr = np.asarray(v, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise EphemerisError(f"{name} must be three finite numbers, got "
                             f"{np.asarray(v).tolist()!r}")
    return tuple(float(x) for x in arr)


# ---------------------------------------------------------------------- ephemeris
def _check_kinematics(t, p, v, mu=3.986004418e14, omega=7.292115e-5):
    """Refuse velocities that do not belong to the positions (wrong units, another
    frame, zeros): between consecutive samples the displacement must match the
    velocities, ``p2 - p1 = (v1 + v2) dt / 2 - (a2 - a1) dt^2 / 12 + O(dt^5)`` with the
    Earth-fixed two-body acceleration (gravity, centrifugal, Coriolis).  The tolerance
    (50 m + 0.5 % of the displacement) passes metre-level noise and real perturbations
    (J2, drag) and catches velocities off by more than a few per cent."""
    def acc(r, u):
        g = -mu * r / np.linalg.norm(r, axis=1)[:, None] ** 3
        g[:, 0] += omega ** 2 * r[:, 0] + 2 * omega * u[:, 1]
        g[:, 1] += omega ** 2 * r[:, 1] - 2 * omega * u[:, 0]
        return g
    dt = np.diff(t)[:, None]
    a = acc(p, v)
    pred = 0.5 * (v[1:] + v[:-1]) * dt - (a[1:] - a[:-1]) * dt ** 2 / 12.0
    disp = p[1:] - p[:-1]
    err = np.linalg.norm(disp - pred, axis=1)
    tol = 50.0 + 5e-3 * np.linalg.norm(disp, axis=1)
    if np.any(err > tol):
        k = int(np.argmax(err > tol))
        raise EphemerisError(
            f"velocities do not match the positions between samples {k + 1} and {k + 2}: "
            f"the satellite moved {np.linalg.norm(disp[k]):.1f} m but the velocities give "
            f"{np.linalg.norm(pred[k]):.1f} m (mismatch {err[k]:.1f} m); velocities must be "
            "m/s in the same Earth-fixed frame as the positions", field="velocities",
            record=k + 2)


@dataclass(frozen=True)
class StateVectorEphemeris(_FramedPlatform):
    """Sampled state vectors, interpolated by Hermite (default) or Lagrange polynomials.

    Parameters
    ----------
    times : sequence of float, shape (n,)
        Sample times, strictly increasing, seconds on the scene's time axis (row 0 at 0).
    positions, velocities : array_like, shape (n, 3)
        Earth-fixed positions (m) and velocities (m/s).
    method : {"hermite", "lagrange"}
        ``"hermite"`` interpolates positions and velocities together (the interpolant's
        derivative is the velocity); ``"lagrange"`` interpolates each separately.
    n_points : int, optional
        Samples per local interpolation window (default 4 for Hermite: degree 7;
        8 for Lagrange: degree 7).
    extrapolate : bool
        Times outside ``[times[0], times[-1]]`` give NaN positions and frames (the flag)
        unless this is True.
    frame : {"nadir", "velocity", "geodetic"}
    inertial_velocity : bool

    Raises
    ------
    EphemerisError
        Non-monotonic or non-finite times, too few samples, bad shapes, positions that
        are not in metres.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5.0)
    >>> w = 1.0e-3; r = 7.0e6
    >>> pos = np.stack([r * np.cos(w * t), r * np.sin(w * t), 0 * t], -1)
    >>> vel = np.stack([-r * w * np.sin(w * t), r * w * np.cos(w * t), 0 * t], -1)
    >>> eph = StateVectorEphemeris(t, pos, vel)
    >>> S, V = eph.position_velocity(2.5, None)
    >>> abs(float(np.hypot(S[0], S[1])) - r) < 1e-6
    True
    >>> bool(np.isnan(eph.position_velocity(5.5, None)[0][0]))
    True
    """

    times: Tuple[float, ...]
    positions: Tuple[Tuple[float, float, float], ...]
    velocities: Tuple[Tuple[float, float, float], ...]
    method: str = "hermite"
    n_points: Optional[int] = None
    extrapolate: bool = False
    frame: str = "nadir"
    inertial_velocity: bool = False
    _arrays: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        try:
            t = np.asarray(self.times, dtype=float)
            p = np.asarray(self.positions, dtype=float)
            v = np.asarray(self.velocities, dtype=float)
        except (TypeError, ValueError) as exc:
            raise EphemerisError(f"state vectors must be numbers: {exc}", field="times") \
                from None
        if t.ndim != 1:
            raise EphemerisError("times must be a 1-D sequence", field="times")
        n = t.size
        for name, arr in (("positions", p), ("velocities", v)):
            if arr.shape != (n, 3):
                raise EphemerisError(f"{name} must have shape ({n}, 3) (one x, y, z per "
                                     f"time), got {arr.shape}", field=name)
        for name, arr in (("times", t), ("positions", p), ("velocities", v)):
            bad = ~np.all(np.isfinite(arr.reshape(n, -1)), axis=1)
            if bad.any():
                raise EphemerisError(f"non-finite value in sample {int(np.argmax(bad)) + 1}",
                                     field=name, record=int(np.argmax(bad)) + 1)
        if self.method not in ("hermite", "lagrange"):
            raise EphemerisError(f"method must be 'hermite' or 'lagrange', got "
                                 f"{self.method!r}", field="interpolation")
        npts = self.n_points
        if npts is None:
            npts = min(max(n, 2), 4 if self.method == "hermite" else 8)
        if int(npts) != npts or npts < 2:
            raise EphemerisError(f"n_points must be an integer >= 2, got {npts!r}",
                                 field="n_points")
        npts = int(npts)
        need = max(2, npts)
        if n < need:
            raise EphemerisError(f"too few state vectors: {n} given, {self.method} "
                                 f"interpolation on {npts} points needs at least {need}",
                                 field="times")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise EphemerisError(f"times must be strictly increasing: sample {k + 2} "
                                 f"(t = {float(t[k + 1]):g} s) does not follow sample {k + 1} "
                                 f"(t = {float(t[k]):g} s)", field="times", record=k + 2)
        rad = np.linalg.norm(p, axis=1)
        if np.any(rad < 1.0e6):
            k = int(np.argmax(rad < 1.0e6))
            raise EphemerisError(f"sample {k + 1} is {rad[k]:.6g} m from the Earth's centre: "
                                 "positions must be Earth-fixed metres", field="positions",
                                 record=k + 1)
        _check_kinematics(t, p, v)
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "positions", tuple(tuple(float(x) for x in r) for r in p))
        object.__setattr__(self, "velocities", tuple(tuple(float(x) for x in r) for r in v))
        object.__setattr__(self, "n_points", npts)
        object.__setattr__(self, "extrapolate", bool(self.extrapolate))
        self._check_frame()
        object.__setattr__(self, "_arrays", (t, p, v))

    @property
    def time_range_s(self) -> Tuple[float, float]:
        """First and last sample time (s): the span evaluated without extrapolation."""
        return self.times[0], self.times[-1]

    @property
    def breakpoints_s(self):
        """Times where the interpolant switches windows (the sample times): S and V are
        smooth between them only, so the model's row table puts cell edges there."""
        return self.times

    @property
    def valid_time_range_s(self):
        """Where :meth:`state` gives data: the sample span, or None when extrapolating
        (the model flags rows outside it as ``Status.OUT_OF_RANGE``)."""
        return None if self.extrapolate else self.time_range_s

    def covers(self, t_start: float, t_end: float) -> bool:
        """True if ``[t_start, t_end]`` lies within the samples."""
        return self.times[0] <= t_start and t_end <= self.times[-1]

    def position_velocity(self, t, earth=None):
        """Interpolated S and V (each ``t.shape + (3,)``); NaN outside the samples unless
        ``extrapolate``."""
        t = np.asarray(t, dtype=float)
        shape = t.shape
        tf = t.ravel()
        T, Pp, Vv = self._arrays
        n, w = T.size, self.n_points
        i = np.searchsorted(T, tf, side="right") - 1
        i = np.clip(i, 0, n - 2)
        k0 = np.clip(i - (w // 2 - 1), 0, n - w)
        idx = k0[:, None] + np.arange(w)[None, :]  # (m, w)
        tc = T[idx]
        # local time origin and scale for conditioning
        t_mid = tc.mean(axis=1, keepdims=True)
        scale = (tc[:, -1:] - tc[:, :1]) / 2.0
        x = (tf[:, None] - t_mid) / scale  # (m, 1)
        xn = (tc - t_mid) / scale  # (m, w)
        L = np.ones_like(xn)
        dL = np.zeros_like(xn)
        for j in range(w):
            for k in range(w):
                if k == j:
                    continue
                den = xn[:, j] - xn[:, k]
                fac = (x[:, 0] - xn[:, k]) / den
                # derivative of a product, accumulated term by term
                dL[:, j] = dL[:, j] * fac + L[:, j] / den
                L[:, j] = L[:, j] * fac
        p = Pp[idx]  # (m, w, 3)
        v = Vv[idx] * scale[:, :, None]  # derivative w.r.t. the scaled time
        if self.method == "lagrange":
            S = np.einsum("mj,mjk->mk", L, p)
            V = np.einsum("mj,mjk->mk", L, Vv[idx])
        else:
            c = np.zeros_like(xn)  # L_j'(x_j)
            for j in range(w):
                for k in range(w):
                    if k != j:
                        c[:, j] += 1.0 / (xn[:, j] - xn[:, k])
            dx = x - xn
            L2 = L * L
            a = (1.0 - 2.0 * dx * c) * L2
            b = dx * L2
            da = -2.0 * c * L2 + (1.0 - 2.0 * dx * c) * 2.0 * L * dL
            db = L2 + dx * 2.0 * L * dL
            S = np.einsum("mj,mjk->mk", a, p) + np.einsum("mj,mjk->mk", b, v)
            V = (np.einsum("mj,mjk->mk", da, p) + np.einsum("mj,mjk->mk", db, v)) / scale
        if not self.extrapolate:
            out = (tf < T[0]) | (tf > T[-1]) | ~np.isfinite(tf)
            if out.any():
                S[out] = np.nan
                V[out] = np.nan
        return S.reshape(shape + (3,)), V.reshape(shape + (3,))

    def sample_before(self, t: float) -> int:
        """Index of the last sample at or before ``t`` (the first one if none)."""
        return max(0, int(np.searchsorted(self._arrays[0], t, side="right")) - 1)

    def to_dict(self) -> dict:
        d = {"model": "state_vectors", "times_s": list(self.times),
             "positions_m": [list(r) for r in self.positions],
             "velocities_m_s": [list(r) for r in self.velocities],
             "interpolation": self.method, "n_points": self.n_points,
             "extrapolate": self.extrapolate}
        d.update(self._frame_dict())
        return d


# ---------------------------------------------------------------------- UCL Kepler
def ucl_kepler_acceleration(x0, v0, mu, omega):
    """Earth-fixed two-body acceleration with centrifugal and Coriolis terms (m/s^2).

    ``a = -GM r/|r|^3 + Omega^2 (x, y, 0) + 2 Omega (v_y, -v_x, 0)``.

    Examples
    --------
    >>> a = ucl_kepler_acceleration([7e6, 0, 0], [0, 0, 7.5e3], 3.986004418e14, 0.0)
    >>> round(float(a[0]), 4)
    -8.1347
    """
    x0 = np.asarray(x0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    r = np.linalg.norm(x0, axis=-1, keepdims=True)
    a = -mu * x0 / r ** 3
    a = a + np.stack([omega ** 2 * x0[..., 0] + 2 * omega * v0[..., 1],
                      omega ** 2 * x0[..., 1] - 2 * omega * v0[..., 0],
                      np.zeros_like(x0[..., 2])], axis=-1)
    return a


def ucl_kepler_as_printed(x0, v0, tau, mu, omega):
    """Rodrigues & Machado's eq. (12) exactly as printed (for comparison only).

    Returns S, V (each ``tau.shape + (3,)``).  Its errors against a numerically
    integrated orbit are metres over 4 s; use :class:`UCLKeplerPlatform`.
    """
    X0, Y0, Z0 = (float(c) for c in x0)
    VX, VY, VZ = (float(c) for c in v0)
    tau = np.asarray(tau, dtype=float)[..., None]
    r = math.sqrt(X0 * X0 + Y0 * Y0 + Z0 * Z0)
    g = mu / (2.0 * r ** 3)
    acc = np.array([-g * X0 + omega ** 2 * X0 + 2 * omega * VY,
                    -g * Y0 + omega ** 2 * Y0 + 2 * omega * VX,
                    -g * Z0])
    S = np.array([X0, Y0, Z0]) + np.array([VX, VY, VZ]) * tau + acc * tau ** 2
    V = np.array([VX, VY, VZ]) + acc * tau
    return S, V


@dataclass(frozen=True)
class UCLKeplerPlatform(_FramedPlatform):
    """Modified UCL Kepler platform (Rodrigues & Machado eq. 12, physics corrected).

    Parameters
    ----------
    x0 : (X0, Y0, Z0)
        Earth-fixed position (m) at time ``t0``.
    v0 : (V0X, V0Y, V0Z)
        Earth-fixed velocity (m/s) at ``t0``.
    t0 : float
        Epoch of the state vector on the scene's time axis (s; row 0 at 0).  001's
        state vector is 0.369 s before the first line: ``t0 = -0.369``.
    frame, inertial_velocity
        Local orbital frame options (module notes).
    sigma : dict, optional
        A-priori standard deviations for the bundle adjustment
        (``{"X0_m": 3000, "V0X_m_s": 1000, ...}``, see :mod:`pbsensor.bundle`).

    Notes
    -----
    GM and Omega come from the Earth model passed to :meth:`state` (``earth.mu``,
    ``earth.rotation_rate``).  The position error against the true two-body orbit
    grows as ``|jerk| tau^3 / 6``: about 0.09 m after 4 s in low Earth orbit.

    Examples
    --------
    >>> from pbsensor.wgs84 import WGS84Earth
    >>> k = UCLKeplerPlatform((4658116.208, -5095195.554, -1885419.044),
    ...                       (-2523.933, 316.761, -7115.968), t0=-0.369)
    >>> S, P = k.state(0.0, WGS84Earth())
    >>> round(float(S[2]))
    -1888045
    """

    x0: Tuple[float, float, float]
    v0: Tuple[float, float, float]
    t0: float = 0.0
    frame: str = "nadir"
    inertial_velocity: bool = False
    sigma: Optional[dict] = None

    def __post_init__(self):
        object.__setattr__(self, "x0", _vec3(self.x0, "UCLKeplerPlatform.x0"))
        object.__setattr__(self, "v0", _vec3(self.v0, "UCLKeplerPlatform.v0"))
        if not math.isfinite(self.t0):
            raise EphemerisError("UCLKeplerPlatform.t0 must be finite")
        object.__setattr__(self, "t0", float(self.t0))
        if np.linalg.norm(self.x0) < 1.0e6:
            raise EphemerisError("UCLKeplerPlatform.x0 must be an Earth-fixed position in "
                                 "metres (|x0| < 1000 km given)")
        if self.sigma is not None:
            object.__setattr__(self, "sigma", dict(self.sigma))
        self._check_frame()

    @classmethod
    def from_ephemeris(cls, eph: StateVectorEphemeris, t: float = 0.0, **options):
        """The platform from the last sample of ``eph`` at or before ``t`` (001 §3.1:
        "the previous instant closest to the first line").

        Examples
        --------
        >>> from pathlib import Path
        >>> import pbsensor
        >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
        >>> eph = pbsensor.load_scene(ex / "scene_state_vectors.json").model.orbit
        >>> UCLKeplerPlatform.from_ephemeris(eph, 0.0).t0
        -0.369
        """
        k = eph.sample_before(t)
        opts = {"frame": eph.frame, "inertial_velocity": eph.inertial_velocity}
        opts.update(options)
        return cls(eph.positions[k], eph.velocities[k], eph.times[k], **opts)

    def acceleration(self, earth):
        return ucl_kepler_acceleration(self.x0, self.v0, earth.mu, earth.rotation_rate)

    def position_velocity(self, t, earth):
        t = np.asarray(t, dtype=float)
        tau = (t - self.t0)[..., None]
        a = self.acceleration(earth)
        x0 = np.asarray(self.x0)
        v0 = np.asarray(self.v0)
        S = x0 + v0 * tau + 0.5 * a * tau * tau
        V = v0 + a * tau
        return S, V

    def to_dict(self) -> dict:
        d = {"model": "ucl_kepler", "position_m": list(self.x0),
             "velocity_m_s": list(self.v0), "t0_s": self.t0}
        d.update(self._frame_dict())
        if self.sigma is not None:
            d["sigma"] = dict(self.sigma)
        return d


# ---------------------------------------------------------------------- polynomial
def _coef_rows(c, name):
    arr = np.asarray(c, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != 3 or arr.shape[1] < 1 or not np.all(np.isfinite(arr)):
        raise EphemerisError(f"PolynomialPlatform.{name} must be 3 rows (x, y, z) of finite "
                             "coefficients in increasing powers of t")
    return tuple(tuple(float(x) for x in row) for row in arr)


@dataclass(frozen=True)
class PolynomialPlatform(_FramedPlatform):
    """Polynomial platform (Rodrigues & Machado eq. 10): S and V as polynomials of time.

    Parameters
    ----------
    position : 3 x (k+1) coefficients
        ``[[X0, a1, b1], [Y0, a2, b2], [Z0, a3, b3]]`` (m, m/s, m/s^2), increasing powers
        of ``tau = t - t_ref``.
    velocity : 3 x (k+1) coefficients
        ``[[V0X, a4, b4], [V0Y, a5, b5], [V0Z, a6, b6]]``.  Eq. (10) models the velocity
        with its own polynomials (used for the orbital frame); they are not forced to be
        the derivative of the position polynomials.
    t_ref : float
        Time origin of the polynomials on the scene's time axis (default 0, row 0).
    frame, inertial_velocity, sigma
        As for :class:`UCLKeplerPlatform`.

    Examples
    --------
    >>> p = PolynomialPlatform([[7e6, 0, -4.0], [0, 7.5e3, 0], [0, 0, 0]],
    ...                        [[0, -8.0, 0], [7.5e3, 0, 0], [0, 0, 0]])
    >>> S, V = p.position_velocity(2.0, None)
    >>> float(S[0]), float(V[0])
    (6999984.0, -16.0)
    """

    position: Tuple[Tuple[float, ...], ...]
    velocity: Tuple[Tuple[float, ...], ...]
    t_ref: float = 0.0
    frame: str = "nadir"
    inertial_velocity: bool = False
    sigma: Optional[dict] = None

    def __post_init__(self):
        object.__setattr__(self, "position", _coef_rows(self.position, "position"))
        object.__setattr__(self, "velocity", _coef_rows(self.velocity, "velocity"))
        if not math.isfinite(self.t_ref):
            raise EphemerisError("PolynomialPlatform.t_ref must be finite")
        object.__setattr__(self, "t_ref", float(self.t_ref))
        if self.sigma is not None:
            object.__setattr__(self, "sigma", dict(self.sigma))
        self._check_frame()

    @staticmethod
    def _eval(coeffs, tau):
        out = []
        for row in coeffs:
            acc = np.full(np.shape(tau), row[-1], dtype=float)
            for a in row[-2::-1]:
                acc = acc * tau + a
            out.append(acc)
        return np.stack(out, axis=-1)

    def position_velocity(self, t, earth=None):
        tau = np.asarray(t, dtype=float) - self.t_ref
        return self._eval(self.position, tau), self._eval(self.velocity, tau)

    @classmethod
    def fit(cls, times, positions, velocities, *, t_ref: float = 0.0, degree: int = 2,
            **options) -> "PolynomialFit":
        """Least-squares fit of eq. (10) to state vectors (001 §3.1, Tables 4–6).

        Parameters
        ----------
        times : array_like, shape (n,)
            Sample times (s, scene time axis), strictly increasing.
        positions, velocities : array_like, shape (n, 3)
        t_ref : float
            Time origin of the polynomials (the first image line: 0).
        degree : int
            Polynomial degree (2 in eq. 10).

        Returns
        -------
        PolynomialFit
            The platform (its ``sigma`` holds the fitted standard deviations of the
            second-order position coefficients, which 001 uses as weighted constraints,
            Table 6), the coefficient standard deviations and the residuals.

        Raises
        ------
        EphemerisError
            Fewer than ``degree + 2`` samples, non-monotonic times, bad shapes.

        Examples
        --------
        >>> from pathlib import Path
        >>> import pbsensor
        >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
        >>> eph = pbsensor.load_scene(ex / "scene_state_vectors.json").model.orbit
        >>> f = PolynomialPlatform.fit(eph.times, eph.positions, eph.velocities)
        >>> bool(f.position_rms_m < 5.0)   # 12 noisy samples over 11 s
        True
        """
        eph = StateVectorEphemeris(times, positions, velocities, n_points=2)  # validates
        t, p, v = eph._arrays
        if int(degree) != degree or degree < 1:
            raise EphemerisError(f"degree must be a positive integer, got {degree!r}")
        degree = int(degree)
        if t.size < degree + 2:
            raise EphemerisError(f"too few state vectors: {t.size} given, a degree-{degree} "
                                 f"fit with residual statistics needs at least {degree + 2}",
                                 field="times")
        tau = t - t_ref
        A = np.vander(tau, degree + 1, increasing=True)
        AtA_inv = np.linalg.inv(A.T @ A)
        out = {}
        for name, obs in (("position", p), ("velocity", v)):
            coef, *_ = np.linalg.lstsq(A, obs, rcond=None)  # (deg+1, 3)
            res = obs - A @ coef
            s02 = (res ** 2).sum(axis=0) / (t.size - degree - 1)
            sig = np.sqrt(np.outer(np.diag(AtA_inv), s02))  # (deg+1, 3)
            out[name] = (coef.T, res, sig.T)
        sigma = None
        if degree >= 2:
            sp = out["position"][2]
            sigma = {f"b{k + 1}_m_s2": float(sp[k, 2]) for k in range(3)}
        opts = dict(options)
        if sigma is not None and "sigma" not in opts:
            opts["sigma"] = sigma
        plat = cls(out["position"][0], out["velocity"][0], t_ref, **opts)
        return PolynomialFit(plat, out["position"][1], out["velocity"][1],
                             out["position"][2], out["velocity"][2])

    def to_dict(self) -> dict:
        d = {"model": "polynomial", "position_m": [list(r) for r in self.position],
             "velocity_m_s": [list(r) for r in self.velocity], "t_ref_s": self.t_ref}
        d.update(self._frame_dict())
        if self.sigma is not None:
            d["sigma"] = dict(self.sigma)
        return d


@dataclass(frozen=True)
class PolynomialFit:
    """Result of :meth:`PolynomialPlatform.fit`.

    Attributes
    ----------
    platform : PolynomialPlatform
    position_residuals_m, velocity_residuals_m_s : ndarray, shape (n, 3)
        Observed minus fitted.
    position_sigma, velocity_sigma : ndarray, shape (3, degree + 1)
        Standard deviations of the coefficients (rows x, y, z).
    """

    platform: PolynomialPlatform
    position_residuals_m: np.ndarray
    velocity_residuals_m_s: np.ndarray
    position_sigma: np.ndarray
    velocity_sigma: np.ndarray

    @property
    def position_rms_m(self) -> float:
        return float(np.sqrt(np.mean(self.position_residuals_m ** 2)))

    @property
    def velocity_rms_m_s(self) -> float:
        return float(np.sqrt(np.mean(self.velocity_residuals_m_s ** 2)))


# ---------------------------------------------------------------------- scene loaders
def _frame_opts(d, ctx):
    out = {}
    if "frame" in d:
        if d["frame"] not in FRAME_CONVENTIONS:
            ctx.fail("orbit.frame", f"expected one of {', '.join(FRAME_CONVENTIONS)}, got "
                     f"{d['frame']!r}")
        out["frame"] = d["frame"]
    if "inertial_velocity" in d:
        if not isinstance(d["inertial_velocity"], bool):
            ctx.fail("orbit.inertial_velocity", "expected true or false")
        out["inertial_velocity"] = d["inertial_velocity"]
    return out


def _vector(d, key, ctx, n=3):
    field_ = f"orbit.{key}"
    if key not in d:
        ctx.fail(field_, f"missing; expected a list of {n} numbers")
    v = d[key]
    if (not isinstance(v, list) or len(v) != n or
            not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in v)):
        ctx.fail(field_, f"expected a list of {n} finite numbers, got {str(v)[:60]}")
    return [float(x) for x in v]


def _rows(d, key, ctx, n=None):
    field_ = f"orbit.{key}"
    if key not in d:
        ctx.fail(field_, "missing; expected a list of [x, y, z] rows")
    v = d[key]
    if not isinstance(v, list) or (n is not None and len(v) != n):
        ctx.fail(field_, f"expected a list of {n if n is not None else 'n'} rows")
    out = []
    for k, row in enumerate(v):
        if (not isinstance(row, list) or not row or
                not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                        and math.isfinite(x) for x in row)):
            ctx.fail(f"{field_}[{k}]", f"expected a list of finite numbers, got {str(row)[:60]}")
        out.append([float(x) for x in row])
    return out


def _sigma(d, ctx):
    if "sigma" not in d:
        return {}
    from .bundle import validate_sigma
    return {"sigma": validate_sigma(d["sigma"], lambda m: ctx.fail("orbit.sigma", m))}


def ephemeris_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "state_vectors", ...}``."""
    ctx.check_keys(d, ("model", "times_s", "positions_m", "velocities_m_s", "interpolation",
                       "n_points", "extrapolate", "frame", "inertial_velocity"), "orbit")
    times = d.get("times_s")
    if (not isinstance(times, list) or
            not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in times)):
        ctx.fail("orbit.times_s", "expected a list of sample times (s from row 0)")
    pos = _rows(d, "positions_m", ctx, len(times))
    vel = _rows(d, "velocities_m_s", ctx, len(times))
    kw = _frame_opts(d, ctx)
    if "interpolation" in d:
        kw["method"] = d["interpolation"]
    if "n_points" in d:
        kw["n_points"] = ctx.number(d, "n_points", "orbit", positive=True)
    if "extrapolate" in d:
        if not isinstance(d["extrapolate"], bool):
            ctx.fail("orbit.extrapolate", "expected true or false")
        kw["extrapolate"] = d["extrapolate"]
    names = {"times": "times_s", "positions": "positions_m", "velocities": "velocities_m_s",
             "interpolation": "interpolation", "n_points": "n_points"}
    try:
        return StateVectorEphemeris(times, pos, vel, **kw)
    except EphemerisError as exc:
        ctx.fail(f"orbit.{names.get(exc.field, exc.field or 'times_s')}", exc.message)


def kepler_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "ucl_kepler", ...}``."""
    ctx.check_keys(d, ("model", "position_m", "velocity_m_s", "t0_s", "frame",
                       "inertial_velocity", "sigma"), "orbit")
    x0 = _vector(d, "position_m", ctx)
    v0 = _vector(d, "velocity_m_s", ctx)
    t0 = ctx.number(d, "t0_s", "orbit", default=0.0)
    kw = _frame_opts(d, ctx)
    kw.update(_sigma(d, ctx))
    try:
        return UCLKeplerPlatform(x0, v0, t0, **kw)
    except EphemerisError as exc:
        ctx.fail("orbit.position_m", exc.message)


def polynomial_from_dict(d, ctx, earth=None):
    """Scene loader for ``{"model": "polynomial", ...}``."""
    ctx.check_keys(d, ("model", "position_m", "velocity_m_s", "t_ref_s", "frame",
                       "inertial_velocity", "sigma"), "orbit")
    pos = _rows(d, "position_m", ctx, 3)
    vel = _rows(d, "velocity_m_s", ctx, 3)
    for key, rows in (("position_m", pos), ("velocity_m_s", vel)):
        if len({len(r) for r in rows}) != 1:
            ctx.fail(f"orbit.{key}", "the x, y and z rows must have the same number of "
                     "coefficients")
    t_ref = ctx.number(d, "t_ref_s", "orbit", default=0.0)
    kw = _frame_opts(d, ctx)
    kw.update(_sigma(d, ctx))
    return PolynomialPlatform(pos, vel, t_ref, **kw)


def replace_platform(platform, **changes):
    """``dataclasses.replace`` for platforms (keeps the frame options)."""
    return dataclasses.replace(platform, **changes)
