"""Two-view triangulation and view angles: synthetic stereo pairs of demo-like scenes
recover a known DEM, the WorldView stereo pairs' vendor RPBs give consistent heights,
and (with the WorldView reader) physical-model vs RPB triangulation."""

import importlib.util

import numpy as np
import pytest
from _shared import SHARED

import pbsensor
from pbsensor.enums import Status
from pbsensor.gis.angles import image_angles, stereo_angles, view_angles
from pbsensor.gis.triangulate import triangulate
from pbsensor.io.rpc_files import read_rpc
from pbsensor.io.scene import scene_from_dict, scene_to_dict
from pbsensor.sensor.terrain import DemGrid

WV = SHARED / "data" / "real_metadata" / "worldview"
PAIRS = [("wv_test1", "wv_test2"), ("wv_mvp_1", "wv_mvp_2")]


def stereo_pair():
    """Two demo-like scenes of the same ground, looking 10 deg forward and backward
    (guidance pointing, the orbit positions chosen so that the centres coincide)."""
    d = scene_to_dict(pbsensor.load_scene("demo"))

    def view(pitch, dpos):
        orbit = {**d["orbit"], "initial_position_deg": 180.0 + dpos}
        att = {"guidance": {**d["attitude"]["guidance"], "pitch_deg": pitch}}
        return scene_from_dict({**d, "orbit": orbit, "attitude": att})

    return view(10.0, -1.0), view(-10.0, 1.21)


@pytest.fixture(scope="module")
def pair():
    return stereo_pair()


def _dem_around(model, scene, res=1 / 3600):
    lon, lat = model.localize(scene.n_rows / 2, scene.n_cols / 2, 0.0)
    x0, y1 = lon - 0.15, lat + 0.15
    n = int(0.3 / res)
    X, Y = np.meshgrid(x0 + (np.arange(n) + 0.5) * res, y1 - (np.arange(n) + 0.5) * res)
    Z = 800 + 600 * np.sin(X * 200) * np.cos(Y * 170) + 50 * np.sin(X * 3000)
    return DemGrid(Z, (x0, res, 0.0, y1, 0.0, -res))


def test_synthetic_pair_recovers_the_dem(pair):
    a, b = pair
    dem = _dem_around(a.model, a)
    rng = np.random.default_rng(0)
    r = rng.uniform(0.2, 0.8, 3000) * a.n_rows
    c = rng.uniform(0.2, 0.8, 3000) * a.n_cols
    # the ground truth: each image-a point on the DEM, seen in b by exact projection
    lon, lat, h, st = a.model.localize(r, c, dem=dem, return_status=True)
    rb, cb, stb = b.model.project(lon, lat, h, return_status=True)
    assert not st.any() and not stb.any()
    lon2, lat2, h2, miss, st2 = triangulate(a.model, (r, c), b, (rb, cb), return_status=True)
    assert not st2.any()
    z, _ = dem(lon2, lat2)
    assert np.abs(h2 - z).max() <= 0.01  # the DEM, recovered
    assert np.abs(h2 - h).max() < 1e-4
    ground = np.hypot((lon2 - lon) * 111320 * np.cos(np.radians(lat)), (lat2 - lat) * 110574)
    assert ground.max() < 1e-4
    assert miss.max() < 1e-4
    # a mismatched pair misses by about the error times the ground sampling distance
    _, _, _, miss_off = triangulate(a.model, (r[:50], c[:50]), b, (rb[:50], cb[:50] + 3.0))
    assert 0.5 < np.median(miss_off) < 3.0


def test_rpc_fits_of_the_pair_triangulate_like_the_models(pair):
    a, b = pair
    ra, _ = pbsensor.fit_rpc(a)
    rb_, _ = pbsensor.fit_rpc(b)
    rng = np.random.default_rng(1)
    r = rng.uniform(0.3, 0.7, 200) * a.n_rows
    c = rng.uniform(0.3, 0.7, 200) * a.n_cols
    lon, lat = a.model.localize(r, c, 500.0)
    rb, cb = b.model.project(lon, lat, 500.0)
    phys = triangulate(a, (r, c), b, (rb, cb))
    rpcs = triangulate(ra, (r, c), rb_, (rb, cb))
    # the fits agree with the models to ~1e-4 px (~1e-4 m): so do the points
    assert np.abs(phys[2] - 500.0).max() < 1e-4
    assert np.abs(rpcs[2] - phys[2]).max() < 0.01


def test_parallel_rays_and_bad_input_have_a_status():
    m = pbsensor.load_scene("demo").model
    out = triangulate(
        m, ([10.0, np.nan], [20.0, 1.0]), m, ([10.0, 1.0], [20.0, 1.0]), return_status=True
    )
    assert out[4][0] == Status.NOT_CONVERGED and out[4][1] == Status.INVALID_INPUT
    assert np.isnan(out[2]).all()


@pytest.mark.parametrize("names", PAIRS)
def test_worldview_pairs_triangulate_consistently_with_their_rpbs(names):
    A, B = (read_rpc(WV / f"{n}.xml") for n in names)
    rng = np.random.default_rng(2)
    n = 400
    r = rng.uniform(0, A.n_rows - 1, n)
    c = rng.uniform(0, A.n_cols - 1, n)
    hh = A.height_off + rng.uniform(-200, 200, n)
    lon, lat = A.localize(r, c, hh)
    rb, cb, st = B.project(lon, lat, hh, return_status=True)
    inb = (st == 0) & (rb >= 0) & (rb <= B.n_rows - 1) & (cb >= 0) & (cb <= B.n_cols - 1)
    assert inb.mean() > 0.8  # a stereo pair: the same ground
    lo2, la2, h2, miss, st2 = triangulate(
        A, (r[inb], c[inb]), B, (rb[inb], cb[inb]), return_status=True
    )
    assert not st2.any()
    assert np.abs(h2 - hh[inb]).max() < 1e-3
    assert miss.max() < 1e-3
    conv, bh = stereo_angles(A, B, lon[inb][:20], lat[inb][:20], hh[inb][:20])
    assert (25 < conv).all() and (conv < 45).all() and (0.4 < bh).all() and (bh < 0.9).all()


def test_image_angles_match_view_angles_and_off_nadir_is_smaller():
    s = pbsensor.load_scene("demo")
    a = image_angles(s.model, [0.0, 17856.5], [0.0, 15000.0], 100.0)
    for k in range(2):
        inc, az, _, _ = view_angles(s.model, [0.0, 17856.5][k], [0.0, 15000.0][k], 100.0)
        assert abs(a["incidence_deg"][k] - inc) < 1e-9 and abs(a["azimuth_deg"][k] - az) < 1e-9
    # off-nadir < incidence (Earth curvature): sin(off) = R / (R + H) sin(inc) on a sphere
    R = s.model.earth.radius_m
    S, _ = s.model.ray(17856.5, 15000.0)
    H = np.linalg.norm(S) - R
    inc = np.radians(a["incidence_deg"][1])
    expect = np.degrees(np.arcsin((R + 100.0) / (R + H) * np.sin(inc)))
    assert abs(a["off_nadir_deg"][1] - expect) < 1e-6
    # an RPC knows no satellite: off-nadir NaN
    rpc, _ = pbsensor.fit_rpc(s)
    assert np.isnan(image_angles(rpc, 100.0, 100.0, 0.0)["off_nadir_deg"])


@pytest.mark.parametrize("names", PAIRS)
def test_physical_and_rpb_triangulation_agree(names):
    if importlib.util.find_spec("pbsensor.readers.worldview") is None:
        pytest.skip("pbsensor.readers.worldview is not importable (the products branch)")
    from pbsensor.readers import worldview

    # Expected: each physical model agrees with its RPB to <= ~0.5 px (~1 px at most)
    # at GSD ~0.5 m; with B/H ~0.62 a 1 px disagreement in each view moves the
    # triangulated height by at most ~2 * 0.5 m / 0.62 ~ 1.6 m and the ground by
    # ~0.5 m: the bounds below.
    sa, sb = (worldview.read_worldview(WV / f"{n}.xml") for n in names)
    A, B = (read_rpc(WV / f"{n}.xml") for n in names)
    rng = np.random.default_rng(3)
    n = 200
    r = rng.uniform(0.1, 0.9, n) * A.n_rows
    c = rng.uniform(0.1, 0.9, n) * A.n_cols
    lon, lat = A.localize(r, c, A.height_off)
    rb, cb, st = B.project(lon, lat, A.height_off, return_status=True)
    inb = (st == 0) & (rb >= 0) & (rb <= B.n_rows - 1) & (cb >= 0) & (cb <= B.n_cols - 1)
    rc_a, rc_b = (r[inb], c[inb]), (rb[inb], cb[inb])
    phys = triangulate(sa, rc_a, sb, rc_b, return_status=True)
    rpbs = triangulate(A, rc_a, B, rc_b, return_status=True)
    assert not phys[4].any() and not rpbs[4].any()
    dh = np.abs(phys[2] - rpbs[2])
    ground = np.hypot(
        (phys[0] - rpbs[0]) * 111320 * np.cos(np.radians(rpbs[1])), (phys[1] - rpbs[1]) * 110574
    )
    assert dh.max() < 1.6 and ground.max() < 1.0, (dh.max(), ground.max())


def test_views_on_different_earths_are_refused(pair):
    a, b = pair  # sphere-Earth scenes; an RPC's ground is WGS 84
    rpc, _ = pbsensor.fit_rpc(b)
    with pytest.raises(pbsensor.InputError, match="different Earth models"):
        triangulate(a, (100.0, 100.0), rpc, (100.0, 100.0))
