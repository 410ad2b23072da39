"""Scenes of real products: load_scene on a product file, the generalised Scene, and the
scene JSON format version 2 (self-contained, reloads to the same model to 1e-9 px).

Every real fixture of ``shared/data/real_metadata`` is read from there (never copied).
"""

import copy
import json

import numpy as np
import pytest
from _shared import SHARED

import pbsensor
from pbsensor.io.scene import scene_from_dict, scene_to_dict
from pbsensor.refine.product import pixel_angle_rad
from pbsensor.sensor.product_model import ProductModel

REAL = SHARED / "data" / "real_metadata"
FIXTURES = sorted(p for p in REAL.glob("*/*") if p.name != "README.md")
IDS = [p.name for p in FIXTURES]


@pytest.fixture(scope="module", params=FIXTURES, ids=IDS)
def product(request):
    return request.param, pbsensor.load_scene(request.param)


def _grid(scene, n=7):
    r = np.linspace(0.0, scene.n_rows - 1.0, n)
    c = np.linspace(0.0, scene.n_cols - 1.0, n)
    return [a.ravel() for a in np.meshgrid(r, c, indexing="ij")]


def _ray_px(sc, m0, m1, r, c):
    """How far apart the rays of two models are, in pixels: the angle between their
    directions over the angle of one pixel, plus the distance between their origins
    over the ground size of a pixel (1e-9 px of a 0.5 m WorldView pixel is 0.5 nm,
    below the resolution of Earth-fixed coordinates in double precision, so ground
    points cannot be compared to that accuracy; rays can)."""
    S0, d0 = m0.ray(r, c)
    S1, d1 = m1.ray(r, c)
    ifov = pixel_angle_rad(m0)
    ang = np.linalg.norm(np.cross(d0, d1), axis=-1)
    rng = np.linalg.norm(m0.earth.to_cartesian(*m0.localize(r, c, 0.0), 0.0).T - S0, axis=-1)
    return ang / ifov + np.linalg.norm(S1 - S0, axis=-1) / (rng * ifov)


def _ground_px(sc, lon0, lat0, lon1, lat1, h):
    """Distance between ground points, in pixels (the ground size of the centre pixel)."""
    e = sc.model.earth
    rc, cc = 0.5 * (sc.n_rows - 1), 0.5 * (sc.n_cols - 1)
    lo, la = sc.model.localize([rc, rc, rc + 1], [cc, cc + 1, cc], h)
    X = e.to_cartesian(lo, la, h)
    px_m = min(np.linalg.norm(X[:, 1] - X[:, 0]), np.linalg.norm(X[:, 2] - X[:, 0]))
    d = e.to_cartesian(lon1, lat1, h) - e.to_cartesian(lon0, lat0, h)
    return np.sqrt((d * d).sum(axis=0)) / px_m


def test_fixtures_are_there():
    assert len(FIXTURES) == 6, FIXTURES


def test_load_scene_reads_a_product(product):
    path, sc = product
    assert isinstance(sc.model, ProductModel)
    assert sc.is_product and sc.instrument is None
    assert sc.n_rows == sc.model.n_rows and sc.n_cols == sc.model.n_cols
    assert sc.product_path is not None and sc.epoch_utc
    rows = np.array([0.0, 10.0, sc.n_rows - 1.0])
    assert np.array_equal(sc.time_of_row(rows), sc.model.time_s(rows))
    # duration: the span of the rows' acquisition, whatever the scan direction
    span = abs(float(sc.model.time_s(sc.n_rows - 1.0) - sc.model.time_s(0.0)))
    assert span <= sc.duration_s <= span * (1 + 2.0 / max(sc.n_rows - 1, 1)) + 1e-9


def test_v2_round_trip_is_the_same_model(product, tmp_path):
    path, sc = product
    doc = scene_to_dict(sc)
    assert doc["pbsensor_scene"] == 2 and doc["model"]["type"] == "product"
    text = json.dumps(doc)
    back = scene_from_dict(json.loads(text), path="x.json")
    assert isinstance(back.model, ProductModel)
    assert (back.n_rows, back.n_cols, back.name) == (sc.n_rows, sc.n_cols, sc.name)
    assert (back.epoch_utc, back.product_path, back.sensor) == (
        sc.epoch_utc,
        sc.product_path,
        sc.sensor,
    )
    assert back.duration_s == sc.duration_s
    r, c = _grid(sc)
    h = 250.0
    lon0, lat0 = sc.model.localize(r, c, h)
    lon1, lat1 = back.model.localize(r, c, h)
    assert np.isfinite(lon0).all()
    # the same model: the rays agree to 1e-9 px, the ground points to 1e-8 px with the
    # corrections' closed forms; with their field (refitted on loading, its sum in
    # float32: each within its rounding bound of its own exact sum) within that too
    assert _ray_px(sc, sc.model, back.model, r, c).max() <= 1e-9
    ex0, ex1 = sc.model.with_exact_corrections(), back.model.with_exact_corrections()
    assert _ground_px(sc, *ex0.localize(r, c, h), *ex1.localize(r, c, h), h).max() <= 1e-8
    f = sc.model.correction_field if sc.model.corrections.any else None
    slack = 0.0 if f is None else 2.0 * f.rounding_rad / pixel_angle_rad(sc.model)
    assert _ground_px(sc, lon0, lat0, lon1, lat1, h).max() <= 1e-8 + slack
    rr0, cc0 = sc.model.project(lon0, lat0, h)
    rb, cb = back.model.project(lon0, lat0, h)
    assert np.abs(np.hypot(rb - rr0, cb - cc0)).max() <= 1e-5  # project's tolerance
    # and through a file
    p = tmp_path / "s.json"
    pbsensor.save_scene(sc, p)
    again = pbsensor.load_scene(p)
    assert json.loads(p.read_text())["pbsensor_scene"] == 2
    assert _ray_px(sc, sc.model, again.model, r, c).max() <= 1e-9


def test_v2_keeps_the_attitude_correction_and_corrections(product):
    path, sc = product
    corr = pbsensor.PolynomialAttitude([3e-6, 1e-7], [-2e-6], [0.0])
    m = sc.model.with_attitude_correction(corr)
    s2 = sc.with_model(m)
    back = scene_from_dict(json.loads(json.dumps(scene_to_dict(s2))))
    assert back.model.attitude_correction == corr
    assert back.model.corrections == sc.model.corrections
    r, c = _grid(sc, 3)
    lon, lat = m.localize(r, c, 0.0)
    assert _ray_px(sc, m, back.model, r, c).max() <= 1e-9
    # and the correction moves the ground points (it is applied)
    lon0, lat0 = sc.model.localize(r, c, 0.0)
    assert np.abs(lon - lon0).max() > 1e-6


def test_version_1_documents_still_load(demo):
    doc = scene_to_dict(demo)
    assert doc["pbsensor_scene"] == 1
    assert scene_from_dict(doc) == demo
    assert not demo.is_product and demo.instrument is not None


WV = REAL / "worldview" / "wv_test1.xml"


@pytest.fixture(scope="module")
def wv_doc():
    return scene_to_dict(pbsensor.load_scene(WV))


@pytest.mark.parametrize(
    "mutate, field, words",
    [
        (lambda d: d["model"].pop("timing"), "model.timing", "missing"),
        (lambda d: d["model"]["attitude"].update(model="euler"), "model.attitude.model", "unknown"),
        (
            lambda d: d["model"]["platform"].update(times_s="x"),
            "model.platform.times_s",
            "expected",
        ),
        (
            lambda d: d["model"]["corrections"].update(aberration="yes"),
            "model.corrections.aberration",
            "true or false",
        ),
        (lambda d: d["model"].update(colour=1), "model.colour", "unknown key"),
        (lambda d: d["model"]["platform"].update(colour=1), "model.platform.colour", "unknown key"),
        (
            lambda d: d["model"]["platform"].update(n_points=-2),
            "model.platform.n_points",
            "positive",
        ),
        (lambda d: d["model"]["earth"].update(mu=-1), "model.earth.mu", "positive"),
        (lambda d: d.update(n_rows=-3), "n_rows", "positive"),
        (lambda d: d.update(epoch_utc="yesterday"), "epoch_utc", "ISO 8601"),
        (
            lambda d: d["model"].update(attitude_correction={"roll": ["a"]}),
            "model.attitude_correction.roll",
            "finite numbers",
        ),
        (lambda d: d["model"]["camera"].pop("n_cols"), "model.camera", "n_cols"),
        (lambda d: d.update(pbsensor_scene=3), "pbsensor_scene", "unsupported version"),
    ],
)
def test_bad_v2_documents_name_the_field(wv_doc, tmp_path, mutate, field, words):
    d = copy.deepcopy(wv_doc)
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(pbsensor.SceneError) as exc:
        pbsensor.load_scene(p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(str(p)) and f"'{field}'" in msg and words in msg, msg


def test_product_options_go_to_the_reader(tmp_path):
    on = pbsensor.load_scene(WV)
    off = pbsensor.load_scene(WV, aberration=False, refraction=False)
    assert on.model.corrections.aberration and not off.model.corrections.aberration
    r, c = np.array([100.0, 20000.0]), np.array([100.0, 30000.0])
    lon, lat = on.model.localize(r, c, 0.0)
    rr, cc = off.model.project(lon, lat, 0.0)
    assert np.hypot(rr - r, cc - c).max() > 5.0  # the corrections are tens of pixels
    p = tmp_path / "s.json"
    pbsensor.save_scene(on, p)
    with pytest.raises(pbsensor.SceneError, match="product metadata files only"):
        pbsensor.load_scene(p, aberration=False)
    with pytest.raises(pbsensor.SceneError, match="product metadata files only"):
        pbsensor.load_scene("demo", refraction=False)


def test_read_product_is_exported():
    sc = pbsensor.read_product(REAL / "dimap_v2" / "SPOT6.XML")
    assert isinstance(sc.model, ProductModel)
    assert pbsensor.readers.detect_product(WV) == "worldview"


def test_a_non_product_xml_is_not_taken_for_one(tmp_path):
    p = tmp_path / "other.xml"
    p.write_text("<root><a>1</a></root>")
    with pytest.raises(pbsensor.SceneError, match="not valid JSON"):
        pbsensor.load_scene(p)
