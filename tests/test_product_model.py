"""ProductModel and its components against independent facts (closed forms, scipy)."""

from __future__ import annotations

import numpy as np
import pytest

import pbsensor
from pbsensor.attitude.orbital_ypr import OrbitalYawPitchRoll, spot_orbital_frame, ypr_matrix
from pbsensor.attitude.polynomial import PolynomialAttitude
from pbsensor.attitude.quaternion import (
    PolynomialQuaternionAttitude,
    QuaternionAttitude,
    lagrange_weights,
    quaternion_attitude_from_dict,
    quaternion_to_matrix,
)
from pbsensor.enums import Status
from pbsensor.geodesy.rotations import roll_pitch_yaw_matrix
from pbsensor.platforms.ephemeris import StateVectorEphemeris
from pbsensor.sensor.corrections import LIGHT_SPEED_M_S, RayCorrections, saastamoinen_k
from pbsensor.sensor.line_of_sight import (
    DetectorArrayCamera,
    PolynomialLookAngles,
    TabulatedLookAngles,
    line_of_sight_from_dict,
)
from pbsensor.sensor.line_timing import (
    AffineLineTiming,
    PiecewiseLineTiming,
    line_timing_from_dict,
)
from pbsensor.sensor.product_model import ProductModel, _Table, product_model_from_dict

Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


# ---------------------------------------------------------------------- quaternions
def test_quaternion_matrix_matches_scipy():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ours = quaternion_to_matrix(q)  # (w, x, y, z)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy: (x, y, z, w)
    assert np.abs(ours - ref).max() < 1e-14


def test_quaternion_attitude_sign_flips_and_interpolation():
    # a steady rotation about an oblique axis, samples with random sign flips
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    t = np.arange(20.0) * 0.5
    ang = 0.3 + 0.02 * t
    q = np.column_stack([np.cos(ang / 2), np.sin(ang / 2)[:, None] * axis])
    flips = np.where(np.random.default_rng(2).random(20) < 0.5, -1.0, 1.0)
    att = QuaternionAttitude(t, q * flips[:, None])
    tt = np.linspace(0.0, t[-1], 77)
    ref = Rotation.from_rotvec((0.3 + 0.02 * tt)[:, None] * axis).as_matrix()
    assert np.abs(att.matrix(tt) - ref).max() < 1e-12
    assert np.isnan(att.matrix(t[-1] + 0.1)).all()
    again = quaternion_attitude_from_dict(att.to_dict())
    assert np.abs(again.matrix(tt) - att.matrix(tt)).max() == 0.0


def test_lagrange_exact_on_polynomials_uneven_clamped():
    rng = np.random.default_rng(3)
    T = np.cumsum(rng.uniform(0.5, 2.0, 30))
    coef = rng.normal(size=8)
    f = np.polynomial.polynomial.polyval((T - T.mean()) / 10, coef)
    t = np.concatenate([[T[0], T[0] + 0.01, T[-1] - 0.01, T[-1]], rng.uniform(T[0], T[-1], 50)])
    idx, L = lagrange_weights(T, t, 8)
    got = (L * f[idx]).sum(axis=1)
    want = np.polynomial.polynomial.polyval((t - T.mean()) / 10, coef)
    assert np.abs(got - want).max() < 1e-9 * np.abs(want).max()
    assert idx.min() == 0 and idx.max() == T.size - 1  # windows clamped at both ends


def test_ephemeris_lagrange8_uneven_exact_on_polynomial_motion():
    rng = np.random.default_rng(4)
    T = np.cumsum(rng.uniform(0.5, 1.5, 16))
    T -= T[0]
    # a degree-7 motion in each axis around an orbit-like position (m, m/s)
    c = rng.normal(size=(3, 8)) * np.array([1e3, 7e3, 1.0, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10])
    c[:, 0] += [7.0e6, 0.0, 1.0e5]

    def pv(t):
        p = np.stack([np.polynomial.polynomial.polyval(t, ci) for ci in c], -1)
        dc = [np.polynomial.polynomial.polyder(ci) for ci in c]
        v = np.stack([np.polynomial.polynomial.polyval(t, d) for d in dc], -1)
        return p, v

    P, V = pv(T)
    eph = StateVectorEphemeris(T, P, V, method="lagrange")
    assert eph.n_points == 8
    t = rng.uniform(T[0], T[-1], 200)
    S, W = eph.position_velocity(t)
    Pt, Vt = pv(t)
    assert np.abs(S - Pt).max() < 1e-5
    assert np.abs(W - Vt).max() < 1e-7


def test_polynomial_quaternions():
    c = np.array(
        [
            [0.9, 0.01, 0.0, 0.0],
            [0.1, 0.0, 1e-3, 0.0],
            [0.2, -0.01, 0.0, 1e-4],
            [0.3, 0.0, 0.0, 0.0],
        ]
    )
    att = PolynomialQuaternionAttitude(100.0, 10.0, c)
    t = np.array([90.0, 100.0, 125.0])
    u = (t - 100.0) / 10.0
    q = np.stack([np.polynomial.polynomial.polyval(u, ck) for ck in c], -1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    assert np.abs(att.matrix(t) - ref).max() < 1e-14
    assert np.abs(quaternion_attitude_from_dict(att.to_dict()).matrix(t) - ref).max() < 1e-14


# ---------------------------------------------------------------------- orbital ypr
def test_ypr_matrix_is_a_rotation_and_small_angle_form():
    M = ypr_matrix(0.3, -0.2, 0.1)
    assert np.abs(M @ M.T - np.eye(3)).max() < 1e-15
    assert abs(np.linalg.det(M) - 1.0) < 1e-15
    assert np.abs(ypr_matrix(0.0, 0.0, 0.0) - np.eye(3)).max() == 0.0
    P = np.array([7.0e6, 0.0, 0.0])
    V = np.array([0.0, 7.5e3, 0.0])
    F = spot_orbital_frame(P, V)
    # Z2 radial, X2 = V x Z2 (= -z here), Y2 = Z2 x X2
    assert np.allclose(F[:, 2], [1, 0, 0]) and np.allclose(F[:, 0], [0, 0, -1])
    assert np.allclose(F[:, 1], np.cross(F[:, 2], F[:, 0]))


# ---------------------------------------------------------------------- timing
def test_line_timing_round_trips_and_reverse():
    aff = AffineLineTiming(2.0, -5e-5)
    r = np.linspace(-100.0, 3e4, 31)
    assert np.abs(aff.row_of_time(aff.time_s(r)) - r).max() < 1e-9
    pw = PiecewiseLineTiming([0.0, 1000.0, 5000.0], [0.0, 0.05, 0.25002])
    assert np.abs(pw.row_of_time(pw.time_s(r)) - r).max() < 1e-7
    assert pw.breakpoint_rows.tolist() == [1000.0]
    assert float(pw.time_s(-1000.0)) == pytest.approx(-0.05)  # end slope extended
    rev = PiecewiseLineTiming([0.0, 1000.0, 5000.0], [0.0, -0.05, -0.25002])
    assert rev.is_decreasing
    assert np.abs(rev.row_of_time(rev.time_s(r)) - r).max() < 1e-7
    for tl in (aff, pw, rev):
        assert np.array_equal(line_timing_from_dict(tl.to_dict()).time_s(r), tl.time_s(r))
    with pytest.raises(ValueError):
        PiecewiseLineTiming([0.0, 1.0, 2.0], [0.0, 1.0, 0.5])


# ---------------------------------------------------------------------- cameras
def test_cameras_invert_and_directions():
    poly = PolynomialLookAngles(1000, 0.0, [-0.02, 4e-5, 1e-10], [0.003, 1e-7], "dimap_v2")
    tab = TabulatedLookAngles(
        1000, [0.0, 500.0, 999.0], [0.001, 0.0012, 0.0011], [-0.02, 0.0, 0.0199], "spot"
    )
    det = DetectorArrayCamera(1000, 13246.0, -0.259, 140.7, 0.01, 0.008, (0.9, 0.1, -0.2, 0.3))
    cols = np.linspace(-10.0, 1010.0, 23)
    for cam in (poly, tab, det):
        a, b = cam.ratios(cols)
        assert np.abs(cam.col_of_across(b) - cols).max() < 1e-8
        assert np.array_equal(cam.along_ratio(cols), a)
        u = cam.directions(cols)
        assert np.abs((u * u).sum(axis=0) - 1).max() < 1e-15
        C = cam.chart
        assert np.abs(C.T @ C - np.eye(3)).max() < 1e-15
        again = line_of_sight_from_dict(cam.to_dict())
        assert np.abs(again.directions(cols) - u).max() == 0.0
    # the conventions, written out
    c = 123.0
    x = c - 0.0
    tx = -0.02 + 4e-5 * x + 1e-10 * x * x
    ty = 0.003 + 1e-7 * x
    want = np.array([ty, -tx, 1.0]) / np.linalg.norm([ty, -tx, 1.0])
    assert np.abs(poly.directions(c)[:, 0] - want).max() < 1e-15
    px, py = tab.angles(250.0)
    w = np.array([-np.tan(py), np.tan(px), -1.0])
    assert np.abs(tab.directions(250.0)[:, 0] - w / np.linalg.norm(w)).max() < 1e-15
    th = 0.01
    dcam = np.array([-0.259 + c * 0.008 * np.sin(th), 140.7 - c * 0.008 * np.cos(th), 13246.0])
    q = np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    dbody = Rotation.from_quat(q[[1, 2, 3, 0]]).apply(dcam)
    assert np.abs(det.directions(c)[:, 0] - dbody / np.linalg.norm(dbody)).max() < 1e-15


@pytest.mark.parametrize("spacing", ["even", "uneven"])
def test_tabulated_look_angles_against_np_interp(spacing):
    """Per-detector look angles, every detector listed (evenly spaced: segment by
    floor, SPOT 1-5) or not (binary search): np.interp inside the nodes, the end
    segments' lines outside, and the inverse of psi_across back to the column."""
    rng = np.random.default_rng(5)
    n = 300
    if spacing == "even":
        cols_k = np.arange(n, dtype=float)
    else:
        cols_k = np.concatenate([[0.0], np.sort(rng.uniform(1, n - 2, 40)), [n - 1.0]])
    pa = 0.01 + 1e-4 * np.sin(cols_k / 37.0)  # a curved detector line
    pc = -0.06 + 4e-4 * cols_k + 1e-9 * cols_k**2
    cam = TabulatedLookAngles(n, cols_k, pa, pc)
    assert (cam._arr[6] is not None) == (spacing == "even")
    x = np.concatenate([rng.uniform(0, n - 1, 5000), cols_k])
    ga, gc = cam.angles(x)
    assert np.abs(ga - np.interp(x, cols_k, pa)).max() < 1e-16
    assert np.abs(gc - np.interp(x, cols_k, pc)).max() < 1e-16
    out = np.array([-40.0, -0.5, n - 0.5, n + 30.0])  # the end segments, extended
    oa, oc = cam.angles(out)
    lo = pc[0] + (out[:2] - cols_k[0]) * (pc[1] - pc[0]) / (cols_k[1] - cols_k[0])
    hi = pc[-1] + (out[2:] - cols_k[-1]) * (pc[-1] - pc[-2]) / (cols_k[-1] - cols_k[-2])
    assert np.abs(oc - np.concatenate([lo, hi])).max() < 1e-16
    allx = np.concatenate([x, out])
    back = cam.col_of_across(np.tan(cam.angles(allx)[1]))
    assert np.abs(back - allx).max() < 1e-8
    assert abs(float(cam.col_of_across(np.tan(gc[7]))) - x[7]) < 1e-8  # a scalar
    # the ratios by the tangent addition from the detectors' (a series for tan of the
    # step): libm's tan of the angles to two ulps, far past the ends too (libm
    # there), NaN for NaN; along_ratio is ratios' own along ratio
    far = np.concatenate([allx, [-9000.0, n + 9000.0, np.nan]])
    ra, rc = cam.ratios(far)
    for got, ang in zip((ra, rc), cam.angles(far)):
        want = np.tan(ang)
        assert np.isnan(got[-1]) and np.isnan(want[-1])
        assert (np.abs(got - want)[:-1] <= 5e-16 * np.maximum(np.abs(want[:-1]), 0.02)).all()
    assert np.array_equal(cam.along_ratio(far), ra, equal_nan=True)
    # on the detectors themselves and half-way (the inverse's first guess lands on
    # either side of a detector: the points it puts in the wrong segment move back)
    nodes = np.concatenate([cols_k, 0.5 * (cols_k[1:] + cols_k[:-1])])
    assert np.abs(cam.col_of_across(np.tan(cam.angles(nodes)[1])) - nodes).max() < 1e-8


# ---------------------------------------------------------------------- corrections
def test_aberration_magnitude_is_v_over_c():
    c = RayCorrections(aberration=True)
    S = np.array([[7.0e6], [0.0], [0.0]])
    V = np.array([[0.0], [0.0], [7.5e3]])  # along z; the Earth-rotation term is along y
    d = np.array([[-1.0], [0.0], [0.0]])
    g = c.apply(S, V, np.array([600.0]), np.array([6.4e6]), np.array([1.0]), d, 0.0)
    g = g[:, 0] / np.linalg.norm(g[:, 0])
    ang = np.arctan2(np.hypot(g[1], g[2]), -g[0])
    rho_omega = 6.0e5 * 2 * np.pi / 86164.0905  # range 7e6 - 6.4e6 m
    assert ang == pytest.approx(np.hypot(7.5e3, rho_omega) / LIGHT_SPEED_M_S, rel=1e-9)
    assert g[2] < 0  # the geometric ray lies behind the apparent one
    # Earth-rotation term: with V = 0 the shift is omega_E * rho / c (rho = 7e6 - 6.4e6)
    g2 = c.apply(S, 0 * V, np.array([600.0]), np.array([6.4e6]), np.array([1.0]), d, 0.0)
    ang2 = np.arctan2(np.hypot(g2[1, 0], g2[2, 0]), -g2[0, 0])
    assert ang2 == pytest.approx(2 * np.pi / 86164.0905 * 6.0e5 / LIGHT_SPEED_M_S, rel=1e-9)


def test_refraction_turns_toward_nadir_by_k_tan_alpha():
    c = RayCorrections(refraction=True)
    S = np.array([[7.0e6], [0.0], [0.0]])
    alpha = 0.3
    d = np.array([[-np.cos(alpha)], [np.sin(alpha)], [0.0]])
    H = np.array([620.0])
    g = c.apply(S, np.zeros((3, 1)), H, np.array([6.38e6]), np.power(0.854, H - 11), d, 500.0)
    new_alpha = np.arctan2(g[1, 0], -g[0, 0])
    K = saastamoinen_k(620.0, 0.5)
    assert 1e-7 < K < 1e-4
    assert alpha - new_alpha == pytest.approx(K * np.tan(alpha), rel=1e-9)
    assert abs(np.linalg.norm(g[:, 0]) - 1) < 1e-15


def test_corrections_invert():
    c = RayCorrections(True, True)
    rng = np.random.default_rng(5)
    n = 50
    S = np.array([7.0e6, 1e5, 2e5])[:, None] + rng.normal(size=(3, n)) * 1e4
    V = np.array([0.0, 1e3, 7.4e3])[:, None] + rng.normal(size=(3, n))
    d = -S / np.linalg.norm(S, axis=0) + rng.normal(size=(3, n)) * 0.1
    d /= np.linalg.norm(d, axis=0)
    args = (
        S,
        V,
        np.full(n, 620.0),
        np.full(n, 6.37e6),
        np.full(n, 0.854**609),
    )
    g = c.apply(*args, d, 300.0)
    g /= np.linalg.norm(g, axis=0)
    back = c.invert(*args, g, 300.0)
    assert np.abs(back - d).max() < 1e-14


# ---------------------------------------------------------------------- a product model
def _synthetic(
    reverse=False, attitude_kind="quaternions", timing_kind="affine", n_rows=3000, uneven=False
):
    """A WorldView-like product on a Keplerian-ish arc (positions from a circular
    orbit, exact velocities), nadir-looking quaternions with a small drift."""
    r0, w = 7.1e6, 1.06e-3
    T = np.arange(-20.0, 20.0 + 1e-9, 0.5)
    if uneven:  # jittered sample times (SPOT 6/7 ephemerides are uneven)
        T = T + np.random.default_rng(9).uniform(-0.2, 0.2, T.size)
    inc = np.radians(98.0)

    def pos(t):
        u = w * t
        p = np.stack([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)], -1) * r0
        v = np.stack([-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)], -1) * r0 * w
        # Earth-fixed: remove the Earth's rotation
        om = 7.292115e-5
        c, s = np.cos(om * t), np.sin(om * t)
        pe = np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]], -1)
        ve = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], -1)
        ve += om * np.stack([pe[:, 1], -pe[:, 0], 0 * pe[:, 2]], -1)
        return pe, ve

    P, V = pos(T)
    eph = StateVectorEphemeris(T, P, V, method="lagrange")
    # body: z to nadir, x along-track
    z = -P / np.linalg.norm(P, axis=1, keepdims=True)
    y = np.cross(z, V)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    x = np.cross(y, z)
    R = np.stack([x, y, z], -1)
    tilt = Rotation.from_euler("xyz", np.stack([0.2 + 0.001 * T, 0.05 + 0 * T, 0.01 * T], -1))
    Rb = R @ tilt.as_matrix()
    q = Rotation.from_matrix(Rb).as_quat()[:, [3, 0, 1, 2]]
    if attitude_kind == "quaternions":
        att = QuaternionAttitude(T, q)
    else:
        raise ValueError(attitude_kind)
    period = 5e-4 * (-1 if reverse else 1)
    if timing_kind == "affine":
        timing = AffineLineTiming(0.0, period)
    else:
        timing = PiecewiseLineTiming([0.0, 1000.0, 2500.0], [0.0, 1000 * period, 2500.5 * period])
    cam = PolynomialLookAngles(2000, 0.0, [-0.01, 1e-5, 2e-11], [0.002, 1e-7, 1e-11])
    return ProductModel(cam, eph, att, timing, n_rows)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"reverse": True},
        {"timing_kind": "piecewise"},
        {"reverse": True, "timing_kind": "piecewise"},
        {"uneven": True},
    ],
)
@pytest.mark.parametrize("corr", [(False, False), (True, True)])
def test_product_model_localize_matches_exact_and_project_inverts(kw, corr):
    m = _synthetic(**kw).with_corrections(*corr)
    # cells never straddle a breakpoint; uneven ones give uneven cells (the LUT path)
    assert m.table.uniform == (not kw.get("uneven") and kw.get("timing_kind") != "piecewise")
    rng = np.random.default_rng(6)
    n = 4000
    row = rng.uniform(-50, m.n_rows + 50, n)
    col = rng.uniform(-20, m.n_cols + 20, n)
    h = rng.uniform(-200, 4000, n)
    lon, lat, st = m.localize(row, col, h, return_status=True)
    assert (st == 0).all()
    # exact evaluation (no table) gives the same ground point
    S, u = m.ray(row, col, exact=True, h=h)
    X = m.earth.to_cartesian(lon, lat, h)
    off = np.cross((X.T - S), u)
    assert np.abs(off).max() < 2e-6 * 1e3  # metres off the exact ray (table: 1e-6 m, 1e-12 rad)
    r2, c2, st2 = m.project(lon, lat, h, return_status=True)
    assert (st2 == 0).all()
    assert np.abs(r2 - row).max() < 1e-6
    assert np.abs(c2 - col).max() < 1e-6


def test_reverse_scan_mirrors():
    fwd = _synthetic()
    rev = _synthetic(reverse=True)
    rows = np.array([10.0, 500.0, 2900.0])
    a = fwd.localize(rows, 100.0, 0.0)
    b = rev.localize(-rows, 100.0, 0.0)  # time t = -row * period
    assert np.abs(np.array(a) - np.array(b)).max() < 1e-9


def test_attitude_correction_composes_in_body_frame():
    m = _synthetic()
    corr = PolynomialAttitude([1e-5, 2e-7], [-3e-6], [0.0])
    mc = m.with_attitude_correction(corr)
    t = m.time_s(np.array([100.0]))
    want = m.attitude.matrix(t) @ roll_pitch_yaw_matrix(*corr.angles(t))
    assert np.abs(mc.attitude_matrix(t) - want).max() < 1e-15
    lon, lat = mc.localize(100.0, 500.0, 0.0)
    assert np.hypot(*np.subtract(m.localize(100.0, 500.0, 0.0), (lon, lat))) > 1e-5
    r, c = mc.project(lon, lat, 0.0)
    assert abs(r - 100.0) < 1e-6 and abs(c - 500.0) < 1e-6
    again = product_model_from_dict(mc.to_dict())
    assert np.abs(np.array(again.localize(100.0, 500.0, 0.0)) - (lon, lat)).max() == 0.0


def test_status_out_of_range_missed_invalid():
    m = _synthetic()
    v0, v1 = m.valid_rows
    lon, lat, st = m.localize([v1 + 10.0, 100.0, np.nan], [0.0, 1e7, 0.0], 0.0, return_status=True)
    assert st.tolist() == [Status.OUT_OF_RANGE, Status.MISSED_EARTH, Status.INVALID_INPUT]
    assert np.isnan(lon).all()
    # a ground point whose row lies beyond the ephemeris
    far = m.localize(v1 - 5.0, 100.0, 0.0)
    assert np.isfinite(far).all()
    lon2, lat2 = m.localize(1500.0, 1000.0, 0.0)
    r, c, st = m.project([lon2, lon2 + 180.0], [lat2, -lat2], 0.0, return_status=True)
    assert st[0] == 0 and st[1] != 0 and np.isnan(r[1])
    # a ground point beyond the end of the ephemeris, along the track
    a = np.array(m.localize(v1 - 1005.0, 1000.0, 0.0))
    b = np.array(m.localize(v1 - 5.0, 1000.0, 0.0))
    beyond = b + (b - a) * 3.0
    r, c, st = m.project(beyond[0], beyond[1], 0.0, return_status=True)
    assert st == Status.OUT_OF_RANGE and np.isnan(r)


def test_spot_orbital_ypr_model_round_trip():
    base = _synthetic()
    eph = base.platform
    T = np.arange(-10.0, 10.0 + 1e-9, 0.125)
    yaw = 0.01 + 1e-4 * T
    pitch = -0.02 + 1e-5 * T
    roll = 0.15 + 2e-4 * T
    att = OrbitalYawPitchRoll(T, yaw, pitch, roll, eph)
    t = np.array([-3.3, 0.0, 7.77])
    P, V = eph.position_velocity(t)
    want = spot_orbital_frame(P, V) @ ypr_matrix(
        np.interp(t, T, yaw), np.interp(t, T, pitch), np.interp(t, T, roll)
    )
    assert np.abs(att.matrix(t) - want).max() < 1e-15
    cols = np.arange(0.0, 3000.0, 100.0)
    cam = TabulatedLookAngles(3000, cols, 0.001 + 1e-8 * cols, -0.05 + 3.3e-5 * cols, "spot")
    m = ProductModel(cam, eph, att, AffineLineTiming(-5.0, 7.5e-4), 8000)
    rng = np.random.default_rng(8)
    row = rng.uniform(0, 7999, 2000)
    col = rng.uniform(0, 2999, 2000)
    lon, lat, st = m.localize(row, col, 100.0, return_status=True)
    assert (st == 0).all()
    r2, c2, st2 = m.project(lon, lat, 100.0, return_status=True)
    assert (st2 == 0).all()
    assert np.abs(r2 - row).max() < 1e-6 and np.abs(c2 - col).max() < 1e-6
    # the table cells sit on the 8 Hz attitude samples (uneven in rows: not uniform)
    again = product_model_from_dict(m.to_dict())
    assert np.abs(np.array(again.localize(row, col, 100.0)) - (lon, lat)).max() < 1e-12


@pytest.mark.parametrize("kw", [{}, {"reverse": True, "timing_kind": "piecewise"}])
def test_correction_field_matches_exact_on_a_curved_detector_line(kw):
    # a curved detector line (along-ratio varies with the column): the field's project
    # iterates a(col) + da; everything agrees with the exact formulas to 1e-4 px
    m = _synthetic(**kw).with_corrections(True, True)
    assert not m.camera.along_is_constant
    field = m.correction_field
    assert field is not None and field.bound_rad <= 1e-5 * m.pixel_angle_rad
    exact = m.with_exact_corrections()
    rng = np.random.default_rng(8)
    n = 3000
    row = rng.uniform(-100, m.n_rows + 100, n)
    col = rng.uniform(-50, m.n_cols + 50, n)
    h = rng.uniform(-900, 9500, n)
    lon, lat, st = m.localize(row, col, h, return_status=True)
    lon_e, lat_e, st_e = exact.localize(row, col, h, return_status=True)
    assert np.array_equal(st, st_e) and (st == 0).all()
    r_e, c_e = exact.project(lon, lat, h)
    assert np.hypot(r_e - row, c_e - col).max() <= 1e-4
    r2, c2, st2 = m.project(lon_e, lat_e, h, return_status=True)
    assert (st2 == 0).all()
    assert np.hypot(r2 - row, c2 - col).max() <= 1e-4
    r3, c3 = m.project(lon, lat, h)
    assert np.hypot(r3 - row, c3 - col).max() <= 1e-6
    # without corrections the field does not exist and nothing changes
    plain = m.with_corrections(False, False)
    assert plain.correction_field is None


@pytest.mark.parametrize("which", ["synthetic", "reverse scan", "SPOT 5"])
def test_curved_line_fast_project_matches_the_general_path(which):
    """numpy's fast project on a curved detector line (along-ratio a(col); no
    corrections): a pass at the first guess's column, Newton steps to a at the column
    found until a's change is bounded below 0.1 tol_px, the rest to the general path;
    against the general path's fixed point (:meth:`_solve_cells`) on the same points,
    inside the image and around it, at several heights."""
    from _shared import SHARED

    from pbsensor.readers import read_dimap_v1
    from pbsensor.sensor.product_model import _Buffers

    if which == "SPOT 5":
        m = read_dimap_v1(SHARED / "data/real_metadata/dimap_v1/spot_example1.xml").model
    else:
        kw = {"reverse": True, "timing_kind": "piecewise"} if which == "reverse scan" else {}
        m = _synthetic(**kw).with_corrections(False, False)
    assert not m.camera.along_is_constant and m.correction_field is None
    rng = np.random.default_rng(3)
    n = 6000
    row = rng.uniform(-0.05 * m.n_rows, 1.05 * m.n_rows, n)
    col = rng.uniform(-0.2 * m.n_cols, 1.2 * m.n_cols, n)
    h = rng.uniform(-300.0, 4000.0, n)
    lon, lat, st = m.localize(row, col, h, return_status=True)
    ok = st == 0
    lon, lat, h, row, col = lon[ok], lat[ok], h[ok], row[ok], col[ok]
    m.project(lon[:4], lat[:4], h[:4])  # the tables
    k = lon.size
    ro, co, so = np.empty(k), np.empty(k), np.zeros(k, dtype=np.int8)
    rest = m._project_fast(lon, lat, h, ro, co, so, None, _Buffers(), 1e-6)
    left = np.zeros(k, dtype=bool)
    if rest is not None:
        left[rest[0]] = True
    assert left.sum() <= 0.05 * k  # the fast path takes nearly every point
    rg, cg, sg = np.empty(k), np.empty(k), np.zeros(k, dtype=np.int8)
    m._project_chunk(lon, lat, h, rg, cg, sg, 1e-6, 30)  # (no buffers: the general path)
    assert (sg == 0).all() and (so[~left] == 0).all()
    assert np.hypot(ro - rg, co - cg)[~left].max() <= 2e-7
    assert np.hypot(rg - row, cg - col).max() <= 1e-6
    r2, c2, s2 = m.project(lon, lat, h, return_status=True)  # the whole of it
    assert (s2 == 0).all() and np.hypot(r2 - row, c2 - col).max() <= 1e-6


def test_initial_projection_takes_cubics_on_a_long_strip():
    """The first guess's polynomials: quadratics where they hit the check points
    (WorldView), cubics where they miss by rows or (on a curved line) columns and the
    cubics halve that (the SPOT 5 strip near the pole: 18 rows and 5 columns off with
    quadratics); the guesses against the truth, and row_col_into against row_col."""
    from _shared import SHARED

    real = SHARED / "data" / "real_metadata"
    for path, degree, row_px, col_px in (
        ("worldview/wv_test1.xml", 2, 3.0, 8.0),
        ("dimap_v1/spot_example1.xml", 3, 1.5, 0.3),
    ):
        m = pbsensor.read_product(real / path).model
        p0 = m.initial_projection
        assert p0.degree == degree
        rng = np.random.default_rng(4)
        n = 5000
        r = rng.uniform(0, m.n_rows - 1, n)
        c = rng.uniform(0, m.n_cols - 1, n)
        h = rng.uniform(0.0, 3000.0, n)
        lon, lat = m.localize(r, c, h)
        wr, wc = p0.row_col(lon, lat, h)
        assert np.abs(wr - r).max() <= row_px and np.abs(wc - c).max() <= col_px
        ro, co = np.empty(n), np.empty(n)
        p0.row_col_into(lon, lat, h, ro, co, [np.empty(n) for _ in range(6)], full_col=True)
        assert np.abs(ro - wr).max() < 1e-8 and np.abs(co - wc).max() < 1e-8


def test_localize_on_a_dem_like_the_generic_intersection():
    """``ProductModel.localize(dem=)`` is the generic first intersection: the point's
    height is the DEM's there and projecting it gives the pixel back."""
    from _shared import SHARED

    from pbsensor.readers.worldview import read_worldview
    from pbsensor.sensor.terrain import DemGrid

    m = read_worldview(SHARED / "data/real_metadata/worldview/wv_test1.xml").model
    lon0, lat0 = m.localize(11000.0, 17000.0, 500.0)
    res = 1 / 3600
    x0, y1 = lon0 - 0.4, lat0 + 0.2
    X, Y = np.meshgrid(x0 + (np.arange(2880) + 0.5) * res, y1 - (np.arange(1440) + 0.5) * res)
    dem = DemGrid(400.0 + 300.0 * np.sin(X * 90.0) * np.cos(Y * 70.0), (x0, res, 0, y1, 0, -res))
    r = np.linspace(1000.0, 21000.0, 50)
    c = np.linspace(2000.0, 33000.0, 50)
    lon, lat, h, st = m.localize(r, c, dem=dem, return_status=True)
    assert not st.any()
    hd, inside = dem(lon, lat)
    assert inside.all() and np.abs(h - hd).max() < 1e-3
    rr, cc = m.project(lon, lat, h)
    assert max(np.abs(rr - r).max(), np.abs(cc - c).max()) < 1e-6


def test_threads_give_the_same_results_on_a_product():
    """``workers=`` spreads the chunks over threads; every result is bit-identical."""
    from _shared import SHARED

    from pbsensor.readers.worldview import read_worldview

    m = read_worldview(SHARED / "data/real_metadata/worldview/wv_test1.xml").model
    rng = np.random.default_rng(3)
    n = 70_000  # several chunks
    r = rng.uniform(0, m.n_rows - 1, n)
    c = rng.uniform(0, m.n_cols - 1, n)
    h = rng.uniform(0, 1000, n)
    one = m.localize(r, c, h, workers=1, return_status=True)
    two = m.localize(r, c, h, workers=2, return_status=True)
    for a, b in zip(one, two):
        assert np.array_equal(a, b, equal_nan=True)
    p1 = m.project(one[0], one[1], h, workers=1, return_status=True)
    p2 = m.project(one[0], one[1], h, workers=2, return_status=True)
    for a, b in zip(p1, p2):
        assert np.array_equal(a, b, equal_nan=True)
    assert np.abs(p1[0] - r).max() < 1e-6


@pytest.mark.parametrize(
    "path, corr",
    [
        ("worldview/wv_test1.xml", None),  # the default: aberration + refraction
        ("worldview/wv_test1.xml", (False, False)),
        ("dimap_v2/SPOT6.XML", (True, True)),  # polynomial look angles, uneven cells
        ("dimap_v2/SPOT6.XML", None),
        ("dimap_v1/spot_example1.xml", None),  # a curved detector line, breakpoints
    ],
)
def test_fast_chunk_paths_match_the_general_code(path, corr):
    """The scratch-buffer fast paths of localize and project (near-reference series,
    folded camera ratios, the field's passes on the first guess's cell) against the
    general code of the same model, chunk by chunk: the same statuses, 1e-13 degree
    and 1e-7 px (each plus twice the field's float32 rounding where the compiled
    kernels sum the field: in float32 too, in another order)."""
    from _shared import SHARED

    m = pbsensor.read_product(SHARED / "data/real_metadata" / path).model
    if corr is not None:
        m = m.with_corrections(*corr)
    rng = np.random.default_rng(2)
    n = 20_000
    r = rng.uniform(-30, m.n_rows + 30, n)
    c = rng.uniform(-30, m.n_cols + 30, n)
    h = rng.uniform(-200.0, 3000.0, n)
    lon, lat, st = m.localize(r, c, h, return_status=True)
    lon2, lat2, st2 = np.empty(n), np.empty(n), np.zeros(n, np.int8)
    m._localize_chunk(r, c, h, lon2, lat2, st2, None)  # no buffers: the general code
    assert np.array_equal(st, st2) and (st == 0).mean() > 0.99
    ok = st == 0
    tol = 1e-13  # deg
    if m.corrections.any and m._kernels() is not None:  # (the kernels' field, < 1000 km)
        tol += 2.0 * m.correction_field.rounding_rad * 1e6 / 111e3
    assert max(np.abs(lon - lon2)[ok].max(), np.abs(lat - lat2)[ok].max()) < tol
    row, col, sp = m.project(lon[ok], lat[ok], h[ok], return_status=True)
    k = int(ok.sum())
    row2, col2, sp2 = np.empty(k), np.empty(k), np.zeros(k, np.int8)
    m._project_chunk(lon[ok], lat[ok], h[ok], row2, col2, sp2, 1e-6, 30, None)
    assert np.array_equal(sp, sp2) and (sp == 0).all()
    tol_px = 1e-7
    if m.corrections.any and m._kernels() is not None:  # the kernels' field again
        tol_px += 2.0 * m.correction_field.rounding_rad / m.pixel_angle_rad
    assert max(np.abs(row - row2).max(), np.abs(col - col2).max()) < tol_px
    assert np.hypot(row - r[ok], col - c[ok]).max() < 1e-6


@pytest.mark.parametrize("path", ["dimap_v2/SPOT6.XML", "dimap_v1/spot_example1.xml"])
def test_near_locator_finds_the_cells_of_the_lut(monkeypatch, path):
    """The numpy path's near-uniform locator (a grid cell or its neighbour) against
    the lookup table's, on a non-uniform row table (SPOT 6: short cells at one end;
    SPOT 5: cells split at attitude samples): the same cells for rows on every edge,
    on the mean step's grid and an ulp either side, at the table's ends and at
    random; and localize / project on the numpy path with either locator give the
    same bits."""
    from _shared import SHARED

    m = pbsensor.read_product(SHARED / "data/real_metadata" / path).model
    t = m.table
    assert not t.uniform and t.near_step > 0.0
    grid = t.lo + t.near_step * np.arange(t.n_cells + 1)
    base = np.concatenate([t.edges, grid, np.random.default_rng(3).uniform(t.lo, t.hi, 50_000)])
    r = np.concatenate([base, np.nextafter(base, -np.inf), np.nextafter(base, np.inf)])
    r = r[(r >= t.lo) & (r <= t.hi)]  # (hi: the cell n_cells, past the last)
    ii = t.locate_near(r, np.empty(r.size, dtype=np.intp), np.empty(r.size))
    want, _ = t.locate(r)
    np.testing.assert_array_equal(ii, want)
    assert ii.min() == 0 and ii.max() == t.n_cells and (r[ii == t.n_cells] == t.hi).all()
    # a table whose edges stray either side of the grid, up to 0.9 of a step: the
    # neighbour below and the one above both taken
    k = np.arange(201.0)
    e = t.lo + 10.0 * k + 9.0 * np.sin(k * np.pi / 100.0)  # (0 at both ends)
    jt = _Table(m, e)
    assert jt.near_step == 10.0
    rj = np.concatenate([e, np.nextafter(e, -np.inf), np.nextafter(e, np.inf), t.lo + 10.0 * k])
    rj = np.concatenate([rj, np.random.default_rng(5).uniform(e[0], e[-1], 20_000)])
    rj = rj[(rj >= jt.lo) & (rj <= jt.hi)]
    got = jt.locate_near(rj, np.empty(rj.size, dtype=np.intp), np.empty(rj.size))
    j = np.floor((rj - jt.lo) / 10.0)
    assert (got > j).any() and (got < j).any()
    np.testing.assert_array_equal(got, jt.locate(rj)[0])
    # both numpy paths, point for point (the project fast path locates its first
    # guesses with it too, clipped to the valid cells)
    monkeypatch.setenv("PBSENSOR_JIT", "0")
    rng = np.random.default_rng(4)
    n = 70_000
    rr = rng.uniform(0, m.n_rows - 1, n)
    rr[:200] = np.clip(t.edges[1:201], 0, m.n_rows - 1)
    c = rng.uniform(0, m.n_cols - 1, n)
    h = rng.uniform(0.0, 1000.0, n)
    near = m.localize(rr, c, h, return_status=True)
    prj = m.project(near[0], near[1], h, return_status=True)
    lut = m.replace()  # a fresh cache: its own table
    monkeypatch.setattr(lut.table, "near_step", 0.0)
    for a, b in zip(near, lut.localize(rr, c, h, return_status=True)):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(prj, lut.project(near[0], near[1], h, return_status=True)):
        np.testing.assert_array_equal(a, b)
    assert (near[2] == 0).all() and np.abs(prj[0] - rr).max() < 1e-6


def test_newton_step_past_a_cell_stops_at_breakpoints():
    """project's last Newton step may end up to 1e-3 of a cell past its cell, on that
    cell's quadratic, except past an edge that is a breakpoint of the per-row quantities
    (attitude or ephemeris samples: a kink there), where the general path takes over."""
    from _shared import SHARED

    m = pbsensor.read_product(SHARED / "data/real_metadata/dimap_v2/SPOT6.XML").model
    tab = m.table
    assert tab.kink is not None and tab.kink.sum() >= 2
    k = int(np.flatnonzero(tab.kink)[1])  # an inner edge that is a breakpoint
    s = int(np.flatnonzero(~tab.kink[1:-1])[5]) + 1  # one that is not
    ii = np.array([k - 1, k, s - 1, s, s, s, s], dtype=np.intp)
    f = np.array([1.0005, -0.0005, 1.0005, -0.0005, 0.5, 1.002, np.nan])
    far = m._past_cell(f, ii)
    assert far.tolist() == [True, True, False, False, False, True, True]


def test_non_finite_inputs_are_invalid_on_every_path():
    """NaN or inf in any input of a chunk: INVALID_INPUT there, the other points as
    without them (the fast paths check the chunk's extremes)."""
    from _shared import SHARED

    m = pbsensor.read_product(SHARED / "data/real_metadata/worldview/wv_test1.xml").model
    for mm in (m, m.with_corrections(False, False)):
        r = np.array([100.0, 200.0, 300.0, 400.0, 500.0])
        c = np.array([1000.0, np.nan, 3000.0, 4000.0, 5000.0])
        h = np.array([0.0, 10.0, np.inf, 30.0, 40.0])
        rr = r.copy()
        rr[3] = np.nan
        lon, lat, st = mm.localize(rr, c, h, return_status=True)
        assert st.tolist() == [0, Status.INVALID_INPUT, Status.INVALID_INPUT] + [
            Status.INVALID_INPUT,
            0,
        ]
        ok = st == 0
        want = mm.localize(rr[ok], c[ok], h[ok])
        # (that chunk took the general code: the same values to ~1e-14 degree)
        assert np.abs(np.array(want) - np.array((lon[ok], lat[ok]))).max() < 1e-12
        lo = np.array([lon[0], np.nan, lon[4]])
        la = np.array([lat[0], lat[4], lat[4]])
        _, _, sp = mm.project(lo, la, np.array([0.0, 40.0, 40.0]), return_status=True)
        assert sp.tolist() == [0, Status.INVALID_INPUT, 0]


def test_huge_finite_inputs_get_a_status_and_return():
    """Finite values whose sum overflows (1e308) and first guesses that come out NaN:
    a status per point, no recursion and no endless index wrap (both happened), the
    good point of the chunk still exact."""
    from _shared import SHARED

    m = pbsensor.read_product(SHARED / "data/real_metadata/worldview/wv_test1.xml").model
    with np.errstate(all="ignore"):
        lon, lat, st = m.localize(
            [1e308, 5.0, np.nan], [1e308, 5.0, 0.0], [1e308, 0.0, 0.0], return_status=True
        )
        assert st[0] != 0 and st[1] == 0 and st[2] == Status.INVALID_INPUT
        row, col, sp = m.project(
            [1e308, lon[1], np.nan, 1e300],
            [1e308, lat[1], 0.0, lat[1]],
            [1e308, 0, 0, 0],
            return_status=True,
        )
    assert sp[0] != 0 and sp[1] == 0 and sp[2] == Status.INVALID_INPUT and sp[3] != 0
    assert np.hypot(row[1] - 5.0, col[1] - 5.0) < 1e-6
