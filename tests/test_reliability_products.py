"""Issue 13, second round: hostile product metadata, version-2 scenes and absurd
instrument values are refused at scene load, in one line naming the file and field.

The corpus (``tests/test_hostile.py``) runs every ``--scene`` command on each of them;
these tests check the words of the refusals and the limits themselves.
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from hostile import corpus, products

import pbsensor
from pbsensor._limits import INSTRUMENT_LIMITS, instrument_problem
from pbsensor.cli.main import cli
from pbsensor.readers import _xml
from pbsensor.sensor.instrument import Instrument

#: kinds refused before any element is read: the message names the file only
WHOLE_FILE = {"truncated", "billion_laughs", "huge", "nan_literal"}


def _make(kind, tmp_path):
    table = {**products.PRODUCTS, **products.V2_SCENES}
    p = tmp_path / (kind + (".json" if kind.startswith("v2_") else ".XML"))
    p.write_bytes(table[kind](tmp_path))
    if kind in products.HUGE:
        import os

        os.truncate(p, _xml.MAX_XML_BYTES + 1)
    return p


def test_the_corpus_knows_the_size_cap():
    assert corpus.MAX_XML_BYTES == _xml.MAX_XML_BYTES


@pytest.mark.parametrize("kind", sorted({**products.PRODUCTS, **products.V2_SCENES}))
def test_hostile_scene_is_one_line_naming_file_and_field(kind, tmp_path):
    p = _make(kind, tmp_path)
    before = p.read_bytes()[:4096], p.stat().st_size
    res = CliRunner().invoke(
        cli, ["locate", "--scene", str(p)], input="row,col\n0,0\n", prog_name="pbsensor"
    )
    assert res.exit_code == 2, (kind, res.stdout[:200])
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {p}"), (kind, res.stderr)
    if kind.split("_", 1)[1] not in WHOLE_FILE:
        assert "field '" in lines[0], (kind, lines[0])
    assert (p.read_bytes()[:4096], p.stat().st_size) == before


def test_entities_are_never_expanded_and_say_why(tmp_path):
    for k in ("wv", "s6", "s5"):
        res = CliRunner().invoke(
            cli, ["footprint", "--scene", str(_make(f"{k}_billion_laughs", tmp_path))]
        )
        assert res.exit_code == 2 and "document type declaration" in res.stderr, res.stderr


def test_huge_product_is_refused_by_its_size(tmp_path):
    res = CliRunner().invoke(cli, ["footprint", "--scene", str(_make("s6_huge", tmp_path))])
    assert res.exit_code == 2 and f"larger than the {_xml.MAX_XML_BYTES} bytes" in res.stderr


def test_version_2_scene_keeps_the_size_limits(tmp_path):
    p = _make("v2_n_rows_1e12", tmp_path)
    res = CliRunner().invoke(cli, ["footprint", "--scene", str(p)])
    assert res.exit_code == 2 and "field 'n_rows'" in res.stderr and "2^31 - 1" in res.stderr
    d = json.loads(p.read_text())
    d["n_rows"], d["duration_s"] = 1000, 1e6
    p.write_text(json.dumps(d))
    res = CliRunner().invoke(cli, ["footprint", "--scene", str(p)])
    assert res.exit_code == 2 and "field 'duration_s'" in res.stderr and "6 hours" in res.stderr


# -- absurd but finite instrument values ---------------------------------------------


def test_instrument_limits_hold_every_real_camera():
    """Every preset and every camera of the real fixtures is inside the limits (else
    the limits would refuse real data); the limits are a decade or more away."""
    from pbsensor.sensor.instrument import PRESETS, preset

    for name in PRESETS:
        ins = preset(name)["instrument"]
        for key in INSTRUMENT_LIMITS:
            assert instrument_problem(key, getattr(ins, key)) is None, (name, key)
    wv = pbsensor.load_scene(str(products.FIXTURES["wv"])).model.camera
    assert instrument_problem("focal_length_m", wv.principal_distance_mm / 1e3) is None
    assert instrument_problem("pixel_size_m", wv.pitch_mm / 1e3) is None
    for key in ("s6", "s5"):
        n = pbsensor.load_scene(str(products.FIXTURES[key])).n_cols
        assert instrument_problem("n_cols", n) is None


@pytest.mark.parametrize(
    "option, value, words",
    [
        ("--focal-length-m", "1e9", "focal length in [0.001, 200] m"),
        ("--focal-length-m", "1e-6", "focal length"),
        ("--pixel-size-m", "1e-12", "pixel size in [1e-07, 0.001] m"),
        ("--pixel-size-m", "0.5", "pixel size"),
        ("--n-cols", "100000000", "number of columns in [1, 1048576]"),
    ],
)
def test_absurd_instrument_values_are_refused(option, value, words, tmp_path):
    out = tmp_path / "s.json"
    res = CliRunner().invoke(cli, ["scene", option, value, "-o", str(out)])
    assert res.exit_code == 2 and words in res.stderr and len(res.stderr.splitlines()) == 1
    assert not out.exists()
    # the same value in a scene file: refused at load, naming the field
    d = pbsensor.io.scene.scene_to_dict(pbsensor.load_scene("demo"))
    key = option.strip("-").replace("-", "_")
    d["instrument"][key] = float(value) if key != "n_cols" else int(value)
    out.write_text(json.dumps(d))
    res = CliRunner().invoke(cli, ["footprint", "--scene", str(out)])
    assert res.exit_code == 2 and f"field 'instrument.{key}'" in res.stderr and words in res.stderr
    with pytest.raises(ValueError, match=words.split(" in ")[0]):
        Instrument(
            **{
                "focal_length_m": 1.3,
                "pixel_size_m": 1.3e-5,
                "n_cols": 30000,
                "dwell_time_s": 1e-4,
                key: float(value) if key != "n_cols" else int(value),
            }
        )
