"""The tabulated ray corrections (CorrectionField) against the exact closed forms.

Truth: the same model evaluating velocity aberration and refraction exactly at every
point (``with_exact_corrections``), on the four WorldView fixtures, over the image with
margins, its corners, heights -1 to 10 km and points outside the field's box (which take
the exact path).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from _shared import SHARED

import pbsensor
from pbsensor.readers.worldview import read_worldview
from pbsensor.sensor.corrections import CorrectionField

WV = SHARED / "data" / "real_metadata" / "worldview"
FIXTURES = ["wv_test1.xml", "wv_test2.xml", "wv_mvp_1.xml", "wv_mvp_2.xml"]


@functools.lru_cache(maxsize=None)
def _model(name):
    return read_worldview(WV / name).model


def _points(m, n=6000, seed=3):
    """Random points over the image and its margins, the corners and edge midpoints of
    the image and of the field's box, at heights across (and beyond) its range."""
    rng = np.random.default_rng(seed)
    (r0, r1), (c0, c1), (h0, h1) = m.correction_field.box
    rows = [rng.uniform(r0, r1, n)]
    cols = [rng.uniform(c0, c1, n)]
    hs = [rng.uniform(h0, h1, n)]
    for rr, cc in (((0.0, m.n_rows - 1.0), (0.0, m.n_cols - 1.0)), ((r0, r1), (c0, c1))):
        q = np.array([0.0, 0.5, 1.0])
        R, C, H = np.meshgrid(
            rr[0] + q * (rr[1] - rr[0]), cc[0] + q * (cc[1] - cc[0]), [h0, 0.0, 500.0, h1]
        )
        rows.append(R.ravel())
        cols.append(C.ravel())
        hs.append(H.ravel())
    # outside the box: heights beyond it, rows and columns beyond the margins
    rows.append(np.array([100.0, 100.0, r1 + 50.0, 100.0, r0 - 30.0]))
    cols.append(np.array([100.0, 200.0, 300.0, c1 + 40.0, c0 - 40.0]))
    hs.append(np.array([h0 - 800.0, h1 + 2000.0, 100.0, 100.0, 100.0]))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(hs)


@pytest.mark.parametrize("name", FIXTURES)
def test_field_matches_exact_corrections(name):
    m = _model(name)
    assert m.corrections.aberration and m.corrections.refraction
    field = m.correction_field
    assert isinstance(field, CorrectionField)
    px = m.pixel_angle_rad
    assert 1e-7 < px < 1e-5  # WorldView: ~0.6 µrad
    assert field.error_rad <= 1e-5 * px  # the build-time check of the stated bound
    exact = m.with_exact_corrections()
    assert exact.correction_field is None
    row, col, h = _points(m)
    lon, lat, st = m.localize(row, col, h, return_status=True)
    lon_e, lat_e, st_e = exact.localize(row, col, h, return_status=True)
    assert np.array_equal(st, st_e)
    ok = st == 0
    assert ok.mean() > 0.99
    # the field's ground points, projected by the exact model: <= 1e-4 px
    r2, c2, st2 = exact.project(lon[ok], lat[ok], h[ok], return_status=True)
    assert (st2 == 0).all()
    assert np.hypot(r2 - row[ok], c2 - col[ok]).max() <= 1e-4
    # project with the field vs the exact project of the same ground points
    rf, cf, stf = m.project(lon_e, lat_e, h, return_status=True)
    re_, ce, ste = exact.project(lon_e, lat_e, h, return_status=True)
    assert np.array_equal(stf, ste)
    good = ste == 0
    assert np.hypot(rf[good] - re_[good], cf[good] - ce[good]).max() <= 1e-4
    # the field's own round trip (except on the box's row and column faces, where
    # the field hands over to the exact formulas: a step of ~1e-5 px there)
    rr, cc, st3 = m.project(lon, lat, h, return_status=True)
    assert np.array_equal(st3[ok], st[ok])
    (r0, r1), (c0, c1), _ = field.box
    face = (np.minimum(np.abs(row - r0), np.abs(row - r1)) < 1e-3) | (
        np.minimum(np.abs(col - c0), np.abs(col - c1)) < 1e-3
    )
    sel = ok & ~face
    assert np.hypot(rr[sel] - row[sel], cc[sel] - col[sel]).max() <= 1e-6
    assert np.hypot(rr[ok] - row[ok], cc[ok] - col[ok]).max() <= 1e-4
    # points outside the box take the exact path: identical results
    out = ~field.inside(row, col, h)
    assert out.sum() >= 5
    assert np.array_equal(lon[out], lon_e[out], equal_nan=True)
    assert np.array_equal(lat[out], lat_e[out], equal_nan=True)
    # ... also when a call has no point inside it (heights above the box)
    hi = np.full(4, field.box[2][1] + 2000.0)
    got = m.localize(row[:4], col[:4], hi, return_status=True)
    want = exact.localize(row[:4], col[:4], hi, return_status=True)
    for a, b in zip(got, want):
        assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("name", FIXTURES)
def test_float32_evaluation_within_its_rounding_bound(name):
    """evaluate_into sums the monomials in float32: against the float64 evaluation of
    every term (``reduce=False``) it may differ by what the plan drops (slack_rad)
    plus the float32 rounding (rounding_rad), at one height, over a range and with a
    coarser budget; ``lin_b`` (the camera's 1e-2 rad ratio) is added exactly."""
    m = _model(name)
    f = m.correction_field
    rng = np.random.default_rng(8)
    (r0, r1), (c0, c1), (h0, h1) = f.box
    n = 40_000
    r, c = rng.uniform(r0, r1, n), rng.uniform(c0, c1, n)
    work = lambda k, m: np.empty((k, m))  # noqa: E731
    oa, ob = np.empty(n), np.empty(n)
    for h, slack in [(750.0, None), (rng.uniform(h0, h1, n), None), (rng.uniform(0, 1e3, n), 1e-9)]:
        fa, fb = f(r, c, h, reduce=False)
        f.evaluate_into(r, c, h, oa, ob, work, slack=slack)
        allowed = (f.slack_rad if slack is None else slack) + f.rounding_rad
        assert max(np.abs(oa - fa).max(), np.abs(ob - fb).max()) <= allowed
    assert 0 < f.rounding_rad and f.bound_rad <= 1e-5 * m.pixel_angle_rad
    b0, b1 = 1e-3, 7e-6
    f.evaluate_into(r, c, 750.0, oa, ob, work, lin_b=(b0, b1))
    fa, fb = f(r, c, 750.0, reduce=False)
    assert np.abs(ob - (fb + b0 + b1 * c)).max() <= f.slack_rad + f.rounding_rad + 1e-17


@pytest.mark.parametrize("name", FIXTURES)
def test_height_offset_against_the_exact_intersection(name):
    """The field's third polynomial, the raised ellipsoid's height offset dh (m),
    against the exact one: the exact corrected ray's point at geodetic height h (the
    intersection's height step or Newton), whose raised height is found by Newton on
    the quadric's equation; within bound_h_m (<= 1e-7 m), in float32 and in float64."""
    m = _model(name)
    f = m.correction_field
    assert f.has_height and f.bound_h_m <= 1e-7
    rng = np.random.default_rng(12)
    (r0, r1), (c0, c1), (h0, h1) = f.box
    n = 3000
    r, c, h = rng.uniform(r0, r1, n), rng.uniform(c0, c1, n), rng.uniform(h0, h1, n)
    da, db, dh = m._field_targets(r, c, h)
    assert 1e-3 < np.abs(dh).max() < 0.05  # mm per km of height
    _, _, fh = f(r, c, h, with_h=True)
    assert np.abs(fh - dh).max() <= f.bound_h_m
    _, _, fh64 = f(r, c, h, reduce=False, with_h=True)
    assert np.abs(fh64 - dh).max() <= f.error_h_m * 1.5 + 1e-12
    assert f.n_terms == len(f.terms_a) + len(f.terms_b) + len(f.terms_h)
    with pytest.raises(ValueError, match="no height offset"):
        CorrectionField(f.box, f.terms_a, f.terms_b)(r, c, h, with_h=True)


def test_field_constant_height_same_as_varying():
    m = _model("wv_test1.xml")
    f = m.correction_field
    rng = np.random.default_rng(4)
    r = rng.uniform(0, m.n_rows - 1, 500)
    c = rng.uniform(0, m.n_cols - 1, 500)
    a1, b1 = f(r, c, 750.0)
    a2, b2 = f(r, c, np.full(500, 750.0) + np.where(np.arange(500) == 0, 1e-9, 0.0))
    assert np.abs(a1 - a2).max() < 1e-15 and np.abs(b1 - b2).max() < 1e-15
    ea, eb = m._field_target(r, c, np.full(500, 750.0))
    assert np.abs(a1 - ea).max() <= f.error_rad * 1.5 + 1e-16
    # the Lipschitz bound holds for a finite difference
    lr, lc = f.lipschitz()
    a3, _ = f(r + 10.0, c, 750.0)
    assert (np.abs(a3 - a1) <= 10.0 * lr * (1 + 1e-9)).all()


def test_field_fit_recovers_a_polynomial():
    # an exact polynomial of the field's degrees is reproduced to rounding
    box = ((0.0, 1000.0), (-50.0, 2000.0), (-500.0, 3000.0))

    def poly(r, c, h):
        x = (2 * r - 1000.0) / 1000.0
        y = (2 * c - 1950.0) / 2050.0
        z = (2 * h - 2500.0) / 3500.0
        return 1e-5 + 2e-7 * x * y - 3e-8 * z**3 + 1e-9 * x * x * z, -4e-6 + 5e-8 * y * y * z

    f = CorrectionField.fit(poly, box, (2, 2, 3), 1e-16)
    assert f.error_rad < 1e-18
    assert len(f.terms_a) == 4 and len(f.terms_b) == 2


@pytest.mark.parametrize(
    "path", ["dimap_v2/SPOT6.XML", "dimap_v1/spot_example1.xml"], ids=["spot6", "spot5"]
)
def test_field_on_dimap_products_with_corrections_switched_on(path):
    # off by default for DIMAP; switched on, the field covers them too (polynomial and
    # tabulated look angles, box rows clipped inside the data span)
    p = SHARED / "data" / "real_metadata" / path
    off = pbsensor.read_product(p).model
    assert not off.corrections.any and off.correction_field is None
    m = pbsensor.read_product(p, aberration=True, refraction=True).model
    field = m.correction_field
    assert field is not None and field.bound_rad <= 1e-5 * m.pixel_angle_rad
    exact = m.with_exact_corrections()
    rng = np.random.default_rng(11)
    n = 5000
    r = rng.uniform(-50, m.n_rows + 50, n)
    c = rng.uniform(-50, m.n_cols + 50, n)
    h = rng.uniform(-500, 4000, n)
    lon, lat, st = m.localize(r, c, h, return_status=True)
    lon_e, lat_e, st_e = exact.localize(r, c, h, return_status=True)
    assert np.array_equal(st, st_e)
    ok = st == 0
    r2, c2 = exact.project(lon[ok], lat[ok], h[ok])
    assert np.hypot(r2 - r[ok], c2 - c[ok]).max() <= 1e-4
    r3, c3, st3 = m.project(lon_e, lat_e, h, return_status=True)
    r4, c4, st4 = exact.project(lon_e, lat_e, h, return_status=True)
    assert np.array_equal(st3, st4)
    good = st4 == 0
    assert np.hypot(r3[good] - r4[good], c3[good] - c4[good]).max() <= 1e-4
