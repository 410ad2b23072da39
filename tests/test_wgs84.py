"""WGS84Earth: geodetic conversion vs pyproj, ray/ellipsoid intersection, Popescu errata."""

import json

import numpy as np
import pytest
from pyproj import Transformer as ProjTransformer

import pbsensor
from pbsensor.enums import Status
from pbsensor.geodesy.wgs84 import WGS84Earth, geodetic_from_cartesian, popescu_latitude_deg
from pbsensor.sensor.product_model import _raised_height

E = WGS84Earth()


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(7)
    n = 20000
    return (
        rng.uniform(-180, 180, n),
        np.degrees(np.arcsin(rng.uniform(-1, 1, n))),
        rng.uniform(-1.0e4, 1.0e5, n),
    )


def test_to_cartesian_matches_pyproj(points):
    lon, lat, h = points
    tr = ProjTransformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    Xp = np.array(tr.transform(lon, lat, h))
    assert np.abs(E.to_cartesian(lon, lat, h) - Xp).max() < 1e-6


def test_geodetic_agrees_with_pyproj_to_1e9_degree(points):
    lon, lat, h = points
    X = E.to_cartesian(lon, lat, h)
    tr = ProjTransformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    plon, plat, ph = tr.transform(X[0], X[1], X[2])
    glon, glat, gh = E.to_geodetic(X)
    assert np.abs(glat - plat).max() < 1e-9
    assert np.abs(((glon - plon) + 180) % 360 - 180).max() < 1e-9
    assert np.abs(gh - ph).max() < 1e-3  # PROJ drifts ~1e-4 m at 100 km; we are exact
    # and our routine is exact against the closed-form forward conversion
    assert np.abs(glat - lat).max() < 1e-12
    assert np.abs(gh - h).max() < 1e-7
    qlon, qlat, qh = E.to_geodetic_pyproj(X)
    assert np.abs(qlat - plat).max() < 1e-12


def test_popescu_closing_formula_is_only_approximate():
    lat = np.array([10.0, 30.0, 45.0, 60.0, 80.0])
    X = E.to_cartesian(0.0, lat, 0.0)
    printed = popescu_latitude_deg(X)
    err = np.abs(printed - lat)
    assert err.max() > 0.08  # about 0.09 degree (10 km) at mid-latitudes
    # the corrected surface relation tan B = Z / ((1 - e^2) U) is exact
    U = np.hypot(X[0], X[1])
    fixed = np.degrees(np.arctan2(X[2], (1 - E.e2) * U))
    assert np.abs(fixed - lat).max() < 1e-9
    lon2, lat2 = E.surface_lonlat_deg(X, 0.0)
    assert np.abs(lat2 - lat).max() < 1e-9


def test_constants():
    assert E.semi_minor_axis_m == pytest.approx(6356752.314245, abs=1e-6)
    assert E.e2 == pytest.approx(6.69437999014e-3, rel=1e-11)


def _rays_to(target, S):
    d = target - S
    return d / np.linalg.norm(d, axis=0)


@pytest.mark.parametrize("h", [0.0, 1500.0, -400.0, 8848.0])
def test_intersect_recovers_the_target(h):
    rng = np.random.default_rng(3)
    n = 500
    lon = rng.uniform(-180, 180, n)
    lat = rng.uniform(-80, 80, n)
    target = E.to_cartesian(lon, lat, h)
    up = E.up(target)
    # satellites 700 km above, within 20 degrees of the vertical of each target
    tilt = rng.normal(0, 0.15, (3, n))
    dirs = up + tilt - (tilt * up).sum(0) * up
    dirs /= np.linalg.norm(dirs, axis=0)
    S = target + 7.0e5 * dirs
    X, st = E.intersect(S, _rays_to(target, S), h)
    assert (st == Status.OK).all()
    assert np.linalg.norm(X - target, axis=0).max() < 1e-4
    assert np.abs(E.to_geodetic(X)[2] - h).max() < 1e-4
    if h == 0.0:  # Popescu's quadratic: exactly on the ellipsoid
        a, b = E.semi_major_axis_m, E.semi_minor_axis_m
        q = (X[0] ** 2 + X[1] ** 2) / a**2 + X[2] ** 2 / b**2
        assert np.abs(q - 1).max() < 1e-14


def test_intersect_first_hit_missed_and_behind():
    S = np.array([[8.0e6, 8.0e6, 8.0e6], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    d = np.array([[-1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    X, st = E.intersect(S, d, np.array([0.0, 0.0, 0.0]))
    assert X[0, 0] == pytest.approx(E.semi_major_axis_m)  # near side, not the far side
    assert st.tolist() == [Status.OK, Status.MISSED_EARTH, Status.BEHIND_SENSOR]
    assert np.isnan(X[:, 1:]).all()
    X, st = E.intersect(S, d, np.array([100.0, 100.0, 100.0]))
    assert st.tolist() == [Status.OK, Status.MISSED_EARTH, Status.BEHIND_SENSOR]
    assert X[0, 0] == pytest.approx(E.semi_major_axis_m + 100.0, abs=1e-6)


def test_out_buffers_like_the_sphere():
    S = [np.array([8.0e6]), np.array([0.0]), np.array([1.0e5])]
    d = [np.array([-1.0]), np.array([0.0]), np.array([0.0])]
    X, st = E.intersect(S, d, np.array([200.0]), out=S)
    assert X is S and st[0] == 0
    out = (np.empty(1), np.empty(1))
    res = E.surface_lonlat_deg(np.array(S), np.array([200.0]), out=out)
    assert res is out and np.isfinite(out[1]).all()
    buf = [np.empty(2) for _ in range(3)]
    E.to_cartesian(np.array([1.0, 2.0]), np.array([3.0, 4.0]), 0.0, out=buf)
    assert np.allclose(np.array(buf), E.to_cartesian([1.0, 2.0], [3.0, 4.0], 0.0))


def test_up_is_the_ellipsoid_normal():
    X = E.to_cartesian(np.array([10.0, -70.0]), np.array([45.0, -30.0]), 0.0)
    a, b = E.semi_major_axis_m, E.semi_minor_axis_m
    g = np.stack([X[0] / a**2, X[1] / a**2, X[2] / b**2])
    g /= np.linalg.norm(g, axis=0)
    assert np.abs(E.up(X) - g).max() < 1e-14
    e_, n_, u_ = E.enu_basis(np.array([10.0, -70.0]), np.array([45.0, -30.0]))
    assert np.abs(u_ - g).max() < 1e-14


def test_distance_matches_geod():
    from pyproj import Geod

    d = E.distance_m(2.0, 48.0, 2.1, 48.1)
    assert d == pytest.approx(Geod(ellps="WGS84").inv(2.0, 48.0, 2.1, 48.1)[2], abs=1e-6)
    assert E.distance_m(2.0, 48.0, 2.1, 48.1, 1000.0) > d


def test_model_and_transformer_on_wgs84(demo):
    m = demo.model.replace(earth=WGS84Earth())
    rng = np.random.default_rng(0)
    r = rng.uniform(0, m.n_rows - 1, 2000)
    c = rng.uniform(0, m.instrument.n_cols - 1, 2000)
    h = rng.uniform(-100, 3000, 2000)
    lon, lat, st = m.localize(r, c, h, return_status=True)
    assert (st == 0).all()
    r2, c2 = m.project(lon, lat, h)
    assert np.abs(r2 - r).max() < 1e-4 and np.abs(c2 - c).max() < 1e-4
    tr = pbsensor.Transformer.from_model(m)
    x, y, z, ok = tr.transform(c + 0.5, r + 0.5, h)
    assert ok.all()
    x2, y2, _, ok2 = tr.transform(x, y, z, direction="inverse")
    assert np.abs(x2 - c - 0.5).max() < 1e-4 and np.abs(y2 - r - 0.5).max() < 1e-4
    # the ray really ends on the surface at height h (pyproj check)
    X = E.to_cartesian(lon, lat, h)
    S, u = m.ray(r, c)
    off = np.cross(X.T - S, u)
    assert np.linalg.norm(off, axis=1).max() < 1e-3


def test_scene_round_trip_and_errors(tmp_path):
    doc = pbsensor.io.scene.scene_to_dict(pbsensor.load_scene("demo"))
    doc["earth"] = {"model": "wgs84"}
    sc = pbsensor.io.scene.scene_from_dict(doc)
    assert sc.model.earth == WGS84Earth()
    pbsensor.save_scene(sc, tmp_path / "s.json")
    back = pbsensor.load_scene(tmp_path / "s.json")
    assert back.model.earth == sc.model.earth
    assert json.loads((tmp_path / "s.json").read_text())["earth"]["model"] == "wgs84"
    doc["earth"] = {"model": "wgs84", "inverse_flattening": -3}
    with pytest.raises(pbsensor.SceneError, match="earth.inverse_flattening"):
        pbsensor.io.scene.scene_from_dict(doc, path="x.json")
    doc["earth"] = {"model": "wgs84", "radius_m": 1}
    with pytest.raises(pbsensor.SceneError, match="earth.radius_m"):
        pbsensor.io.scene.scene_from_dict(doc, path="x.json")


def test_geodetic_helper_doc():
    X = E.to_cartesian(10.0, 45.0, 1000.0)
    lon, lat, h = geodetic_from_cartesian(X, E.semi_major_axis_m, E.e2)
    assert np.degrees(lat) == pytest.approx(45.0, abs=1e-12)


@pytest.mark.parametrize(
    "h, tilt_sigma", [(3000.0, 0.6), (-450.0, 0.8), (2.0e4, 0.4), (9000.0, 1.2)]
)
def test_intersect_oblique_rays_and_high_surfaces(h, tilt_sigma):
    """Oblique rays (up to ~70° incidence) and a surface 20 km up (the refined-latitude
    path): the Newton stop by its quadratic error bound still lands within 1e-4 m."""
    rng = np.random.default_rng(11)
    n = 2000
    lon = rng.uniform(-180, 180, n)
    lat = rng.uniform(-85, 85, n)
    target = E.to_cartesian(lon, lat, h)
    up = E.up(target)
    tilt = rng.normal(0, tilt_sigma, (3, n))
    dirs = up + tilt - (tilt * up).sum(0) * up
    dirs /= np.linalg.norm(dirs, axis=0)
    keep = (dirs * up).sum(0) > np.cos(np.radians(70.0))
    S = target[:, keep] + 7.0e5 * dirs[:, keep]
    X, st = E.intersect(S, _rays_to(target[:, keep], S), h)
    assert (st == Status.OK).all()
    assert np.linalg.norm(X - target[:, keep], axis=0).max() < 1e-4
    assert np.abs(E.to_geodetic_pyproj(X)[2] - h).max() < 1e-4


# -- exactness of the closed-form kernels against an extended-precision reference ------

LD = np.longdouble
_A = LD(E.semi_major_axis_m)
_F = 1 / LD(E.inverse_flattening)
_E2 = _F * (2 - _F)


def _ld_geodetic(X):
    """(lon, lat) radians and h of X in extended precision (fixed point to convergence)."""
    x, y, z = (np.asarray(v, dtype=LD) for v in X)
    p = np.sqrt(x * x + y * y)
    lat = np.arctan2(z, p * (1 - _E2))
    for _ in range(8):
        s = np.sin(lat)
        N = _A / np.sqrt(1 - _E2 * s * s)
        h = p * np.cos(lat) + z * s - N * (1 - _E2 * s * s)
        lat = np.arctan2(z, p * (1 - _E2 * N / (N + h)))
    s = np.sin(lat)
    h = p * np.cos(lat) + z * s - _A * np.sqrt(1 - _E2 * s * s)
    return np.arctan2(y, x), lat, h


def _ld_cartesian(lon_deg, lat_deg, h):
    lon = np.radians(np.asarray(lon_deg, dtype=LD))
    lat = np.radians(np.asarray(lat_deg, dtype=LD))
    h = np.asarray(h, dtype=LD)
    s = np.sin(lat)
    N = _A / np.sqrt(1 - _E2 * s * s)
    rc = (N + h) * np.cos(lat)
    return np.array([rc * np.cos(lon), rc * np.sin(lon), (N * (1 - _E2) + h) * s])


def _ld_intersect(S, d, h, u):
    """Newton on the ray parameter in extended precision, from ``u``."""
    S, d, u, h = (np.asarray(v, dtype=LD) for v in (S, d, u, h))
    for _ in range(6):
        lon, lat, hg = _ld_geodetic(S + u * d)
        n = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
        u = u - (hg - h) / (n * d).sum(0)
    return S + u * d


def _oblique_rays(rng, lat, h, max_inc_deg=75.0, sigma=0.8):
    n = lat.size
    lon = rng.uniform(-180, 180, n)
    T = _ld_cartesian(lon, lat, h)
    up = E.up(T.astype(float))
    tilt = rng.normal(0, sigma, (3, n))
    dirs = up + tilt - (tilt * up).sum(0) * up
    dirs /= np.linalg.norm(dirs, axis=0)
    keep = (dirs * up).sum(0) > np.cos(np.radians(max_inc_deg))
    S = (T[:, keep] + LD(7.0e5) * dirs[:, keep].astype(LD)).astype(float)
    dd = T[:, keep] - S.astype(LD)
    return S, (dd / np.sqrt((dd * dd).sum(0))).astype(float), np.asarray(h)[keep]


@pytest.mark.parametrize("H", [-12.0e3, -450.0, 0.0, 300.0, 8848.0, 12.5e3, 2.0e4, 1.0e5])
@pytest.mark.parametrize("polar", [False, True])
def test_intersect_and_latitude_exact_in_extended_precision(H, polar):
    """Up to 75° incidence, heights -12..100 km, all latitudes and the last 0.1° around
    the poles: the intersection's geodetic height is h to the float64 floor of the ray
    evaluation (~3e-9 m: S + u d with |S| ~ 7e6 m), the point is the exact intersection
    (along the ray, amplified by 1/cos(incidence)) and its latitude and longitude
    are exact to 1e-12 degree."""
    rng = np.random.default_rng(int(abs(H)) + polar)
    n = 6000
    if polar:
        lat = rng.choice([-1.0, 1.0], n) * rng.uniform(89.9, 90.0, n)
    else:
        lat = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    h = np.full(n, H) if H in (0.0, 8848.0) else H * rng.uniform(0.5, 1.0, n)
    S, d, h = _oblique_rays(rng, lat, h)
    X, st = E.intersect(S, d, h)
    assert (st == Status.OK).all()
    lon_r, lat_r, h_r = _ld_geodetic(X)
    assert np.abs((h_r - h).astype(float)).max() < 5e-9
    u = np.sqrt(((X - S) ** 2).sum(0))
    Xr = _ld_intersect(S, d, h, u)
    assert np.sqrt(((X - Xr) ** 2).sum(0)).astype(float).max() < 2e-8
    lon, lat2 = E.surface_lonlat_deg(X, h)
    assert np.abs(lat2 - np.degrees(lat_r).astype(float)).max() < 1e-12
    dl = (lon - np.degrees(lon_r).astype(float) + 180.0) % 360.0 - 180.0
    assert np.abs(dl).max() < 1e-12
    # pyproj: the same to its own accuracy (PROJ's inverse drifts with height)
    plon, plat, _ = E.to_geodetic_pyproj(X)
    tol = 5e-11 if abs(H) <= 12.5e3 else 1e-9
    assert np.abs(lat2 - plat).max() < tol
    assert np.abs((lon - plon + 180.0) % 360.0 - 180.0).max() < 1e-12


def test_intersect_scalar_and_array_heights_agree():
    rng = np.random.default_rng(2)
    S, d, h = _oblique_rays(rng, rng.uniform(-60, 60, 3000), np.full(3000, 1234.5))
    X1, s1 = E.intersect(S, d, 1234.5)
    X2, s2 = E.intersect(S, d, h)
    h3 = h.copy()
    h3[0] += 1e-3  # not uniform: the per-point path
    X3, s3 = E.intersect(S, d, h3)
    assert (s1 == 0).all() and (s2 == 0).all() and (s3 == 0).all()
    assert np.abs(X1 - X2).max() == 0.0
    assert np.abs(X1[:, 1:] - X3[:, 1:]).max() < 1e-8


def test_grazing_rays_take_the_iterative_refinement():
    """Rays within ~1-3° of the horizon: the closed-form step's second-order term is too
    large there; those points go on with Newton and still land on the surface."""
    rng = np.random.default_rng(4)
    n = 400
    lat = rng.uniform(-70, 70, n)
    lon = rng.uniform(-180, 180, n)
    h = np.full(n, 5000.0)
    T = E.to_cartesian(lon, lat, h)
    e_, n_, up = E.enu_basis(lon, lat)
    inc = np.radians(rng.uniform(87.0, 89.0, n))
    az = rng.uniform(0, 2 * np.pi, n)
    horiz = np.cos(az) * e_ + np.sin(az) * n_
    dirs = np.cos(inc) * up + np.sin(inc) * horiz  # from the target towards the sensor
    S = T + 3.0e5 * dirs
    X, st = E.intersect(S, -dirs, h)
    ok = st == Status.OK
    assert ok.mean() > 0.9
    hg = _ld_geodetic(X[:, ok])[2].astype(float)
    assert np.abs(hg - 5000.0).max() < 1e-7
    assert np.linalg.norm(X[:, ok] - T[:, ok], axis=0).max() < 1e-5


def test_longitude_half_angle_edges():
    """Longitude by the half-angle formulas: both sides of the antimeridian, its
    signed zeros, the axes and the poles (longitude 0 there, as arctan2)."""
    a = E.semi_major_axis_m
    x = np.array([a, -a, -a, 0.0, 0.0, -a, a * 1e-9, 0.0, 0.0])
    y = np.array([0.0, 0.0, -0.0, a, -a, 1e-7, -a, 0.0, 0.0])
    z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, E.semi_minor_axis_m, -E.semi_minor_axis_m])
    lon, lat = E.surface_lonlat_deg(np.array([x, y, z]), 0.0)
    ref = np.degrees(np.arctan2(y, x))
    assert np.abs(lon - ref).max() < 1e-12
    assert lon[1] == 180.0 and lon[2] == -180.0
    assert lat[7] == 90.0 and lat[8] == -90.0
    lon, lat = E.surface_lonlat_deg(np.array([x, y, z + np.sign(z) * 500.0]), 500.0)
    assert np.abs(lon - ref).max() < 1e-12 and lat[7] == 90.0 and lat[8] == -90.0


def test_to_cartesian_exact_in_extended_precision():
    rng = np.random.default_rng(9)
    n = 20000
    lon = np.concatenate([rng.uniform(-180, 180, n), [180.0, -180.0, 90.0, 0.0]])
    lat = np.concatenate(
        [np.degrees(np.arcsin(rng.uniform(-1, 1, n))), [90.0, -90.0, 89.999999, -89.9999]]
    )
    h = np.concatenate([rng.uniform(-1.2e4, 1e5, n), [0.0, 100.0, -5.0, 3.0]])
    X = E.to_cartesian(lon, lat, h)
    assert np.abs(X - _ld_cartesian(lon, lat, h).astype(float)).max() < 3e-9


def test_up_exact_in_extended_precision():
    rng = np.random.default_rng(12)
    n = 20000
    lat = np.concatenate([np.degrees(np.arcsin(rng.uniform(-1, 1, n))), [90.0, -90.0, 89.9999]])
    lon = np.concatenate([rng.uniform(-180, 180, n), [0.0, 0.0, 33.0]])
    for h in (rng.uniform(-1.2e4, 1.0e4, n + 3), rng.uniform(-1.2e4, 1.0e5, n + 3)):
        X = E.to_cartesian(lon, lat, h)
        lo, la, _ = _ld_geodetic(X)
        ref = np.array([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)])
        assert np.abs(E.up(X) - ref.astype(float)).max() < 1e-14


def test_to_cartesian_normal_out_is_up():
    rng = np.random.default_rng(13)
    n = 5000
    lon = np.concatenate([rng.uniform(-180, 180, n), [0.0, 180.0]])
    lat = np.concatenate([rng.uniform(-90, 90, n), [90.0, -90.0]])
    h = np.concatenate([rng.uniform(-1.2e4, 1e4, n), [0.0, 10.0]])
    nrm = [np.empty(n + 2) for _ in range(3)]
    X = E.to_cartesian(lon, lat, h, normal_out=nrm)
    assert np.abs(X - E.to_cartesian(lon, lat, h)).max() == 0.0
    assert np.abs(np.array(nrm) - E.up(X)).max() < 1e-14


@pytest.mark.parametrize(
    "lon0, lat0, span",
    [(-149.5, -0.3, 0.3), (10.0, 70.0, 2.5), (0.0, 89.5, 0.4), (-105.0, 40.0, 0.3)]
    + [(179.5, 0.0, 0.4), (0.0, 0.0, 20.0)]  # fallbacks: antimeridian, far points
    # one offset beyond the series, the other within (each angle its own way): a
    # strip near a pole (16 degrees of longitude, SPOT 5's fixture), the same across
    # the antimeridian, a long north-south strip
    + [(-82.75, -78.1, (8.5, 1.4)), (175.0, -78.1, (8.5, 1.4)), (10.0, 40.0, (0.3, 5.0))],
)
@pytest.mark.parametrize("kind", ["varying", "zero", "constant"])
def test_near_reference_paths_match_the_direct_ones_and_pyproj(lon0, lat0, span, kind):
    rng = np.random.default_rng(1)
    n = 20_000
    sx, sy = span if isinstance(span, tuple) else (span, span)
    lon = lon0 + rng.uniform(-sx, sx, n)
    lon = (lon + 180.0) % 360.0 - 180.0
    lat = np.clip(lat0 + rng.uniform(-sy, sy, n), -90.0, 90.0)
    h = {"varying": rng.uniform(-500.0, 9000.0, n), "zero": 0.0, "constant": 750.0}[kind]
    ref = E.to_cartesian(lon, lat, h)
    nref = np.empty((3, n))
    E.to_cartesian(lon, lat, h, normal_out=nref)  # the closed form
    out = [np.empty(n) for _ in range(3)]
    nrm = [np.empty(n) for _ in range(3)]
    work = [np.empty(n) for _ in range(7)]
    E.to_cartesian_near(lon, lat, h, lon0, lat0, out=out, work=work, normal_out=nrm)
    assert max(np.abs(out[k] - ref[k]).max() for k in range(3)) < 1e-8  # m
    assert max(np.abs(nrm[k] - nref[k]).max() for k in range(3)) < 1e-14
    assert np.abs(np.asarray(nrm) - E.up(ref)).max() < 1e-13
    o = (np.empty(n), np.empty(n))
    E.surface_lonlat_deg_near(ref, h, lon0, lat0, out=o, work=work[:4])
    assert np.abs(o[0] - lon).max() < 1e-12 and np.abs(o[1] - lat).max() < 1e-12
    assert o[0].max() <= 180.0 and o[0].min() > -180.0
    tr = ProjTransformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    plon, plat, _ = tr.transform(ref[0], ref[1], ref[2])
    assert np.abs(o[1] - plat).max() < 1e-9
    assert np.abs(((o[0] - plon) + 180) % 360 - 180).max() < 1e-9


def test_near_reference_paths_fall_back_on_nan_and_far_points():
    lon = np.array([10.0, np.nan, 10.1, 40.0])
    lat = np.array([5.0, 5.0, np.nan, 5.0])
    out = [np.empty(4) for _ in range(3)]
    E.to_cartesian_near(lon, lat, 0.0, 10.0, 5.0, out=out, work=[np.empty(4) for _ in range(7)])
    ref = E.to_cartesian(lon, lat, 0.0)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
    ok = np.isfinite(ref[0])
    assert np.abs(np.asarray(out)[:, ok] - ref[:, ok]).max() < 1e-8
    X = E.to_cartesian(np.array([10.0, 10.2, 80.0]), np.array([5.0, 5.1, -20.0]), 300.0)
    X[:, 1] = np.nan
    o = (np.empty(3), np.empty(3))
    E.surface_lonlat_deg_near(X, 300.0, 10.0, 5.0, out=o, work=[np.empty(3) for _ in range(4)])
    lo, la = E.surface_lonlat_deg(X, 300.0)
    np.testing.assert_array_equal(np.isnan(o[0]), np.isnan(lo))
    assert np.nanmax(np.abs(o[0] - lo)) < 1e-12 and np.nanmax(np.abs(o[1] - la)) < 1e-12


@pytest.mark.parametrize("h", [0.0, 750.0, "varying", 12000.0])
def test_intersect_sin2_feeds_the_near_latitude(h):
    # the raised ellipsoid's normal found by the intersection gives the latitude of
    # surface_lonlat_deg_near to the same digits as its own evaluation at X
    rng = np.random.default_rng(5)
    n = 5000
    lon0, lat0 = -105.0, 40.0
    lon = lon0 + rng.uniform(-0.2, 0.2, n)
    lat = lat0 + rng.uniform(-0.2, 0.2, n)
    hh = rng.uniform(-500.0, 3000.0, n) if h == "varying" else h
    target = E.to_cartesian(lon, lat, hh)
    S = E.to_cartesian(lon0 + 1.0, lat0 - 2.0, 700e3)[:, None] + np.zeros((3, n))
    d = _rays_to(target, S)
    sin2 = np.empty(n)
    X, st, filled = E.intersect(S, d, hh, sin2_out=sin2)
    assert not st.any() and filled == (h != 0.0)
    work = [np.empty(n) for _ in range(4)]
    o1 = (np.empty(n), np.empty(n))
    E.surface_lonlat_deg_near(X, hh, lon0, lat0, out=o1, work=work)
    o2 = (np.empty(n), np.empty(n))
    E.surface_lonlat_deg_near(X, hh, lon0, lat0, out=o2, work=work, sin2=sin2 if filled else None)
    assert np.abs(o2[1] - o1[1]).max() < 1e-13 and np.array_equal(o1[0], o2[0])
    assert np.abs(o2[1] - lat).max() < 1e-9 and np.abs(o2[0] - lon).max() < 1e-9


def test_raised_intersection_is_the_quadric_alone_and_its_sin2():
    # raised=True: the ray meets the ellipsoid (a + h, b + h) itself (no height step),
    # and sin2_out is sin^2 of that quadric's normal at the point
    rng = np.random.default_rng(11)
    n = 400
    lon, lat = rng.uniform(-180, 180, n), rng.uniform(-80, 80, n)
    h = rng.uniform(-500.0, 9000.0, n)
    target = E.to_cartesian(lon, lat, h)
    S = target + 7.0e5 * E.up(target)
    d = _rays_to(target, S)
    s2 = np.empty(n)
    X, st, filled = E.intersect(S, d, h, sin2_out=s2, raised=True)
    assert (st == Status.OK).all() and filled
    a, b = E.semi_major_axis_m, E.semi_minor_axis_m
    q = (X[0] ** 2 + X[1] ** 2) / (a + h) ** 2 + X[2] ** 2 / (b + h) ** 2
    assert np.abs(q - 1).max() < 1e-14
    # the quadric's normal: the gradient (x / A^2, y / A^2, z / B^2)
    g = np.stack([X[0] / (a + h) ** 2, X[1] / (a + h) ** 2, X[2] / (b + h) ** 2])
    assert np.abs(s2 - g[2] ** 2 / (g * g).sum(axis=0)).max() < 1e-13
    # it is not the geodetic height-h surface (a few mm off per km of height) ...
    off = E.to_geodetic(X)[2] - h
    assert np.abs(off).max() > 1e-3
    # ... which the raised ellipsoid of h + dh, dh the raised height of the target, is
    dh = _raised_height(E, target, h) - h
    assert np.abs(dh).max() < 0.02
    X2, st2 = E.intersect(S, d, h + dh, raised=True)
    assert np.linalg.norm(X2 - target, axis=0).max() < 1e-6


@pytest.mark.parametrize("earth", [E, pbsensor.SphericalEarth()], ids=["wgs84", "sphere"])
def test_intersect_of_no_ray(earth):
    # an empty selection of rays (a chunk with no point in some subset) gives empty
    # results, on every path
    none = np.empty((3, 0))
    for kw in ({}, {"raised": True}) if earth is E else ({},):
        for h in (np.empty(0), 500.0):
            X, st = earth.intersect(none, none, h, **kw)
            assert X.shape == (3, 0) and st.shape == (0,)
