"""The thread pool (pbsensor._parallel) and the one-evaluation ``project``: results
identical to one thread, and the cell-quadratic row solve against Newton's method."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

import pbsensor
from pbsensor import _parallel
from pbsensor.enums import Status
from pbsensor.sensor import model as model_mod
from pbsensor.sensor.model import _Work


def _off_nadir_scene(roll_deg, pitch_deg, earth=True):
    doc = {
        "pbsensor_scene": 1,
        "instrument": {"preset": "pleiades"},
        "orbit": {"model": "circular", "node_lon_deg": 10.0, "initial_position_deg": 40.0},
        "attitude": {
            "guidance": {"roll_deg": roll_deg, "pitch_deg": pitch_deg, "heading_deg": 170.0}
        },
        "duration_s": 3.0,
    }
    if earth:
        doc["earth"] = {"model": "wgs84"}
    return pbsensor.io.scene.scene_from_dict(doc)


SCENES = {
    "demo": lambda: pbsensor.load_scene("demo"),
    "roll30_pitch20_wgs84": lambda: _off_nadir_scene(30.0, 20.0),
    "pitch-35_sphere": lambda: _off_nadir_scene(0.0, -35.0, earth=False),
}


@pytest.fixture(scope="module", params=sorted(SCENES))
def scene(request):
    return SCENES[request.param]()


def _points(scene, n, rng, margin=0.0):
    row = rng.uniform(-margin, scene.n_rows - 1 + margin, n)
    col = rng.uniform(-margin, scene.n_cols - 1 + margin, n)
    h = rng.uniform(-500.0, 9000.0, n)
    return row, col, h


def test_resolve_workers(monkeypatch):
    monkeypatch.delenv(_parallel.ENV_VAR, raising=False)
    assert _parallel.resolve_workers(None) >= 1
    assert _parallel.resolve_workers(3) == 3
    monkeypatch.setenv(_parallel.ENV_VAR, "5")
    assert _parallel.resolve_workers(None) == 5
    assert _parallel.resolve_workers(2) == 2  # the argument wins
    for bad in ("0", "two"):
        monkeypatch.setenv(_parallel.ENV_VAR, bad)
        with pytest.raises(ValueError, match=_parallel.ENV_VAR):
            _parallel.resolve_workers(None)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            _parallel.resolve_workers(bad)


def test_run_chunks_covers_every_index_once_and_uses_threads():
    n, chunk = 10_007, 100
    hits = np.zeros(n, dtype=int)
    names = set()
    scratches = []
    lock = threading.Lock()

    def scratch():
        buf = np.empty(chunk)
        with lock:
            scratches.append(buf)
        return buf

    def kernel(sl, buf):
        assert buf.shape == (chunk,)
        hits[sl] += 1
        with lock:
            names.add(threading.current_thread().name)

    _parallel.run_chunks(kernel, n, chunk, scratch=scratch, workers=3)
    assert (hits == 1).all()
    assert len(scratches) == 3 and all(nm.startswith("pbsensor") for nm in names)


def test_run_chunks_first_alone_runs_the_first_chunk_before_the_rest():
    n, chunk = 1050, 100
    seen = []
    lock = threading.Lock()
    hits = np.zeros(n, dtype=int)

    def kernel(sl, _):
        with lock:
            seen.append((sl.start, sl.stop, threading.current_thread().name))
        hits[sl] += 1

    _parallel.run_chunks(kernel, n, chunk, workers=2, first_alone=True)
    assert (hits == 1).all()
    # the same chunk boundaries as without first_alone; the first one in the caller's
    # thread, before any other (the pool's threads run the rest)
    assert sorted((a, b) for a, b, _ in seen) == [
        (s.start, s.stop) for s in _parallel.chunk_slices(n, chunk)
    ]
    assert seen[0][:2] == (0, 100) and not seen[0][2].startswith("pbsensor")
    assert all(nm.startswith("pbsensor") for _, _, nm in seen[1:])


def test_dem_search_identical_to_one_thread(scene, monkeypatch):
    from pbsensor.sensor import terrain

    monkeypatch.setattr(terrain, "_DEM_CHUNK", 1000)  # several chunks on few points
    m = scene.model
    lon0, lat0 = m.localize(scene.n_rows / 2, scene.n_cols / 2, 0.0)
    x = np.linspace(-0.2, 0.2, 201)
    X, Y = np.meshgrid(x, x)
    Z = 700 + 400 * np.sin(40 * X) * np.cos(30 * Y)
    dem = terrain.DemGrid(Z, (lon0 - 0.2, 0.002, 0, lat0 + 0.2, 0, -0.002))
    rng = np.random.default_rng(3)
    r = rng.uniform(0.3, 0.7, 4500) * scene.n_rows
    c = rng.uniform(0.3, 0.7, 4500) * scene.n_cols
    one = m.localize(r, c, dem=dem, return_status=True, workers=1)
    two = m.localize(r, c, dem=dem, return_status=True, workers=2)
    assert (one[3] == 0).mean() > 0.9  # most points on the DEM
    for a, b in zip(one, two):
        assert np.array_equal(a, b, equal_nan=True)
    # each point on the terrain: the DEM's height at its own lon/lat
    ok = one[3] == 0
    z, _ = dem(one[0][ok], one[1][ok])
    assert np.abs(z - one[2][ok]).max() <= 1e-3


def test_run_chunks_reraises_and_nested_calls_run_serially():
    def boom(sl, _):
        if sl.start == 500:
            raise RuntimeError("chunk 5")

    with pytest.raises(RuntimeError, match="chunk 5"):
        _parallel.run_chunks(boom, 1000, 100, workers=2)

    inner_threads = []

    def outer(sl, _):
        def inner(sl2, _):
            inner_threads.append(threading.current_thread().name)

        _parallel.run_chunks(inner, 300, 100, workers=2)

    _parallel.run_chunks(outer, 400, 100, workers=2)
    assert len(inner_threads) == 12
    assert all(nm.startswith("pbsensor") for nm in inner_threads)  # no new pool


def test_model_results_identical_to_one_thread(scene, monkeypatch):
    monkeypatch.setattr(model_mod, "_CHUNK", 4096)  # many chunks on few points
    rng = np.random.default_rng(7)
    row, col, h = _points(scene, 50_000, rng, margin=300.0)
    row[::997] = np.nan  # invalid inputs scattered over the chunks
    m = scene.model
    one = m.localize(row, col, h, return_status=True, workers=1)
    two = m.localize(row, col, h, return_status=True, workers=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)
    lon, lat, _ = one
    p1 = m.project(lon, lat, h, return_status=True, workers=1)
    p3 = m.project(lon, lat, h, return_status=True, workers=3)
    for a, b in zip(p1, p3):
        np.testing.assert_array_equal(a, b)


def test_rpc_results_identical_to_one_thread(monkeypatch):
    from pbsensor.sensor import rpc as rpc_mod

    monkeypatch.setattr(rpc_mod, "_CHUNK", 2048)
    rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    rng = np.random.default_rng(3)
    r = rng.uniform(0, rpc.extent_rows - 1, 20_000)
    c = rng.uniform(0, rpc.extent_cols - 1, 20_000)
    h = rng.uniform(-200, 3000, 20_000)
    a = rpc.localize(r, c, h, return_status=True, workers=1)
    b = rpc.localize(r, c, h, return_status=True, workers=2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    pa = rpc.project(a[0], a[1], h, workers=1)
    pb = rpc.project(a[0], a[1], h, workers=2)
    for x, y in zip(pa, pb):
        np.testing.assert_array_equal(x, y)


def test_env_var_sets_the_default(monkeypatch, demo):
    calls = []
    real = _parallel.resolve_workers

    def spy(workers=None):
        calls.append(real(workers))
        return calls[-1]

    demo.model.localize(np.zeros(10), np.zeros(10))  # warm: builds the cached tables
    monkeypatch.setattr(_parallel, "resolve_workers", spy)
    monkeypatch.setenv(_parallel.ENV_VAR, "1")
    demo.model.localize(np.zeros(10), np.zeros(10))
    assert calls == [1]


def _newton_rows(m, X, row0, tol_px=1e-6, max_iter=30):
    """The former solver: Newton's method on the tabulated g with its exact derivative,
    stopping when the row update is below ``tol_px`` (reference for the new solve)."""
    row = row0.copy()
    n = row.size
    conv = np.zeros(n, dtype=bool)
    for _ in range(max_iter):
        act = np.flatnonzero(~conv)
        if act.size == 0:
            break
        Xa = [x[act] for x in X]
        step = m._newton_step(Xa, row[act].copy(), _Work(act.size, 20), act.size)
        row[act] += step
        conv[act[np.abs(step) < tol_px]] = True
    return row, conv


def test_one_evaluation_project_matches_newton(scene):
    """The cell-quadratic solve lands on the same rows as Newton's iteration (to 1e-6 px),
    keeps the round trip below 1e-6 px, and leaves the same status on points outside the
    image, behind the Earth's limb and with NaN input."""
    m = scene.model
    rng = np.random.default_rng(11)
    row, col, h = _points(scene, 20_000, rng, margin=2000.0)
    lon, lat, st_l = m.localize(row, col, h, return_status=True)
    ok = st_l == 0
    lon, lat, h, row, col = lon[ok], lat[ok], h[ok], row[ok], col[ok]
    r2, c2, st = m.project(lon, lat, h, return_status=True)
    assert not st.any()
    assert np.abs(r2 - row).max() < 1e-6 and np.abs(c2 - col).max() < 1e-6
    X = list(m.earth.to_cartesian(lon, lat, h))
    p0 = m.initial_projection(lon, lat, h)
    rn, conv = _newton_rows(m, X, p0)
    assert conv.all()
    assert np.abs(rn - r2).max() < 1e-6
    # the far side of the globe, NaN input, and a point far beyond the last row
    lon_c, lat_c = m.localize(scene.n_rows / 2, scene.n_cols / 2)
    lon_f, lat_f = m.localize(5.0 * scene.n_rows, scene.n_cols / 2)
    rr, cc, st2 = m.project(
        [lon_c + 180.0, np.nan, lon_f], [-lat_c, 0.0, lat_f], 0.0, return_status=True
    )
    assert st2[0] in (Status.OCCLUDED, Status.BEHIND_SENSOR)
    assert st2[1] == Status.INVALID_INPUT
    assert st2[2] == Status.OK and rr[2] == pytest.approx(5.0 * scene.n_rows, abs=1e-6)
    assert np.isnan(rr[:2]).all() and np.isnan(cc[:2]).all()


def test_initial_projection_lands_in_the_right_cell(scene):
    """Almost every point needs one evaluation: P0 is within a row of the truth."""
    m = scene.model
    rng = np.random.default_rng(5)
    row, col, h = _points(scene, 20_000, rng)
    lon, lat = m.localize(row, col, h)
    p0 = m.initial_projection(lon, lat, h)
    err = np.abs(p0 - row)
    assert np.median(err) < 1.0 and np.mean(err > 0.05 * m.table.step) < 0.01


def test_threads_block_sets_the_default_and_restores_it(monkeypatch):
    monkeypatch.delenv(_parallel.ENV_VAR, raising=False)
    outside = _parallel.resolve_workers(None)
    with _parallel.threads(3) as n:
        assert n == 3 and _parallel.resolve_workers(None) == 3
        with _parallel.threads(None):
            assert _parallel.resolve_workers(None) == 3
        assert _parallel.resolve_workers(1) == 1
    assert _parallel.resolve_workers(None) == outside


def test_gis_products_take_workers_and_do_not_depend_on_them(demo, monkeypatch):
    from pbsensor.gis.geoloc import geolocation_grid

    seen = []
    real = _parallel.resolve_workers

    def spy(workers=None):
        seen.append(real(workers))
        return seen[-1]

    monkeypatch.setattr(_parallel, "resolve_workers", spy)
    g1 = geolocation_grid(demo, step=16, workers=1)
    assert seen and set(seen) == {1}
    seen.clear()
    g2 = geolocation_grid(demo, step=16, workers=2)
    assert seen and set(seen) == {2}
    np.testing.assert_array_equal(g1.lon_deg, g2.lon_deg)
    np.testing.assert_array_equal(g1.lat_deg, g2.lat_deg)
    rpc1, _ = pbsensor.fit_rpc(demo, workers=1)
    rpc2, _ = pbsensor.fit_rpc(demo, workers=2)
    assert rpc1 == rpc2
    f1 = pbsensor.gis.footprint.footprint(demo, workers=1)
    f2 = pbsensor.gis.footprint.footprint(demo, workers=2)
    assert f1.equals_exact(f2, 0.0)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_gets_its_own_pool(demo):
    """The parent's pool threads do not exist in a forked child: the child must start
    its own pool instead of waiting forever for the parent's."""
    import multiprocessing as mp

    m = demo.model
    row = np.linspace(0, demo.n_rows - 1, 300_000)
    ref = m.localize(row, 100.0, workers=2)[0]  # the parent's pool now exists
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        res = pool.apply_async(_child_localize, (m, row))
        lon = res.get(timeout=120)
    np.testing.assert_array_equal(lon, ref)


def _child_localize(m, row):
    return m.localize(row, 100.0, workers=2)[0]
