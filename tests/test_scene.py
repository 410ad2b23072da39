"""Scene documents: round trip, demo, validation messages."""

import copy
import json

import numpy as np
import pytest

import pbsensor
from pbsensor.io.scene import DEMO, scene_from_dict, scene_to_dict


def test_demo_scene_is_the_paper_setup(demo):
    assert demo.name == "demo"
    assert demo.n_rows == 35714 and demo.n_cols == 30000
    assert demo.duration_s == 2.5
    o = demo.model.orbit
    assert (o.node_lon_deg, o.initial_position_deg, o.altitude_m) == (30.0, 180.0, 694e3)
    assert demo.guidance["roll_deg"] == 5.0 and demo.guidance["heading_deg"] == 192.0
    assert demo.model.instrument == pbsensor.Instrument.from_preset("pleiades")


def test_save_load_round_trip_is_exact(demo, tmp_path):
    p = tmp_path / "s.json"
    pbsensor.save_scene(demo, p)
    again = pbsensor.load_scene(p)
    assert again == demo
    assert again.model.attitude.roll == demo.model.attitude.roll
    # explicit coefficients round trip bit for bit too
    att = pbsensor.PolynomialAttitude([0.1, 1e-17, -3.3e-9], [1 / 3], [np.pi, 2e-300])
    s2 = demo.with_model(demo.model.replace(attitude=att))
    assert s2.guidance is None
    pbsensor.save_scene(s2, p)
    back = pbsensor.load_scene(p)
    assert back.model.attitude == att and back == s2
    doc = json.loads(p.read_text())
    assert doc["pbsensor_scene"] == 1 and "roll" in doc["attitude"]


def test_explicit_instrument_and_start_time(tmp_path):
    doc = copy.deepcopy(DEMO)
    doc["instrument"] = {
        "focal_length_m": 10.0,
        "pixel_size_m": 1e-5,
        "n_cols": 1000,
        "dwell_time_s": 1e-4,
    }
    doc["start_time"] = "2020-01-02T03:04:05Z"
    doc["n_rows"] = 4000
    del doc["duration_s"]
    s = scene_from_dict(doc)
    assert s.n_rows == 4000 and s.duration_s == pytest.approx(0.4)
    assert s.model.instrument.principal_point_col == 500.0
    p = tmp_path / "x.json"
    pbsensor.save_scene(s, p)
    assert pbsensor.load_scene(p) == s
    assert scene_to_dict(s)["start_time"] == "2020-01-02T03:04:05Z"


def test_preset_with_override_is_saved_as_values():
    doc = copy.deepcopy(DEMO)
    doc["instrument"] = {"preset": "worldview2", "dwell_time_s": 5e-5}
    s = scene_from_dict(doc)
    assert s.model.instrument.dwell_time_s == 5e-5
    assert s.model.instrument.focal_length_m == 13.3
    out = scene_to_dict(s)["instrument"]
    assert "preset" not in out and out["dwell_time_s"] == 5e-5


@pytest.mark.parametrize(
    "mutate, field, words",
    [
        (lambda d: d.pop("pbsensor_scene"), "pbsensor_scene", "missing"),
        (lambda d: d.update(pbsensor_scene=3), "pbsensor_scene", "unsupported version"),
        (lambda d: d["orbit"].update(altitude_m="high"), "orbit.altitude_m", "finite number"),
        (lambda d: d["orbit"].update(altitude_m=-5), "orbit.altitude_m", "in [80000"),
        (lambda d: d["orbit"].update(inclination_deg=200), "orbit.inclination_deg", "[0.0, 180.0]"),
        (lambda d: d["instrument"].update(preset="landsat"), "instrument.preset", "unknown preset"),
        (
            lambda d: d["attitude"]["guidance"].update(roll_deg=60),
            "attitude.guidance.roll_deg",
            "44.9",
        ),
        (
            lambda d: d.update(attitude={"roll": [0.0], "pitch": "x", "yaw": [0]}),
            "attitude.pitch",
            "list of finite numbers",
        ),
        (lambda d: d.update(attitude={"roll": [0.0], "yaw": [0]}), "attitude.pitch", "missing"),
        (lambda d: d.pop("duration_s"), "n_rows", "n_rows or duration_s"),
        (lambda d: d.update(n_rows=10), "n_rows", "do not match"),
        (lambda d: d.update(start_time="yesterday"), "start_time", "ISO 8601"),
        (lambda d: d["orbit"].update(model="tle"), "orbit.model", "unknown platform"),
        (lambda d: d.update(colour="red"), "colour", "unknown key"),
        (
            lambda d: (
                d["earth"].update(radius_m=0)
                if "earth" in d
                else d.update(earth={"model": "sphere", "radius_m": 0})
            ),
            "earth.radius_m",
            "positive",
        ),
    ],
)
def test_invalid_scenes_name_the_field(mutate, field, words):
    doc = copy.deepcopy(DEMO)
    mutate(doc)
    with pytest.raises(pbsensor.SceneError) as exc:
        scene_from_dict(doc, path="bad.json")
    msg = str(exc.value)
    assert msg.startswith("bad.json") and f"'{field}'" in msg and words in msg
    assert "\n" not in msg


def test_load_errors_are_one_line(tmp_path):
    with pytest.raises(pbsensor.SceneError, match="no such file"):
        pbsensor.load_scene(tmp_path / "nope.json")
    p = tmp_path / "broken.json"
    p.write_text('{"pbsensor_scene": 1,,}')
    with pytest.raises(pbsensor.SceneError, match="not valid JSON.*line 1"):
        pbsensor.load_scene(p)


def test_sun_synchronous_orbit_in_scene():
    doc = copy.deepcopy(DEMO)
    doc["orbit"] = {
        "model": "circular",
        "altitude_m": 694e3,
        "sun_synchronous": True,
        "node_lon_deg": 30.0,
        "initial_position_deg": 180.0,
    }
    s = scene_from_dict(doc)
    assert s.model.orbit.inclination_deg == pytest.approx(98.17, abs=0.02)
