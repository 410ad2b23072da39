"""The compiled kernels (numba, optional) against the numpy path they replace.

Every case runs the same call twice, with the kernels and with ``PBSENSOR_JIT=0``
(the numpy path), and asks for the same statuses, the same NaN pattern and the same
coordinates to 1e-12 deg / 1e-7 px (the kernels take transcendental functions where
numpy takes short series, and vice versa; a product's correction field is summed in
float64 there, in float32 here: within twice its bound); and for results that do not
depend on the number of threads.  Skipped without numba (the QGIS environment), where the numpy path
is the only one and the rest of the suite tests it.
"""

import dataclasses

import numpy as np
import pytest

import pbsensor
from pbsensor.enums import Status
from pbsensor.sensor import _compiled
from pbsensor.sensor.line_of_sight import (
    DetectorArrayCamera,
    PolynomialLookAngles,
    TabulatedLookAngles,
)

numba = pytest.importorskip("numba")

DEMO = pbsensor.load_scene("demo")


def both(monkeypatch, fn):
    """``fn()`` with the compiled kernels, then with the numpy path."""
    monkeypatch.delenv(_compiled.ENV_VAR, raising=False)
    assert _compiled.kernels() is not None
    a = fn()
    monkeypatch.setenv(_compiled.ENV_VAR, "0")
    assert _compiled.kernels() is None
    b = fn()
    monkeypatch.delenv(_compiled.ENV_VAR)
    return a, b


def _same(a, b, tol):
    *va, sa = a
    *vb, sb = b
    np.testing.assert_array_equal(sa, sb)
    for x, y in zip(va, vb):
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y))
        ok = ~np.isnan(x)
        assert np.abs(x[ok] - y[ok]).max(initial=0.0) <= tol


def _hostile_points(n=200_000, seed=3):
    """Random image points over the scene and around it (rows out of the row table,
    columns looking past the horizon), with NaN and infinite entries."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(-3 * DEMO.n_rows, 4 * DEMO.n_rows, n)
    c = rng.uniform(-0.5 * DEMO.n_cols, 1.5 * DEMO.n_cols, n)
    h = rng.uniform(-500.0, 9000.0, n)
    r[:4] = [np.nan, np.inf, 10.0, 20.0]
    c[2] = -np.inf
    h[3] = np.nan
    c[4:200] = rng.uniform(1e6, 3e6, 196)  # far off the swath: misses the Earth
    return r, c, h


def test_localize_matches_the_numpy_path(monkeypatch):
    m = DEMO.model
    r, c, h = _hostile_points()
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    _same(a, b, 1e-12)  # deg: ~0.1 um
    st = a[2]
    codes = set(np.unique(st).tolist())
    assert {Status.OK, Status.MISSED_EARTH, Status.INVALID_INPUT} <= codes
    finite = np.isfinite(r) & np.isfinite(c) & np.isfinite(h)
    out = finite & ((r < m.table.lo) | (r >= m.table.hi))  # the numpy path's points
    assert out.sum() > 10_000 and (st[out] == Status.OK).mean() > 0.5
    assert (st[~finite] == Status.INVALID_INPUT).all()


def test_project_matches_the_numpy_path(monkeypatch):
    m = DEMO.model
    rng = np.random.default_rng(5)
    n = 200_000
    row = rng.uniform(-0.2 * DEMO.n_rows, 1.2 * DEMO.n_rows, n)
    col = rng.uniform(-0.2 * DEMO.n_cols, 1.2 * DEMO.n_cols, n)
    h = rng.uniform(-500.0, 9000.0, n)
    lon, lat = m.localize(row, col, h)
    lon[:3] = [np.nan, -lon[3], lon[4] + 180.0]  # invalid; the far side of the globe
    lat[1], lat[2] = -lat[1], -lat[2]
    lon[5:400] += rng.uniform(-40.0, 40.0, 395)  # far from the scene: other cells/none
    a, b = both(monkeypatch, lambda: m.project(lon, lat, h, return_status=True))
    _same(a, b, 1e-7)  # px
    ok = a[2] == 0
    assert ok.sum() > 0.99 * n
    far = np.zeros(n, dtype=bool)
    far[:400] = True
    good = ok & ~far
    assert np.hypot(a[0][good] - row[good], a[1][good] - col[good]).max() < 1e-6
    assert (a[2][1:3] == Status.OCCLUDED).all()  # the far side of the globe
    assert a[2][0] == Status.INVALID_INPUT


def test_round_trip_and_thread_independence():
    m = DEMO.model
    rng = np.random.default_rng(11)
    n = 300_000  # several chunks
    row = rng.uniform(0, DEMO.n_rows - 1, n)
    col = rng.uniform(0, DEMO.n_cols - 1, n)
    h = rng.uniform(-500.0, 9000.0, n)
    l1 = m.localize(row, col, h, workers=1)
    l2 = m.localize(row, col, h, workers=2)
    np.testing.assert_array_equal(l1[0], l2[0])
    np.testing.assert_array_equal(l1[1], l2[1])
    p1 = m.project(*l1, h, workers=1)
    p2 = m.project(*l1, h, workers=2)
    np.testing.assert_array_equal(p1[0], p2[0])
    np.testing.assert_array_equal(p1[1], p2[1])
    assert np.hypot(p1[0] - row, p1[1] - col).max() < 1e-6


def test_scalar_inputs_and_broadcasting(monkeypatch):
    m = DEMO.model
    rows = np.linspace(0, DEMO.n_rows - 1, 7)
    a, b = both(monkeypatch, lambda: m.localize(rows[:, None], 15000.0, 250.0, return_status=True))
    assert a[0].shape == (7, 1)
    _same(tuple(x.ravel() for x in a), tuple(x.ravel() for x in b), 1e-12)
    lon, lat = m.localize(100.0, 200.0, 50.0)
    assert isinstance(lon, float)
    assert np.hypot(*(np.subtract(m.project(lon, lat, 50.0), (100.0, 200.0)))) < 1e-6


def test_bounded_platform_flags_out_of_range_the_same(monkeypatch):
    """A state-vector platform on the sphere: rows past its samples are OUT_OF_RANGE
    (the row table stops there; those points take the numpy path)."""
    from test_platforms import MODELS

    m = MODELS["state_vectors-sphere"]
    lo, hi = m.valid_rows
    rng = np.random.default_rng(2)
    n = 50_000
    r = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), n)
    c = rng.uniform(0, m.instrument.n_cols - 1, n)
    h = rng.uniform(0.0, 3000.0, n)
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    _same(a, b, 1e-12)
    assert (a[2] == Status.OUT_OF_RANGE).sum() > 0.2 * n
    inside = a[2] == 0
    lon, lat = a[0].copy(), a[1].copy()
    lon[~inside], lat[~inside] = 10.0, 10.0  # far from the image: not converged / range
    pa, pb = both(monkeypatch, lambda: m.project(lon, lat, h, return_status=True))
    _same(pa, pb, 1e-7)
    back = inside & (pa[2] == 0)  # (a few points near the ends leave the data span)
    assert back.sum() > 0.95 * inside.sum()
    assert np.hypot(pa[0][back] - r[back], pa[1][back] - c[back]).max() < 1e-6
    assert (pa[2][~inside] != 0).all()


def test_turned_off_and_not_for_other_earths(monkeypatch):
    monkeypatch.setenv(_compiled.ENV_VAR, "off")
    assert _compiled.kernels() is None and not _compiled.enabled()
    monkeypatch.delenv(_compiled.ENV_VAR)
    assert DEMO.model._kernels() is not None
    wgs = DEMO.model.replace(earth=pbsensor.WGS84Earth())
    assert wgs._kernels() is None  # the numpy path: its intersection is not compiled


# -- real products (ProductModel on WGS 84): localize ---------------------------------

PRODUCTS = [
    "worldview/wv_test1.xml",
    "worldview/wv_mvp_2.xml",
    "dimap_v2/SPOT6.XML",
    "dimap_v1/spot_example1.xml",
]


def _product(path):
    from _shared import SHARED

    f = SHARED / "data/real_metadata" / path
    if not f.exists():
        pytest.skip(f"fixture {f} not found")
    return pbsensor.read_product(f).model


@pytest.mark.parametrize("path", PRODUCTS)
def test_product_localize_matches_the_numpy_path(monkeypatch, path):
    """Over the image (and the field's box: the fast path) and beyond it (the general
    code), with invalid inputs, a height the closed-form step does not cover (20 km:
    the general code) and every chunk on two threads."""
    m = _product(path)
    rng = np.random.default_rng(7)
    n = 150_000
    r = rng.uniform(-0.04 * m.n_rows, 1.04 * m.n_rows, n)
    c = rng.uniform(-0.04 * m.n_cols, 1.04 * m.n_cols, n)
    h = rng.uniform(-500.0, 3000.0, n)
    r[:2] = [np.nan, 1e9]
    h[2:5] = [20000.0, 0.0, np.inf]
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True, workers=2))
    tol = 1e-12  # deg
    field_ = m.correction_field if m.corrections.any else None
    if field_ is not None:  # the kernel and numpy sum the field in float32 (in other
        # orders): both within its bound, so the rays within 2 bounds (rad), < 1000 km
        tol = max(tol, 2.0 * field_.bound_rad * 1e6 / 111e3)
    _same(a, b, tol)
    st = a[2]
    assert (st == 0).mean() > 0.9 and st[2] == 0 and st[3] == 0
    assert st[0] == st[4] == Status.INVALID_INPUT and st[1] == Status.OUT_OF_RANGE
    inside = (r >= 0) & (r <= m.n_rows - 1) & (c >= 0) & (c <= m.n_cols - 1)
    r2, c2 = m.project(a[0][inside], a[1][inside], h[inside])
    assert np.nanmax(np.hypot(r2 - r[inside], c2 - c[inside])) < 1e-6


@pytest.mark.parametrize("path", ["dimap_v2/SPOT6.XML", "dimap_v1/spot_example1.xml"])
def test_product_localize_with_the_field_on_other_cameras(monkeypatch, path):
    """localize_product with the correction field on a camera other than the detector
    array (DIMAP with the corrections switched on: polynomial look angles, and SPOT
    5's curved tabulated line, its along-ratio less the boresight's): the numpy path's
    answers within twice the field's bound, inside the field's box and past it (the
    points outside it fall back one by one)."""
    m = _product(path).with_corrections(True, True)
    f = m.correction_field
    assert f is not None
    rng = np.random.default_rng(17)
    n = 150_000
    r = rng.uniform(-0.04 * m.n_rows, 1.04 * m.n_rows, n)
    c = rng.uniform(-0.04 * m.n_cols, 1.04 * m.n_cols, n)
    h = rng.uniform(-500.0, 3000.0, n)
    (r0, r1), (c0, c1), _ = f.box
    outside = ~((r >= r0) & (r <= r1) & (c >= c0) & (c <= c1))
    assert 0.01 < outside.mean() < 0.5  # both kinds in every chunk
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    _same(a, b, max(1e-12, 2.0 * f.bound_rad * 1e6 / 111e3))
    assert (a[2] == 0).mean() > 0.9


@pytest.mark.parametrize(
    "path, h_range",
    [
        ("dimap_v2/SPOT6.XML", (-12000.0, 12400.0)),
        ("dimap_v1/spot_example1.xml", (-12000.0, 12400.0)),
        ("worldview/wv_test1.xml", (-900.0, 9900.0)),
    ],
)
def test_product_localize_over_the_kernel_heights(monkeypatch, path, h_range):
    """Heights over the whole range the kernel takes itself (the closed-form height
    step's 12.5 km; the field's box on WorldView): the step's and the latitude's
    series (1 / |g|, sin^2, P, N) against numpy's direct formulas."""
    m = _product(path)
    rng = np.random.default_rng(12)
    n = 100_000
    r = rng.uniform(0, m.n_rows - 1, n)
    c = rng.uniform(0, m.n_cols - 1, n)
    h = rng.uniform(*h_range, n)
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    tol = 1e-12  # deg
    field_ = m.correction_field if m.corrections.any else None
    if field_ is not None:  # (as in test_product_localize_matches_the_numpy_path)
        tol = max(tol, 2.0 * field_.bound_rad * 1e6 / 111e3)
    _same(a, b, tol)
    assert (a[2] == 0).all()


def test_product_localize_wraps_at_the_antimeridian():
    """localize_product's longitude series (offsets up to WIDE) across the antimeridian:
    the SPOT 5 strip (16 degrees of longitude) turned about the polar axis until its
    centre lies at 175 E (its row table's vectors turned, the Earth is symmetric): the
    longitudes stay in [-180, 180] and are the unturned ones plus the turn, wrapped;
    and with the reference 5 degrees off in latitude (every point then takes the
    atan2 fallback) the same again."""
    import math

    from pbsensor.sensor.product_model import _NO_FIELD

    m = _product("dimap_v1/spot_example1.xml")
    jit = _compiled.kernels()
    rng = np.random.default_rng(13)
    n = 70_000
    r = rng.uniform(0, m.n_rows - 1, n)
    c = rng.uniform(0, m.n_cols - 1, n)
    h = rng.uniform(0.0, 3000.0, n)
    m.localize(r, c, h)  # (the tables)
    kind, P, Tc, a_off, use_a, e0 = m._localize_camera(False)
    assert use_a  # (the curved line: the along-ratio too)
    T, (locator, lo, inv_step, lut, ustep), edges, inv_size = m._packed_table(e0)
    assert locator == _compiled.LOC_NEAR  # (nearly even cells)
    e = m.earth
    v0, v1 = m.valid_rows

    def run(T, ref):
        lon, lat, st = np.empty(n), np.empty(n), np.zeros(n, dtype=np.int8)
        n_fb = jit.localize_product(
            r, c, h, kind, P, Tc, a_off, False, *_NO_FIELD, False, T, locator, lo,
            inv_step, m.table.n_cells, lut, ustep, edges, inv_size, use_a, v0, v1,
            e.semi_major_axis_m, e.semi_minor_axis_m, e.e2, ref, lon, lat, st,
        )  # fmt: skip
        return lon, lat, st, n_fb

    def with_reference(lon0, lat0):
        lo0, la0 = math.radians(lon0), math.radians(lat0)
        return np.array([lon0, lat0, math.cos(lo0), math.sin(lo0), math.cos(la0), math.sin(la0), 1])

    ref = m._compiled_reference()
    lon, lat, st, n_fb = run(T, ref)
    assert n_fb == 0 and (st == 0).all() and np.ptp(lon) > 15.0
    turn = 175.0 - ref[0]
    ct, sn = math.cos(math.radians(turn)), math.sin(math.radians(turn))
    Tt = T.copy()
    for g in range(0, T.shape[1], 3):  # every 3-vector column group of the table
        Tt[:, g] = T[:, g] * ct - T[:, g + 1] * sn
        Tt[:, g + 1] = T[:, g] * sn + T[:, g + 1] * ct
    want = (lon + turn + 180.0) % 360.0 - 180.0
    assert (want < 0).any() and (want > 0).any()  # across the antimeridian
    for ref_t in (with_reference(175.0, ref[1]), with_reference(175.0, ref[1] + 5.0)):
        got, got_lat, st_t, fb_t = run(Tt, ref_t)
        assert fb_t == 0 and (st_t == 0).all()
        assert got.max() <= 180.0 and got.min() >= -180.0
        assert np.abs((got - want + 180.0) % 360.0 - 180.0).max() < 1e-12
        assert np.abs(got_lat - lat).max() < 1e-12


@pytest.mark.parametrize("locator", ["near", "lut"])
def test_product_rows_on_cell_edges_and_lut_bins(monkeypatch, locator):
    """Rows exactly on the cell edges of a non-uniform row table, on the starts of its
    lookup bins, on the grid of its mean step and an ulp either side (where the
    kernels' products by 1 / ustep or 1 / mean step may round to the neighbouring
    bin): the same cells, hence the same answers, as the numpy path; localize by the
    near-uniform locator (SPOT 6's: short cells at one end, edges up to 0.86 of a
    mean step off its grid) and by the lut, both directions."""
    m = _product("dimap_v2/SPOT6.XML")
    t = m.table
    assert not t.uniform and t.near_step > 0.0
    if locator == "lut":
        monkeypatch.setattr(t, "near_step", 0.0)
    want = _compiled.LOC_NEAR if locator == "near" else _compiled.LOC_LUT
    assert m._packed_table(0)[1][0] == m._packed_project()[1][0] == want
    bins = t.lo + t.ustep * np.arange(t.lut.size)
    grid = t.lo + (t.hi - t.lo) / t.n_cells * np.arange(t.n_cells + 1)
    base = np.concatenate([t.edges, bins, grid])
    base = base[(base >= 0) & (base <= m.n_rows - 1)]
    r = np.concatenate([base, np.nextafter(base, -np.inf), np.nextafter(base, np.inf)])
    r = np.tile(r, 1 + 70_000 // r.size)  # (enough points for the kernels)
    rng = np.random.default_rng(8)
    c = rng.uniform(0, m.n_cols - 1, r.size)
    h = rng.uniform(0.0, 1000.0, r.size)
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    _same(a, b, 1e-12)
    lon, lat = a[0], a[1]
    a, b = both(monkeypatch, lambda: m.project(lon, lat, h, return_status=True))
    _same(a, b, 1e-7)
    assert np.abs(a[0] - r).max() < 1e-6


def test_product_localize_one_height_and_threads():
    m = _product("worldview/wv_test1.xml")
    assert m._kernels(n=200_000) is not None
    rng = np.random.default_rng(8)
    n = 200_000
    r = rng.uniform(0, m.n_rows - 1, n)
    c = rng.uniform(0, m.n_cols - 1, n)
    one = m.localize(r, c, 150.0, workers=1)
    two = m.localize(r, c, np.full(n, 150.0), workers=2)
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])


def test_without_a_near_reference_the_direct_functions(monkeypatch):
    """No near reference (an Earth model without one, or a scene on the
    antimeridian): the kernels take atan2, sin and cos, still as the numpy path."""
    m = DEMO.model.replace()  # a fresh cache
    m._near_reference()
    m._cache["near"] = None  # what both paths then see
    r, c, h = _hostile_points(50_000, seed=9)
    a, b = both(monkeypatch, lambda: m.localize(r, c, h, return_status=True))
    _same(a, b, 1e-12)
    ok = a[2] == 0
    p, q = both(monkeypatch, lambda: m.project(a[0][ok], a[1][ok], h[ok], return_status=True))
    _same(p, q, 1e-7)
    assert np.nanmax(np.hypot(p[0] - r[ok], p[1] - c[ok])) < 1e-6
    assert m._compiled_reference()[6] == 0.0
    for lon0, flag in ((174.0, 1.0), (175.0, 0.0), (-179.9, 0.0), (10.0, 1.0)):
        assert _compiled.reference_array({"near": (lon0, 45.0)})[6] == flag


@pytest.mark.parametrize("path", ["worldview/wv_test1.xml", "worldview/wv_test2.xml"])
def test_compiled_field_within_the_float32_rounding(path):
    """The kernel's float32 sum and numpy's (in another order) each against the plan
    summed in float64: within the rounding bound that ``bound_rad`` carries, height
    offset within ``bound_h_m``; a range of heights and one height, with and without
    the camera's linear term."""
    m = _product(path)
    f = m.correction_field
    jit = _compiled.kernels()
    rng = np.random.default_rng(4)
    n = 70_000
    (r0, r1), (c0, c1), (h0, h1) = f.box
    r = rng.uniform(r0, r1, n)
    c = rng.uniform(c0, c1, n)
    for h in (rng.uniform(0.0, 3000.0, n), np.full(n, 420.0)):
        hr = (float(h.min()), float(h.max()))
        M, C, k0, prm = f.compiled_plan(hr, with_h=True)
        x, y = (r - prm[0]) * prm[1], (c - prm[2]) * prm[3]
        t = (h - prm[4]) * prm[5]
        exact = C @ (x ** M[:, :1] * y ** M[:, 1:2] * t ** M[:, 2:3]) + k0[:, None]
        for lin in (None, (0.0, 1.3e-5)):
            want = exact.copy()
            if lin is not None:
                want[1] += lin[0] + lin[1] * c
            numpy_ = [np.empty(n) for _ in range(3)]
            got = [np.empty(n) for _ in range(3)]
            scratch = {}

            def work(k, m_, scratch=scratch):
                return scratch.setdefault((k, m_), np.empty((k, m_)))

            f.evaluate_into(r, c, h, *numpy_[:2], work, h_range=hr, lin_b=lin, out_h=numpy_[2])
            lb = np.zeros(3) if lin is None else np.array([lin[0], lin[1], 1.0])
            jit.field_eval(r, c, h, M, C, k0, prm, np.array([-np.inf, np.inf] * 3), lb, *got)
            for out in (got, numpy_):
                assert np.abs(out[0] - want[0]).max() <= f.rounding_rad
                assert np.abs(out[1] - want[1]).max() <= f.rounding_rad
                assert np.abs(out[2] - want[2]).max() <= f.rounding_h_m
            # float32 indeed (float64 would agree to ~1e-19 rad here)
            assert np.abs(got[0] - want[0]).max() > 1e-17


@pytest.mark.parametrize("n_terms", [0, 1, 3, 4, 5, 9])
@pytest.mark.parametrize("rows", [2, 3])
def test_field_kernel_against_its_formula(n_terms, rows):
    """field_eval against its definition in numpy, within its float32 rounding bound:
    monomials of any degrees (none, fewer than a group of four, a group and a tail),
    two or three rows, the points clipped to the box, the linear term on and off."""
    jit = _compiled.kernels()
    rng = np.random.default_rng(n_terms + 10 * rows)
    n = 1000  # four blocks and a part
    r, c, h = rng.uniform(-50, 1050, n), rng.uniform(-50, 2050, n), rng.uniform(-500, 4e3, n)
    M = rng.integers(0, 4, size=(n_terms, 3)).astype(np.int64)
    C = rng.normal(size=(rows, n_terms))
    k0 = rng.normal(size=rows)
    prm = np.array([500.0, 1 / 500.0, 1000.0, 1 / 1000.0, 1500.0, 1 / 2000.0])
    box = np.array([0.0, 1000.0, 0.0, 2000.0, -100.0, 3000.0])
    x = (np.clip(r, 0, 1000) - 500.0) / 500.0
    y = (np.clip(c, 0, 2000) - 1000.0) / 1000.0
    t = (np.clip(h, -100, 3000) - 1500.0) / 2000.0
    V = x[:, None] ** M[:, 0] * y[:, None] ** M[:, 1] * t[:, None] ** M[:, 2]
    want = V @ C.T + k0
    # the float32 sum's bound (CorrectionField._rounding_bound: |monomials| <= 1 in
    # the box), the constant and the linear term in float64
    tol = 2.0**-24 * (np.abs(C) * (4 * M.sum(axis=1) + n_terms)).sum(axis=1) + 1e-13
    for lin in (np.zeros(3), np.array([0.25, 1e-3, 1.0])):
        got = [np.full(n, np.nan) for _ in range(3)]
        jit.field_eval(r, c, h, M, C, k0, prm, box, lin, *got)
        wb = want[:, 1] + (lin[0] + lin[1] * c if lin[2] else 0.0)
        assert np.abs(got[0] - want[:, 0]).max() <= tol[0]
        assert np.abs(got[1] - wb).max() <= tol[1]
        if rows == 3:
            assert np.abs(got[2] - want[:, 2]).max() <= tol[2]
        else:
            assert np.isnan(got[2]).all()  # not written


def test_a_core_without_the_kernels_module_takes_the_numpy_path_quietly(monkeypatch):
    """The QGIS plugin vendors the core without ``_kernels_numba.py``: with numba
    installed there, ``kernels()`` is None, without a warning."""
    import importlib.util
    import warnings

    real = importlib.util.find_spec

    def find_spec(name, *a, **k):
        return None if name.endswith("._kernels_numba") else real(name, *a, **k)

    monkeypatch.setattr(_compiled.importlib.util, "find_spec", find_spec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _compiled._build() is None
    monkeypatch.undo()
    assert _compiled._build() is not None


@pytest.mark.parametrize(
    "path, corr",
    [(p, None) for p in PRODUCTS]
    + [
        ("worldview/wv_test1.xml", (False, False)),
        ("dimap_v2/SPOT6.XML", (True, True)),  # the field with polynomial look angles
        ("dimap_v1/spot_example1.xml", (True, True)),  # ... and with a curved line
        # the SPOT 5 line bent 20 and 1000 times more (along: 6e-5, 3e-3 rad end to
        # end): the second-order step of the column's fixed point often refused there,
        # Newton's taken
        ("dimap_v1/spot_example1.xml", "bent 6e-5"),
        ("dimap_v1/spot_example1.xml", "bent 3e-3"),
    ],
)
def test_product_project_matches_the_numpy_path(monkeypatch, path, corr):
    """A product's project by the kernels against the numpy path: over the image and
    beyond it (other cells, rows outside the platform's range), invalid inputs, the
    far side of the globe (occluded), a height outside the field's box (its exact
    corrections: the general code), on two threads.  The coordinates within 1e-7 px,
    plus twice the field's bound where the kernels sum it in float64."""
    m = _product(path)
    if isinstance(corr, str):
        cam = m.camera
        u = (np.asarray(cam.detector_cols) - 0.5 * (m.n_cols - 1)) / (0.5 * (m.n_cols - 1))
        bend = float(corr.split()[1]) * u**2
        psi = np.asarray(cam.psi_along_rad) + bend
        m = m.replace(camera=dataclasses.replace(cam, psi_along_rad=tuple(psi)))
    elif corr is not None:
        m = m.with_corrections(*corr)
    rng = np.random.default_rng(12)
    n = 150_000
    r = rng.uniform(-0.04 * m.n_rows, 1.04 * m.n_rows, n)
    c = rng.uniform(-0.04 * m.n_cols, 1.04 * m.n_cols, n)
    h = rng.uniform(-500.0, 3000.0, n)
    lon, lat = m.localize(r, c, h)
    lon[:3] = [np.nan, lon[3] + 180.0, lon[4]]
    lat[1] = -lat[1]
    h[2] = 20000.0  # outside the field's box
    lat[5:50] += rng.uniform(-3.0, 3.0, 45)  # far from the image: rows out of range
    from pbsensor.sensor.product_model import ProductModel

    general = []  # the points the kernels leave to the general code
    chunk = ProductModel._project_chunk

    def counted(self, lon_, *args):
        if len(args) < 8 or args[7] is None:
            general.append(lon_.size)
        return chunk(self, lon_, *args)

    monkeypatch.setattr(ProductModel, "_project_chunk", counted)
    a, b = both(monkeypatch, lambda: m.project(lon, lat, h, return_status=True, workers=2))
    tol = 1e-7  # px
    if isinstance(corr, str):
        # on a line bent this much the two solvers part by up to 1e-6 px on the points
        # moved 3 degrees off the image (5-49: the camera extrapolated far past its
        # ends, where the fixed point's first-order error estimate is loose); over the
        # image and its margins they agree as elsewhere
        near = (np.arange(n) >= 50) & ~np.isnan(a[0])
        assert np.abs(a[0][near] - b[0][near]).max() <= tol
        assert np.abs(a[1][near] - b[1][near]).max() <= tol
        tol = 2e-5
    field_ = m.correction_field if m.corrections.any else None
    if field_ is not None:
        tol += 2.0 * field_.bound_rad / m.pixel_angle_rad
    # with the kernels, the general code only for the few they leave (the numpy run's
    # general calls come after: the first ones are the kernels')
    assert 0 < sum(general) and general[0] < 0.02 * n
    _same(a, b, tol)
    st = a[2]
    assert st[0] == Status.INVALID_INPUT and st[1] != 0  # (out of range or occluded)
    assert (st[50:] == 0).mean() > 0.9  # (the rest: rows outside the platform)
    good = np.flatnonzero(st == 0)
    good = good[good >= 50]
    assert np.hypot(a[0][good] - r[good], a[1][good] - c[good]).max() < (
        1e-5 if isinstance(corr, str) else 1e-6
    )


CAMERAS = {
    "detector array": DetectorArrayCamera(5000, 1000.0, 2.0, -30.0, 0.01, 0.008),
    "polynomial": PolynomialLookAngles(4000, 10.0, [-0.02, 1e-5, 2e-11, 1e-15], [0.001]),
    "polynomial, curved": PolynomialLookAngles(
        4000, 0.0, [0.03, -1e-5, 3e-11], [2e-3, 1e-7, -2e-11]
    ),
    "linear": PolynomialLookAngles(4000, 0.0, [-0.02, 1e-5], [0.001]),
    "tabulated": TabulatedLookAngles(
        3000,
        np.arange(3000.0),
        0.001 + 1e-7 * np.arange(3000.0) + 1e-12 * np.arange(3000.0) ** 2,
        -0.04 + 2.5e-5 * np.arange(3000.0) + 1e-11 * np.arange(3000.0) ** 2,
    ),
    "tabulated, uneven, decreasing": TabulatedLookAngles(
        3000,
        np.concatenate([[0.0, 3.5, 10.0], np.arange(20.0, 3000.0, 7.0)]),
        np.full(429, 0.002),
        0.5 - 1e-4 * np.concatenate([[0.0, 3.5, 10.0], np.arange(20.0, 3000.0, 7.0)]),
    ),
}


@pytest.mark.parametrize("name", list(CAMERAS))
def test_camera_kernels_match_the_cameras(name):
    """The kernels' cameras (``compiled_camera``) against the cameras' own ratios and
    inverse, over the detector line and past its ends (extrapolated)."""
    from pbsensor.sensor import _kernels_numba as K

    cam = CAMERAS[name]
    kind, P, Tc = cam.compiled_camera()
    rng = np.random.default_rng(3)
    col = np.concatenate([rng.uniform(-0.3 * cam.n_cols, 1.3 * cam.n_cols, 5000), [0.0, 7.25]])
    a, b = np.empty(col.size), np.empty(col.size)
    K.camera_ratios(kind, P, Tc, col, a, b)
    wa, wb = cam.ratios(col)
    assert np.abs(a - wa).max() <= 1e-15 and np.abs(b - wb).max() <= 1e-15
    # (localize_product's camera block) also far past the ends (tangent steps beyond
    # the series: libm); a NaN column's across ratio is NaN
    far = np.concatenate([col, [-5.0 * cam.n_cols, 6.0 * cam.n_cols, np.nan]])
    a2, b2 = np.empty(far.size), np.empty(far.size)
    K.camera_ratios(kind, P, Tc, far, a2, b2)
    wa2, wb2 = cam.ratios(far)
    assert np.isnan(b2[-1]) and np.isnan(wb2[-1])
    for got, want in ((a2[:-1], wa2[:-1]), (b2[:-1], wb2[:-1])):
        assert (np.abs(got - want) <= 1e-15 * np.maximum(1.0, np.abs(want))).all()

    @numba.njit
    def invert(kind, P, Tc, b, out):
        for k in range(b.size):
            out[k] = K._cam_col(kind, P, Tc, b[k])

    got = np.empty(col.size)
    invert(kind, P, Tc, wb, got)
    assert np.abs(got - cam.col_of_across(wb)).max() <= 1e-9
    assert np.abs(got - col).max() <= 1e-8


@pytest.mark.parametrize(
    "path, degree", [("worldview/wv_test1.xml", 2), ("dimap_v1/spot_example1.xml", 3)]
)
def test_project_ground_and_first_guess(path, degree):
    """project_ground's points and normals against WGS84Earth's, its first guesses
    against the initial projection's (the column's whole polynomial; quadratics on
    WorldView, cubics on the long SPOT 5 strip)."""
    m = _product(path)
    assert m.initial_projection.degree == degree
    jit = _compiled.kernels()
    rng = np.random.default_rng(5)
    n = 20_000
    r = rng.uniform(0, m.n_rows - 1, n)
    c = rng.uniform(0, m.n_cols - 1, n)
    h = rng.uniform(-100.0, 3000.0, n)
    lon, lat = m.localize(r, c, h)
    lon[:100] += 20.0  # beyond the wide series: libm
    lon[100:200] += 9.0  # beyond the near series: the wide one
    G, r0, c0 = np.empty((6, n)), np.empty(n), np.empty(n)
    earth = m.earth
    p0 = m.initial_projection
    jit.project_ground(
        lon, lat, h, earth.semi_major_axis_m, earth.e2, m._compiled_reference(),
        p0.compiled_params(), *G, r0, c0,
    )  # fmt: skip
    up = np.empty((3, n))
    X = earth.to_cartesian(lon, lat, h, normal_out=up)
    assert np.abs(G[:3] - X).max() < 1e-6  # m
    assert np.abs(G[3:] - up).max() < 1e-14
    wr, wc = p0.row_col(lon, lat, h)
    assert np.abs(r0 - wr).max() < 1e-8 and np.abs(c0 - wc).max() < 1e-8


def test_wide_series_against_libm():
    """The longitude's wide series (a segment of up to 2 WIDE of longitude without
    libm) to an ulp of libm over their whole range, and their flags at the edge."""
    from pbsensor.sensor import _kernels_numba as K

    d = np.linspace(-K.WIDE, K.WIDE, 2001)
    s = np.array([K._sin_cos_wide(v) for v in d])
    assert np.abs(s[:, 0] - np.sin(d)).max() <= 2.8e-17  # an ulp of 0.25
    assert np.abs(s[:, 1] - np.cos(d)).max() <= 1.2e-16
    assert np.abs(np.array([K._atan_wide(v) for v in d]) - np.arctan(d)).max() <= 2.8e-17
    # the angle of (x, y) from a reference: within WIDE of it (in tangent) or flagged
    a0 = 37.0
    c0, s0 = np.cos(np.radians(a0)), np.sin(np.radians(a0))
    for off_deg, ok in ((0.0, 1.0), (-9.0, 1.0), (13.9, 1.0), (14.5, 0.0), (-170.0, 0.0)):
        x, y = np.cos(np.radians(a0 + off_deg)) * 7e6, np.sin(np.radians(a0 + off_deg)) * 7e6
        u, v = K._turn(y, x, c0, s0)  # (localize_product's two parts)
        got, flag = K._wide_from(u, v, v / u, a0)
        assert flag == ok
        if ok:
            assert abs(got - (a0 + off_deg)) < 1e-13


def test_every_kernel_compiles():
    """The kernels compile on their first call (``_Lazy``): each of them compiles (or
    loads from numba's cache) here, those no other test calls too."""
    from pbsensor.sensor import _kernels_numba as K

    lazy = [v for v in vars(K).values() if isinstance(v, K._Lazy)]
    assert {"localize_product", "project_wgs84_tab", "project_update_poly"} <= {
        k.__name__ for k in lazy
    }
    for k in lazy:
        assert callable(k.compiled())


def test_a_small_call_does_not_load_numba():
    """Fewer than MIN_POINTS points: the numpy path, without importing numba (in a
    fresh process: ~1 s saved on a one-point call); a large call loads the kernels,
    and every call takes them then."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, pbsensor\n"
        "from pbsensor.sensor import _compiled\n"
        "m = pbsensor.load_scene('demo').model\n"
        "m.localize(100.0, 200.0, 0.0); m.project(10.0, 20.0, 0.0)\n"
        "assert 'numba' not in sys.modules, 'a one-point call loaded numba'\n"
        "n = _compiled.MIN_POINTS\n"
        "m.localize(np.full(n, 100.0), np.full(n, 200.0), 0.0)\n"
        "assert 'numba' in sys.modules and m._kernels(1) is not None\n"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != _compiled.ENV_VAR}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
