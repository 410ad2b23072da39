"""The camera model: L and P, against closed forms, the paper's sensitivities and round trips."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pbsensor
from pbsensor import Status


def _grid(scene, n=41):
    r = np.linspace(0, scene.n_rows - 1, n)
    c = np.linspace(0, scene.n_cols - 1, n)
    return np.meshgrid(r, c, indexing="ij")


def test_round_trip_whole_image_all_heights(demo):
    R, C = _grid(demo)
    for h in (-500.0, 0.0, 2500.0, 9000.0):
        lon, lat = demo.model.localize(R, C, h)
        row, col = demo.model.project(lon, lat, h)
        err = np.hypot(row - R, col - C)
        assert err.max() <= 1e-4, (h, err.max())


def test_round_trip_random_points_and_heights(demo, rng):
    n = 200_000
    r = rng.uniform(-0.5, demo.n_rows - 0.5, n)
    c = rng.uniform(-0.5, demo.n_cols - 0.5, n)
    h = rng.uniform(-500, 9000, n)
    lon, lat = demo.model.localize(r, c, h)
    row, col, st_ = demo.model.project(lon, lat, h, return_status=True)
    assert (st_ == 0).all()
    assert np.abs(row - r).max() <= 1e-4 and np.abs(col - c).max() <= 1e-4


def test_localized_point_lies_on_the_ray_and_the_sphere(demo, rng):
    m = demo.model
    r = rng.uniform(0, demo.n_rows, 50)
    c = rng.uniform(0, demo.n_cols, 50)
    h = rng.uniform(-500, 9000, 50)
    lon, lat = m.localize(r, c, h)
    X = m.earth.to_cartesian(lon, lat, h).T
    S, u = m.ray(r, c, exact=True)
    # X - S is parallel to u, at positive distance, and |X| = R + h
    v = X - S
    cross = np.cross(v / np.linalg.norm(v, axis=1)[:, None], u)
    assert np.abs(cross).max() < 1e-11
    assert (np.einsum("ij,ij->i", v, u) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(X, axis=1), m.earth.radius_m + h, rtol=1e-14)


def test_ray_follows_result_3_exactly(demo, rng):
    """u = P(t) R(t) (0, w (y - y0), f) (eq. 9), S = -P (0, 0, R+a) (eq. 8)."""
    m = demo.model
    ins = m.instrument
    r = rng.uniform(0, demo.n_rows, 20)
    c = rng.uniform(0, demo.n_cols, 20)
    S, u = m.ray(r, c)
    Se, P, R = m.frames(r * ins.dwell_time_s)
    look = np.stack(
        [
            0 * c,
            ins.pixel_size_m * (c - ins.principal_point_col),
            np.full_like(c, ins.focal_length_m),
        ],
        axis=1,
    )
    ue = np.einsum("nij,nj->ni", P @ R, look)
    ue /= np.linalg.norm(ue, axis=1)[:, None]
    np.testing.assert_allclose(u, ue, atol=1e-13)
    np.testing.assert_allclose(S, -(m.earth.radius_m + m.orbit.altitude_m) * P[:, :, 2], atol=1e-6)
    np.testing.assert_allclose(
        np.linalg.norm(S, axis=1), m.earth.radius_m + m.orbit.altitude_m, rtol=1e-14
    )


def test_row_table_matches_exact_evaluation(demo, rng):
    m = demo.model
    r = rng.uniform(-1000, demo.n_rows + 1000, 5000)
    c = rng.uniform(0, demo.n_cols, 5000)
    S1, u1 = m.ray(r, c)
    S2, u2 = m.ray(r, c, exact=True)
    assert np.abs(S1 - S2).max() < 1e-6  # metres
    assert np.abs(u1 - u2).max() < 1e-12  # radians


def test_rows_far_outside_the_table_are_exact(demo):
    m = demo.model
    r = np.array([-2e5, -5e4, 1e5, 3e5])
    c = np.array([10.0, 20000.0, 5.0, 29000.0])
    lon, lat = m.localize(r, c, 100.0)
    S, u = m.ray(r, c, exact=True)
    X, _ = m.earth.intersect(S.T, u.T, np.full(4, 100.0))
    lo2, la2, _ = m.earth.to_geodetic(X)
    np.testing.assert_allclose(lon, lo2, atol=1e-10)
    np.testing.assert_allclose(lat, la2, atol=1e-10)
    row, col = m.project(lon, lat, 100.0)
    np.testing.assert_allclose(row, r, atol=1e-4)
    np.testing.assert_allclose(col, c, atol=1e-4)


def test_orthonormal_camera_frames(demo, rng):
    t = rng.uniform(0, demo.duration_s, 100)
    S, M = demo.model.camera_to_earth(t)
    np.testing.assert_allclose(
        M @ np.swapaxes(M, 1, 2), np.broadcast_to(np.eye(3), M.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(M), 1.0, atol=1e-14)


def _ground_shift(model, model2, row, col, h=0.0):
    lon1, lat1 = model.localize(row, col, h)
    lon2, lat2 = model2.localize(row, col, h)
    return model.earth.distance_m(lon1, lat1, lon2, lat2, h)


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_roll_pitch_sensitivity_at_nadir(nadir_model, axis):
    """§3.1 / §3.2.1: 1 µrad of roll or pitch at nadir moves the ground point by a·1e-6 m."""
    eps = 1e-6
    att = nadir_model.attitude.corrected(**{axis: [eps]})
    m2 = nadir_model.replace(attitude=att)
    d = _ground_shift(nadir_model, m2, 1000.0, nadir_model.instrument.principal_point_col)
    assert d == pytest.approx(nadir_model.orbit.altitude_m * eps, rel=1e-4)


def test_yaw_sensitivity_is_at_most_half_swath(nadir_model):
    """§3.2.1: a yaw error ε moves the ground point by at most (D/2) ε."""
    m = nadir_model
    eps = 1e-5
    m2 = m.replace(attitude=m.attitude.corrected(yaw=[eps]))
    cols = np.array([0.0, m.instrument.principal_point_col, m.instrument.n_cols - 1.0])
    d = _ground_shift(m, m2, 1000.0, cols)
    lon0, lat0 = m.localize(1000.0, 0.0)
    lon1, lat1 = m.localize(1000.0, m.instrument.n_cols - 1.0)
    D = m.earth.distance_m(lon0, lat0, lon1, lat1)
    assert d[1] < 1e-3 * d[0]  # the principal point does not move
    assert d.max() <= D / 2 * eps * 1.001
    assert d[0] == pytest.approx(D / 2 * eps, rel=1e-2)
    # relative importance D / (2a) < 2 % (Pléiades: ~1.5 %)
    assert D / (2 * m.orbit.altitude_m) < 0.02


def test_scalar_in_scalar_out_and_shapes(demo):
    m = demo.model
    lon, lat = m.localize(10.0, 20.0, 30.0)
    assert type(lon) is float and type(lat) is float
    row, col = m.project(lon, lat, 30.0)
    assert type(row) is float and type(col) is float
    lon2, lat2 = m.localize(np.zeros((2, 3)), np.arange(3.0), 0.0)
    assert lon2.shape == (2, 3)
    r, c, s = m.project(lon2, lat2, np.zeros((1, 3)), return_status=True)
    assert r.shape == (2, 3) and s.shape == (2, 3) and s.dtype == np.int8
    lon3, lat3, s3 = m.localize(1.0, 2.0, return_status=True)
    assert type(s3) is int and s3 == 0


def test_rays_that_miss_the_earth_are_flagged(demo):
    ins = demo.model.instrument
    # a camera rolled 80° looks above the horizon for part of the array
    att = pbsensor.PolynomialAttitude([np.radians(80.0)], [0.0], [0.0])
    m = demo.model.replace(attitude=att)
    lon, lat, st_ = m.localize(
        np.zeros(3),
        np.array([0.0, ins.principal_point_col, ins.n_cols - 1.0]),
        0.0,
        return_status=True,
    )
    assert (st_ == Status.MISSED_EARTH).all() and np.isnan(lon).all() and np.isnan(lat).all()
    with pytest.raises(pbsensor.ProjectionError):
        m.localize(0.0, 0.0, errcheck=True)
    # a sphere above the satellite: the intersection would be behind the camera
    _, _, st2 = demo.model.localize(0.0, 0.0, 1e6, return_status=True)
    assert st2 == Status.BEHIND_SENSOR


def test_invalid_and_unprojectable_points_are_flagged(demo):
    m = demo.model
    lon_c, lat_c = m.localize(demo.n_rows / 2, demo.n_cols / 2)
    row, col, st_ = m.project(
        [lon_c, lon_c + 180.0, np.nan], [lat_c, -lat_c, 0.0], 0.0, return_status=True
    )
    assert st_[0] == Status.OK
    assert st_[1] in (Status.OCCLUDED, Status.BEHIND_SENSOR)  # far side of the globe
    assert st_[2] == Status.INVALID_INPUT
    assert np.isnan(row[1:]).all() and np.isnan(col[1:]).all()
    # rows just past a cell edge of the row table: P0 (off by ~0.1 row) starts some of
    # them in the neighbouring cell, so one iteration is not enough there
    tab = m.table
    edges = tab.lo + tab.step * np.arange(1, tab.n_cells)
    rows_e = np.concatenate([edges + 0.01, edges - 0.01])
    lon_e, lat_e = m.localize(rows_e, 2000.0, 0.0)
    r1, _, st3 = m.project(lon_e, lat_e, 0.0, max_iter=1, return_status=True)
    assert (st3 == Status.NOT_CONVERGED).any() and np.isnan(r1[st3 != 0]).all()
    r_all, _, st4 = m.project(lon_e, lat_e, 0.0, return_status=True)
    assert not st4.any() and np.abs(r_all - rows_e).max() < 1e-6
    with pytest.raises(pbsensor.ProjectionError, match="hidden|behind"):
        m.project(lon_c + 180.0, -lat_c, 0.0, errcheck=True)


def test_guidance_points_and_scans_as_asked(demo):
    m = demo.model
    g = demo.guidance
    # initial pointing: optical axis direction (tan Ψy, -tan Ψx, 1) in the orbital frame
    S, P, R = m.frames(0.0)
    axis = R @ np.array([0.0, 0.0, 1.0])
    expect = np.array([np.tan(np.radians(g["pitch_deg"])), -np.tan(np.radians(g["roll_deg"])), 1])
    np.testing.assert_allclose(axis, expect / np.linalg.norm(expect), atol=1e-6)
    e = m.earth
    for row in (100.0, demo.n_rows / 2, demo.n_rows - 100.0):
        a = m.localize(row, m.instrument.principal_point_col)
        b = m.localize(row + 1, m.instrument.principal_point_col)
        Xa, Xb = e.to_cartesian(*a, 0.0), e.to_cartesian(*b, 0.0)
        E, N, _ = e.enu_basis(*a)
        d = Xb - Xa
        heading = np.degrees(np.arctan2(d @ E, d @ N)) % 360
        assert heading == pytest.approx(g["heading_deg"], abs=0.05)
        # square ground pixels: one row step ~ one pixel across
        c = m.localize(row, m.instrument.principal_point_col + 1)
        across = e.distance_m(*a, *c)
        assert np.linalg.norm(d) == pytest.approx(across, rel=0.01)


scene_params = st.fixed_dictionaries(
    {
        "preset": st.sampled_from(["pleiades", "worldview2", "cbers2b_hrc"]),
        "roll": st.floats(-30, 30),
        "pitch": st.floats(-30, 30),
        "heading": st.floats(0, 360),
        "node": st.floats(-180, 180),
        "alpha": st.floats(0, 360),
        "duration": st.floats(0.5, 5.0),
    }
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene_params, st.integers(0, 2**31 - 1))
def test_property_round_trip_random_scenes(p, seed):
    if np.hypot(p["roll"], p["pitch"]) > 30:
        p["pitch"] = 0.0
    doc = {
        "pbsensor_scene": 1,
        "instrument": {"preset": p["preset"]},
        "orbit": {
            "model": "circular",
            "node_lon_deg": p["node"],
            "initial_position_deg": p["alpha"],
        },
        "attitude": {
            "guidance": {
                "roll_deg": p["roll"],
                "pitch_deg": p["pitch"],
                "heading_deg": p["heading"],
            }
        },
        "duration_s": p["duration"],
    }
    s = pbsensor.io.scene.scene_from_dict(doc)
    m = s.model
    rng = np.random.default_rng(seed)
    n = 2000
    r = rng.uniform(0, s.n_rows - 1, n)
    c = rng.uniform(0, s.n_cols - 1, n)
    h = rng.uniform(-500, 9000, n)
    lon, lat, st1 = m.localize(r, c, h, return_status=True)
    assert (st1 == 0).all()
    row, col, st2 = m.project(lon, lat, h, return_status=True)
    assert (st2 == 0).all()
    assert np.abs(row - r).max() <= 1e-4 and np.abs(col - c).max() <= 1e-4
    S, M = m.camera_to_earth(r[:5] * m.instrument.dwell_time_s)
    np.testing.assert_allclose(
        M @ np.swapaxes(M, 1, 2), np.broadcast_to(np.eye(3), M.shape), atol=1e-13
    )


def test_round_trip_over_a_pole():
    """A scene passing ~25 m from the North pole: latitudes come from arctan2, not arcsin
    (which loses half the digits there: 0.007 px at 0.5 m from the pole)."""
    import copy

    from pbsensor.io.scene import DEMO, scene_from_dict

    d = copy.deepcopy(DEMO)
    d["orbit"]["inclination_deg"] = 90.0
    d["orbit"]["initial_position_deg"] = 89.95
    d["attitude"] = {"roll": [0.0], "pitch": [0.0], "yaw": [0.0]}
    s = scene_from_dict(d)
    rng = np.random.default_rng(5)
    r = rng.uniform(0, s.n_rows - 1, 50000)
    c = rng.uniform(0, s.n_cols - 1, 50000)
    lon, lat = s.model.localize(r, c, 0.0)
    assert lat.max() > 89.9997  # within ~30 m of the pole
    row, col, st_ = s.model.project(lon, lat, 0.0, return_status=True)
    assert (st_ == 0).all()
    assert np.abs(row - r).max() < 1e-6 and np.abs(col - c).max() < 1e-6


def test_huge_finite_inputs_get_a_status_not_a_recursion(demo):
    # finite values whose element-wise sum overflows (the chunks' one-pass finiteness
    # check) are finite inputs: each point gets its own status, the good one its value
    m = demo.model
    with np.errstate(all="ignore"):
        lon, lat, status = m.localize(
            [1e308, np.nan, 5.0], [1e308, 1.0, 5.0], [1e308, 0.0, 0.0], return_status=True
        )
        row, col, pst = m.project(
            [1e308, lon[2]], [1e308, lat[2]], [1e308, 0.0], return_status=True
        )
    assert status[0] != 0 and status[1] == Status.INVALID_INPUT and status[2] == 0
    assert np.isnan(lon[:2]).all() and np.isfinite(lon[2])
    assert pst[0] != 0 and pst[1] == 0
    assert abs(row[1] - 5.0) < 1e-6 and abs(col[1] - 5.0) < 1e-6


def test_points_past_the_limb_are_occluded_as_the_closed_form_says(demo):
    # across the track, up to 30 deg from the scene centre: a ground point X is seen
    # from S iff it faces S, S . X > |X|^2 (its tangent plane below S); S at the
    # centre row (the points' rows are within seconds of it: a 0.5 deg band around
    # the limb is left out)
    m = demo.model
    lon_c, lat_c = m.localize(demo.n_rows / 2, demo.n_cols / 2)
    d = np.linspace(0.0, 30.0, 601)
    lon, lat = lon_c + d, np.full_like(d, lat_c)
    with np.errstate(all="ignore"):
        row, col, st_ = m.project(lon, lat, 0.0, return_status=True)
    S, _ = m.ray(demo.n_rows / 2, demo.n_cols / 2)
    X = np.asarray(m.earth.to_cartesian(lon, lat, 0.0)).T
    margin_deg = np.degrees(
        np.arccos(m.earth.radius_m / np.linalg.norm(S))
        - np.arccos(np.clip((X @ S) / np.linalg.norm(X, axis=1) / np.linalg.norm(S), -1, 1))
    )
    seen, hidden = margin_deg > 0.5, margin_deg < -0.5
    assert seen.sum() > 100 and hidden.sum() > 20
    assert (st_[seen] == Status.OK).all()
    assert (st_[hidden] == Status.OCCLUDED).all()
    # the antipode of the scene centre: in front of the camera, behind the Earth
    _, _, st_anti = m.project(lon_c + 180.0, -lat_c, 0.0, return_status=True)
    assert st_anti == Status.OCCLUDED
