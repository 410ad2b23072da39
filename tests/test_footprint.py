"""Footprints: border accuracy, RFC 7946 rules, antimeridian, poles, DEM, CLI."""

import copy
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner
from shapely.geometry import Point, shape

import pbsensor
from pbsensor.footprint import footprint_feature, view_angles
from pbsensor.rpc_io import read_rpc
from pbsensor.scene import DEMO, scene_from_dict
from _shared import VENDOR_DIR

VENDOR = VENDOR_DIR


@pytest.fixture(scope="module")
def demo_scene():
    return pbsensor.load_scene("demo")


@pytest.fixture(scope="module")
def feat(demo_scene):
    return footprint_feature(demo_scene)


def _rings(geom):
    polys = getattr(geom, "geoms", [geom])
    return polys


def _border_distance_px(model, n_rows, n_cols, lon, lat, h):
    r, c = model.project(lon, lat, h)
    return np.min(np.abs(np.stack([r + 0.5, r - (n_rows - 0.5), c + 0.5,
                                   c - (n_cols - 0.5)])), axis=0)


def test_demo_feature_follows_rfc7946(feat):
    g = shape(feat["geometry"])
    assert g.geom_type == "Polygon" and g.is_valid and g.exterior.is_ccw
    coords = np.array(feat["geometry"]["coordinates"][0])
    assert np.all(np.round(coords, 7) == coords)
    assert coords[0].tolist() == coords[-1].tolist()
    x0, y0, x1, y1 = g.bounds
    assert feat["bbox"] == pytest.approx([x0, y0, x1, y1], abs=1e-7)
    p = feat["properties"]
    assert (p["rows"], p["cols"], p["sensor"], p["height_m"]) == (35714, 30000,
                                                                  "pleiades", 0.0)
    for key in ("start_time", "end_time", "gsd_m", "incidence_deg", "azimuth_deg"):
        assert key in p


def test_border_within_a_tenth_of_a_pixel(demo_scene, feat):
    """Every point of every polygon segment (densely sampled) projects within 0.1 px of
    the image's outer border; vertices lie on it."""
    coords = np.array(feat["geometry"]["coordinates"][0])
    a, b = coords[:-1], coords[1:]
    t = np.linspace(0, 1, 21)[:, None, None]
    pts = a + t * (b - a)
    d = _border_distance_px(demo_scene.model, demo_scene.n_rows, demo_scene.n_cols,
                            pts[..., 0].ravel(), pts[..., 1].ravel(), 0.0)
    assert d.max() <= 0.1
    assert _border_distance_px(demo_scene.model, demo_scene.n_rows, demo_scene.n_cols,
                               a[:, 0], a[:, 1], 0.0).max() < 0.01   # 7-decimal rounding
    # corners of the outer pixel edges are vertices
    lon, lat = demo_scene.model.localize(-0.5, -0.5, 0.0)
    assert np.min(np.hypot(a[:, 0] - lon, a[:, 1] - lat)) < 1e-7


def test_inside_and_outside_pixels(demo_scene, feat):
    g = shape(feat["geometry"])
    m = demo_scene.model
    for r, c, inside in [(0.0, 0.0, True), (-1.0, 100.0, False), (35713.0, 29999.0, True),
                         (35714.2, 5000.0, False), (20000.0, -0.9, False)]:
        assert g.contains(Point(*m.localize(r, c, 0.0))) == inside


def test_angles_and_gsd_against_the_exact_ray(demo_scene, feat):
    m = demo_scene.model
    rc, cc = 0.5 * (demo_scene.n_rows - 1), 0.5 * (demo_scene.n_cols - 1)
    S, u = m.ray(rc, cc, exact=True)
    lon, lat = m.localize(rc, cc, 0.0)
    E, N, U = m.earth.enu_basis(lon, lat)
    v = -u
    inc = np.degrees(np.arccos(v @ U))
    az = np.degrees(np.arctan2(v @ E, v @ N)) % 360
    p = feat["properties"]
    assert p["incidence_deg"] == pytest.approx(inc, abs=1e-5)
    assert p["azimuth_deg"] == pytest.approx(az, abs=1e-4)
    lon2, lat2 = m.localize(rc, cc + 1.0, 0.0)
    assert p["gsd_col_m"] == pytest.approx(m.earth.distance_m(lon, lat, lon2, lat2), abs=1e-3)
    # the guidance points the camera 5 deg off nadir: incidence slightly larger (curvature)
    assert 5.0 < p["incidence_deg"] < 6.5


def test_rpc_footprint_matches_scene_and_defaults_to_height_off(demo_scene, feat):
    rpc, _ = pbsensor.fit_rpc(demo_scene)
    g_rpc = pbsensor.footprint(rpc)
    assert g_rpc.hausdorff_distance(shape(feat["geometry"])) < 1e-6
    v = read_rpc(os.path.join(VENDOR, "rpc_PLEIADES.xml"))
    f = footprint_feature(v)
    assert f["properties"]["height_m"] == 70.0 and f["properties"]["sensor"] == "PHR_SENSOR"
    g0 = shape(footprint_feature(v, h=0.0)["geometry"])
    assert g0.hausdorff_distance(shape(f["geometry"])) > 1e-6   # height matters


def _shifted_scene(node_lon):
    d = copy.deepcopy(DEMO)
    d["orbit"]["node_lon_deg"] = node_lon
    return scene_from_dict(d)


def test_antimeridian_split(feat):
    centre = 0.5 * (feat["bbox"][0] + feat["bbox"][2])
    s = _shifted_scene(30.0 + (180.0 - centre))
    f = footprint_feature(s)
    g = shape(f["geometry"])
    assert g.geom_type == "MultiPolygon" and len(g.geoms) == 2 and g.is_valid
    assert all(p.exterior.is_ccw for p in g.geoms)
    w, s_, e, n = f["bbox"]
    assert w > e and 179 < w < 180 and -180 < e < -179       # RFC 7946 §5.2
    xs = np.concatenate([np.array(p.exterior.coords)[:, 0] for p in g.geoms])
    assert xs.min() >= -180 and xs.max() <= 180
    # a rotation about the polar axis: same shape, so the same area in lon/lat
    assert g.area == pytest.approx(shape(feat["geometry"]).area, rel=1e-6)
    assert f["properties"]["crosses_antimeridian"]


def _polar_scene(initial_position_deg):
    d = copy.deepcopy(DEMO)
    d["orbit"]["inclination_deg"] = 90.0
    d["orbit"]["initial_position_deg"] = initial_position_deg
    d["attitude"] = {"roll": [0.0], "pitch": [0.0], "yaw": [0.0]}
    return scene_from_dict(d)


def test_footprint_around_the_pole_is_correct():
    s = _polar_scene(89.93)
    f = footprint_feature(s)
    g = shape(f["geometry"])
    assert g.is_valid and f["properties"]["contains_pole"]
    assert f["bbox"][0] == -180 and f["bbox"][2] == 180 and f["bbox"][3] == 90
    m = s.model
    for r, c in [(s.n_rows / 2, 15000.0), (100.0, 100.0), (s.n_rows - 100.0, 29000.0)]:
        assert g.contains(Point(*m.localize(r, c, 0.0)))
    assert not g.contains(Point(*m.localize(-50.0, 15000.0, 0.0)))
    # the sampled border still meets the 0.1 px tolerance (densified near the pole)
    ext = np.array(g.exterior.coords)
    ext = ext[np.abs(ext[:, 1]) < 89.99999]
    d = _border_distance_px(m, s.n_rows, s.n_cols, ext[:, 0], ext[:, 1], 0.0)
    assert np.nanmin(d) < 0.01


def test_border_through_the_pole_is_a_clear_error():
    with pytest.raises(pbsensor.ProjectionError, match="pole"):
        footprint_feature(_polar_scene(90.0))


# -- DEM --------------------------------------------------------------------------

def _write_dem(path, bounds, values_fn, crs="EPSG:4326", n=200):
    import rasterio
    from rasterio.transform import from_bounds
    x0, y0, x1, y1 = bounds
    tr = from_bounds(x0, y0, x1, y1, n, n)
    cols, rows = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    xs = tr.c + tr.a * cols + tr.b * rows
    ys = tr.f + tr.d * cols + tr.e * rows
    z = values_fn(xs, ys).astype("float32")
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1,
                       dtype="float32", crs=crs, transform=tr) as ds:
        ds.write(z, 1)


def test_dem_constant_equals_constant_height(tmp_path, demo_scene, feat):
    w, s, e, n = feat["bbox"]
    _write_dem(tmp_path / "dem.tif", (w - 0.05, s - 0.05, e + 0.05, n + 0.05),
               lambda x, y: np.full_like(x, 500.0))
    fd = footprint_feature(demo_scene, dem=tmp_path / "dem.tif")
    fh = footprint_feature(demo_scene, h=500.0)
    assert shape(fd["geometry"]).hausdorff_distance(shape(fh["geometry"])) < 2e-7
    assert fd["properties"]["dem_height_range_m"] == [500.0, 500.0]


def test_dem_sloped_in_a_projected_crs(tmp_path, demo_scene, feat):
    from pyproj import Transformer
    w, s, e, n = feat["bbox"]
    to3857 = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True)
    x0, y0 = to3857.transform(w - 0.05, s - 0.05)
    x1, y1 = to3857.transform(e + 0.05, n + 0.05)
    slope = lambda x, y: 100.0 + 0.02 * (x - x0) + 0.01 * (y - y0)  # noqa: E731
    _write_dem(tmp_path / "dem.tif", (x0, y0, x1, y1), slope, crs="EPSG:3857")
    f = footprint_feature(demo_scene, dem=tmp_path / "dem.tif")
    lo, hi = f["properties"]["dem_height_range_m"]
    assert 100 < lo < hi < 100 + 0.03 * (x1 - x0 + y1 - y0)
    g = shape(f["geometry"])
    corner = np.array(g.exterior.coords[0])
    xx, yy = to3857.transform(corner[0], corner[1])
    h = slope(xx, yy)
    # the vertex is where the image border meets the DEM surface
    d = _border_distance_px(demo_scene.model, demo_scene.n_rows, demo_scene.n_cols,
                            corner[0], corner[1], h)
    assert d < 0.05


def test_dem_not_covering_the_scene(tmp_path, demo_scene, feat):
    w, s, e, n = feat["bbox"]
    _write_dem(tmp_path / "small.tif", (w, s, 0.5 * (w + e), n), lambda x, y: 0 * x)
    with pytest.raises(pbsensor.InputError, match="does not cover"):
        footprint_feature(demo_scene, dem=tmp_path / "small.tif")


# -- CLI ------------------------------------------------------------------------------

def _cli():
    from pbsensor.cli.main import cli
    return cli


def test_cli_scene_and_rpc(tmp_path):
    out = tmp_path / "fp.geojson"
    res = CliRunner().invoke(_cli(), ["footprint", "--scene", "demo", "-o", str(out)])
    assert res.exit_code == 0, res.output
    fc = json.loads(out.read_text())
    assert fc["type"] == "FeatureCollection" and len(fc["features"]) == 1
    res = CliRunner().invoke(_cli(), ["footprint", "--rpc",
                                      os.path.join(VENDOR, "rpc_WV2.xml"), "--height", "77"])
    assert res.exit_code == 0, res.output
    f = json.loads(res.output)["features"][0]
    assert f["properties"]["height_m"] == 77.0 and f["properties"]["rows"] == 20289


@pytest.mark.parametrize("args,msg", [
    (["--scene", "demo", "--rpc", "x.RPB"], "exactly one"),
    ([], "exactly one"),
    (["--rpc", "{tmp}/none_RPC.TXT"], "no such file"),
    (["--scene", "demo", "--dem", "{tmp}/small.tif"], "does not cover"),
    (["--scene", "demo", "--dem", "{tmp}/none.tif"], "cannot open DEM"),
])
def test_cli_bad_input(tmp_path, feat, args, msg):
    w, s, e, n = feat["bbox"]
    _write_dem(tmp_path / "small.tif", (w, s, 0.5 * (w + e), n), lambda x, y: 0 * x, n=20)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    out = tmp_path / "fp.geojson"
    res = CliRunner().invoke(_cli(), ["footprint", *args, "-o", str(out)])
    assert res.exit_code == 2 and msg in res.output, res.output
    assert not out.exists()


def test_view_angles_of_an_rpc_are_plausible():
    v = read_rpc(os.path.join(VENDOR, "rpc_WV2.xml"))
    inc, az, gr, gc = view_angles(v, 10000.0, 14000.0, 97.0)
    # the IMD says mean satellite elevation 52.6 deg (incidence ~37.4), azimuth 172.7
    assert inc == pytest.approx(90 - 52.6, abs=1.0)
    assert az == pytest.approx(172.7, abs=2.0)
