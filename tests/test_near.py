"""The near-reference fast paths of the sphere (pbsensor.geodesy._near): short series
from a scene centre instead of arctan2/sin/cos per point, checked against numpy's own
functions, including the fallbacks (far points, NaN, a reference near the antimeridian)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pbsensor
from pbsensor.geodesy import _near
from pbsensor.geodesy._near import (
    MAX_OFFSET_RAD,
    atan_small,
    sincos_small,
    small_bound,
    tan_small,
)

CASES = [(-149.5, -0.3, 0.3), (10.0, 70.0, 2.5), (0.0, 89.5, 0.4), (30.0, -89.9, 0.05)]


def test_series_against_numpy():
    t = np.linspace(-MAX_OFFSET_RAD, MAX_OFFSET_RAD, 100_001)
    u = np.empty_like(t)
    a, s, c = np.empty_like(t), np.empty_like(t), np.empty_like(t)
    np.testing.assert_allclose(atan_small(t, a, u), np.arctan(t), rtol=4e-16, atol=1e-300)
    np.testing.assert_allclose(tan_small(t, a, u), np.tan(t), rtol=4e-16, atol=1e-300)
    sincos_small(t, s, c, u)
    np.testing.assert_allclose(s, np.sin(t), rtol=4e-16, atol=1e-300)
    np.testing.assert_allclose(c, np.cos(t), rtol=3e-16)


@pytest.mark.parametrize("bound", [MAX_OFFSET_RAD, 1e-2, 5e-3, 1e-4, 1e-7, 1e-12, 0.0])
def test_series_cut_to_the_bound_stay_exact(bound):
    # points spread up to the bound, its ends included: the shortened series (fewer
    # terms for a smaller bound) against numpy's functions, to the last bits
    t = np.linspace(-bound, bound, 20_001)
    assert small_bound(t) == bound
    u = np.empty_like(t)
    a, s, c = np.empty_like(t), np.empty_like(t), np.empty_like(t)
    np.testing.assert_allclose(atan_small(t, a, u, bound), np.arctan(t), rtol=4e-16, atol=1e-300)
    np.testing.assert_allclose(tan_small(t, a, u, bound), np.tan(t), rtol=4e-16, atol=1e-300)
    sincos_small(t, s, c, u, bound)
    np.testing.assert_allclose(s, np.sin(t), rtol=4e-16, atol=1e-300)
    np.testing.assert_allclose(c, np.cos(t), rtol=3e-16)
    n_atan = _near._terms(_near._ATAN, bound, 1)
    assert 1 <= n_atan <= len(_near._ATAN)
    if bound <= 5e-3:  # a scene's offsets: the series is shorter than the full one
        assert n_atan < len(_near._ATAN) and _near._terms(_near._COS, bound, 0) < len(_near._COS)
        assert _near._terms(_near._TAN, bound, 1) < len(_near._TAN)


def test_small_bound_refuses_far_and_nan():
    assert small_bound(np.array([0.01, -0.02])) == 0.02
    assert small_bound(np.array([0.01, 2 * MAX_OFFSET_RAD])) is None
    assert small_bound(np.array([0.01, np.nan])) is None
    assert small_bound(np.array([])) == 0.0


@pytest.mark.parametrize(
    "lon0, lat0, span",
    CASES
    + [(179.5, 0.0, 0.4), (0.0, 0.0, 20.0)]
    + [(-82.75, -78.1, (8.5, 1.4)), (175.0, -78.1, (8.5, 1.4)), (10.0, 40.0, (0.3, 5.0))],
)
def test_sphere_near_paths_match_the_direct_ones(lon0, lat0, span):
    """(``span``: of both angles, or (longitude, latitude): one offset beyond the
    series and the other within, each angle its own way.)"""
    e = pbsensor.SphericalEarth()
    rng = np.random.default_rng(1)
    n = 20_000
    sx, sy = span if isinstance(span, tuple) else (span, span)
    lon = (lon0 + rng.uniform(-sx, sx, n) + 180.0) % 360.0 - 180.0
    lat = np.clip(lat0 + rng.uniform(-sy, sy, n), -90.0, 90.0)
    h = rng.uniform(-500.0, 9000.0, n)
    ref = e.to_cartesian(lon, lat, h)
    out = [np.empty(n) for _ in range(3)]
    e.to_cartesian_near(lon, lat, h, lon0, lat0, out=out, work=[np.empty(n) for _ in range(7)])
    assert max(np.abs(out[k] - ref[k]).max() for k in range(3)) < 1e-8  # m
    lo, la = e.surface_lonlat_deg(ref, h)
    o = (np.empty(n), np.empty(n))
    e.surface_lonlat_deg_near(ref, h, lon0, lat0, out=o, work=[np.empty(n) for _ in range(4)])
    assert np.abs(o[0] - lo).max() < 1e-12 and np.abs(o[1] - la).max() < 1e-12
    assert o[0].max() <= 180.0 and o[0].min() > -180.0


def test_nan_points_fall_back():
    e = pbsensor.SphericalEarth()
    lon = np.array([10.0, np.nan, 10.1])
    lat = np.array([5.0, 5.0, np.nan])
    out = [np.empty(3) for _ in range(3)]
    e.to_cartesian_near(lon, lat, 0.0, 10.0, 5.0, out=out, work=[np.empty(3) for _ in range(7)])
    ref = e.to_cartesian(lon, lat, 0.0)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
    np.testing.assert_allclose(np.asarray(out)[:, 0], ref[:, 0], rtol=1e-15)


def test_model_uses_the_scene_centre_and_stays_exact(demo):
    m = demo.model
    lon, lat = m.localize([0.0, demo.n_rows / 2], [0.0, demo.n_cols / 2])
    near = m._near_reference()
    assert near is not None
    assert math.isclose(near[0], lon[1], abs_tol=1e-3) and math.isclose(
        near[1], lat[1], abs_tol=1e-3
    )
    # the direct evaluation of the same ray, through the exact (slow) path
    S, u = m.ray(np.array([0.0, 1234.5]), np.array([0.0, 20000.0]))
    X, _ = m.earth.intersect(S.T, u.T, 0.0)
    lo, la = m.earth.surface_lonlat_deg(X, 0.0)
    l2, b2 = m.localize([0.0, 1234.5], [0.0, 20000.0])
    np.testing.assert_allclose(l2, lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b2, la, rtol=0, atol=1e-12)


def test_lon_offset_deg_into_is_the_wrapped_difference():
    from pbsensor.geodesy.lon import lon_offset_deg_into, wrap_lon_deg

    rng = np.random.default_rng(4)
    lon = np.concatenate([rng.uniform(-720.0, 720.0, 5000), [179.999, -179.999, 0.0]])
    center = 170.0
    out, tmp = np.empty_like(lon), np.empty_like(lon)
    got = lon_offset_deg_into(lon, center, out, tmp)
    assert got is out
    want = wrap_lon_deg(lon - center)
    # the same angle; only an exact half turn may differ in sign
    d = np.abs(got - want)
    assert np.all((d < 1e-9) | (np.abs(d - 360.0) < 1e-9))
    assert np.all(np.abs(got) <= 180.0)
