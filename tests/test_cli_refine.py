"""CLI: pbsensor refine / pbsensor simulate on real files (click's CliRunner)."""

import csv
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import pbsensor

DATA = Path(__file__).parent / "data" / "gcps"


def _cli():
    try:
        from pbsensor.cli.main import cli
        return cli
    except ImportError:  # pragma: no cover
        return None


def run(args):
    return CliRunner().invoke(_cli(), args)


def test_demo_gcps_fixture_is_what_it_says():
    s = pbsensor.load_scene("demo")
    truth = s.model.replace(attitude=s.model.attitude.corrected(roll=[20e-6, 4e-6],
                                                                pitch=[-15e-6, 0.0, 3e-6]))
    g = pbsensor.read_gcps(DATA / "demo_gcps.csv")
    lon, lat = truth.localize(g.row, g.col, g.h)
    assert np.abs(lon - g.lon_deg).max() < 1e-10 and np.abs(lat - g.lat_deg).max() < 1e-10


def test_refine_writes_scene_report_plot(tmp_path):
    out, rep, png = tmp_path / "r.json", tmp_path / "r.csv", tmp_path / "r.png"
    r = run(["refine", "--scene", "demo", "--gcp", str(DATA / "demo_gcps.csv"), "-o", str(out),
             "--report", str(rep), "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert "ground RMSE (m)" in r.output and "image RMSE (px)" in r.output
    sc = pbsensor.load_scene(out)
    g = pbsensor.read_gcps(DATA / "demo_gcps.csv")
    row, col = sc.model.project(g.lon_deg, g.lat_deg, g.h)
    assert np.hypot(row - g.row, col - g.col).max() < 1e-3
    assert len(list(csv.DictReader(open(rep)))) == 8
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run(["refine", "--scene", "demo", "--gcp", str(DATA / "demo_gcps.csv"), "-o", str(out),
             "--method", "global", "--refine-yaw"])
    assert r.exit_code == 0, r.output and "global+yaw" in r.output


BAD = {
    "missing_column": "id,row,col,lon,lat\nA,1,2,30,45\n",
    "non_numeric": "id,row,col,lon,lat,h\nA,1,two,30,45,0\n",
    "nan": "id,row,col,lon,lat,h\nA,1,2,nan,45,0\n",
    "duplicate": "id,row,col,lon,lat,h\nA,1,2,30,45,0\nA,1,2,30,45,0\n",
    "outside": "id,row,col,lon,lat,h\nA,99999,2,30,45,0\n",
    "unusable": "id,row,col,lon,lat,h\nA,100,2,100,10,0\nB,200,3,101,11,0\n",
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_gcp_files_exit_2_one_line_nothing_written(tmp_path, case):
    g = tmp_path / "g.csv"
    g.write_text(BAD[case])
    out = tmp_path / "out.json"
    rep = tmp_path / "rep.csv"
    r = run(["refine", "--scene", "demo", "--gcp", str(g), "-o", str(out), "--report",
             str(rep)])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and str(g) in lines[0]
    assert "Traceback" not in r.output
    assert not out.exists() and not rep.exists()
    assert list(tmp_path.iterdir()) == [g]


def test_unknown_crs_exit_2(tmp_path):
    g = tmp_path / "g.csv"
    g.write_text("id,row,col,x,y,h\nA,1,2,3,4,0\n")
    r = run(["refine", "--scene", "demo", "--gcp", str(g), "--gcp-crs", "EPSG:12345678",
             "-o", str(tmp_path / "o.json")])
    assert r.exit_code == 2 and "unknown CRS" in r.output


def test_dispatch_rpc_and_bundle(tmp_path, monkeypatch):
    calls = {}
    mod = types.ModuleType("pbsensor.rpc_refine")
    mod.refine_rpc_command = lambda **kw: calls.setdefault("rpc", kw) and "RPC TABLE"
    monkeypatch.setitem(sys.modules, "pbsensor.rpc_refine", mod)
    r = run(["refine", "--rpc", "img.tif", "--gcp", "g.csv", "--model", "affine", "-o", "o.txt"])
    assert r.exit_code == 0 and "RPC TABLE" in r.output
    assert calls["rpc"] == {"rpc": "img.tif", "gcp": "g.csv", "model": "affine",
                            "output": "o.txt", "report": None, "gcp_crs": None}
    bmod = types.ModuleType("pbsensor.bundle")
    bmod.bundle_command = lambda **kw: calls.setdefault("bundle", kw) and "BUNDLE TABLE"
    monkeypatch.setitem(sys.modules, "pbsensor.bundle", bmod)
    r = run(["refine", "--method", "bundle", "--scene", "s.json", "--gcp", "g.csv", "--check",
             "c.csv", "-o", "o.json"])
    assert r.exit_code == 0 and "BUNDLE TABLE" in r.output
    assert calls["bundle"]["check"] == "c.csv" and calls["bundle"]["sigmas"] is None
    monkeypatch.setitem(sys.modules, "pbsensor.bundle", None)  # not importable
    r = run(["refine", "--method", "bundle", "--scene", "s.json", "--gcp", "g.csv", "-o", "x"])
    assert r.exit_code == 2 and "not available in this installation" in r.output
    r = run(["refine", "--scene", "demo", "--gcp", "g.csv", "--model", "shift", "-o", "x"])
    assert r.exit_code == 2 and "--model applies to --rpc only" in r.output


def test_simulate_cli_json_and_plot(tmp_path):
    png = tmp_path / "f.png"
    r = run(["simulate", "--n-gcp", "4", "--degree", "3", "--trials", "20", "--seed", "1",
             "--json", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["loc_rmse_after_m"]["median"] < doc["loc_rmse_before_m"]["median"] / 10
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run(["simulate", "--points", "100,200;30000,25000", "-d", "1", "--trials", "5"])
    assert r.exit_code == 0 and "loc. (m)" in r.output
    for bad in (["--points", "1,a"], ["--n-gcp", "3", "--view-deg", "5,1"],
                ["--points", "100,200;90000,1"], []):
        r = run(["simulate", *bad, "--trials", "2"])
        assert r.exit_code == 2 and r.output.strip().splitlines()[-1].startswith("Error: ")
