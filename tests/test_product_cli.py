"""Every command that takes ``--scene`` takes a product metadata file too; ``pbsensor
scene --product`` writes its self-contained scene; errors exit 2 with one line.

The products are the real fixtures of ``shared/data/real_metadata`` (read from there;
a broken variant is written to a temporary directory only)."""

import json

import numpy as np
import pytest
from _shared import SHARED
from click.testing import CliRunner

import pbsensor
from pbsensor.cli.main import cli
from pbsensor.io.rpc_files import read_rpc

REAL = SHARED / "data" / "real_metadata"
WV = REAL / "worldview" / "wv_test1.xml"
SPOT6 = REAL / "dimap_v2" / "SPOT6.XML"
SPOT5 = REAL / "dimap_v1" / "spot_example1.xml"


def run(args, **kw):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False, **kw)


def _one_line_error(r):
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:"), r.stderr
    assert "Traceback" not in r.output
    return lines[0]


@pytest.fixture(scope="module")
def spot6():
    return pbsensor.load_scene(SPOT6)


@pytest.mark.parametrize("path", [SPOT6, WV, SPOT5], ids=lambda p: p.name)
def test_footprint_of_a_product(path, tmp_path):
    out = tmp_path / "fp.geojson"
    r = run(["footprint", "--scene", path, "-o", out])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    feat = doc["features"][0] if doc["type"] == "FeatureCollection" else doc
    assert feat["geometry"]["type"] in ("Polygon", "MultiPolygon")
    # the corners of the image, localized by the model, lie on the outline's bbox
    sc = pbsensor.load_scene(path)
    h = feat["properties"].get("height_m", 0.0) or 0.0
    lon, lat = sc.model.localize(
        [-0.5, -0.5, sc.n_rows - 0.5, sc.n_rows - 0.5],
        [-0.5, sc.n_cols - 0.5, -0.5, sc.n_cols - 0.5],
        h,
    )
    bbox = feat.get("bbox") or doc["bbox"]
    tol = 1e-6
    assert bbox[0] - tol <= lon.min() and lon.max() <= bbox[2] + tol
    assert bbox[1] - tol <= lat.min() and lat.max() <= bbox[3] + tol


def test_rpc_of_a_product(tmp_path):
    out = tmp_path / "wv_RPC.TXT"
    r = run(["rpc", "--scene", WV, "-o", out, "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    # a 35840-column WorldView line with its TLC timing and attitude jitter: a cubic
    # RPC fits it to 0.2 px (the vendor's RPB is no closer to the model)
    assert rep["g2i_max_px"] < 0.3
    rpc = read_rpc(out)
    sc = pbsensor.load_scene(WV)
    rows = np.array([10.0, 11000.0, 22500.0])
    cols = np.array([20.0, 18000.0, 35800.0])
    lon, lat = sc.model.localize(rows, cols, rpc.height_off)
    rr, cc = rpc.project(lon, lat, rpc.height_off)
    assert np.hypot(rr - rows, cc - cols).max() < 0.3
    # and it agrees with the vendor's own RPB of the file to well under 1 px
    vr, vc = read_rpc(WV).project(lon, lat, rpc.height_off)
    assert np.hypot(vr - rows, vc - cols).max() < 1.0


def test_locate_project_round_trip_on_a_product(spot6, tmp_path):
    src = tmp_path / "pts.csv"
    src.write_text("id,row,col,h\na,0,0,0\nb,12000.25,9000.5,836\nc,25532,25668,2000\n")
    r = run(["locate", "--scene", SPOT6, src, "-o", tmp_path / "g.csv"])
    assert r.exit_code == 0, r.output
    g = (tmp_path / "g.csv").read_text()
    lines = g.strip().splitlines()
    assert lines[0] == "id,row,col,h,lon,lat"
    lon, lat = spot6.model.localize(12000.25, 9000.5, 836.0)
    f = lines[2].split(",")
    assert float(f[4]) == pytest.approx(float(lon), abs=1e-10)
    assert float(f[5]) == pytest.approx(float(lat), abs=1e-10)
    ground = tmp_path / "ground.csv"
    ground.write_text(
        "id,lon,lat,h\n"
        + "".join(
            f"{ln.split(',')[0]},{','.join(ln.split(',')[4:6])},{ln.split(',')[3]}\n"
            for ln in lines[1:]
        )
    )
    r = run(["project", "--scene", SPOT6, ground])
    assert r.exit_code == 0, r.output
    back = [ln.split(",") for ln in r.stdout.strip().splitlines()[1:]]
    rows = np.array([float(b[-2]) for b in back])
    cols = np.array([float(b[-1]) for b in back])
    assert np.abs(rows - [0, 12000.25, 25532]).max() < 1e-6
    assert np.abs(cols - [0, 9000.5, 25668]).max() < 1e-6


def test_geoloc_of_a_product(tmp_path):
    pytest.importorskip("osgeo.gdal")
    out = tmp_path / "geo.vrt"
    r = run(["geoloc", "--scene", WV, "--step", 4096, "-o", out])
    assert r.exit_code == 0, r.output
    assert out.exists()
    # SPOT 6's samples end 50 rows after its last line: a grid reaching row 26624
    # (step 2048) is refused in one line saying why and what to do
    msg = _one_line_error(run(["geoloc", "--scene", SPOT6, "--step", 2048, "-o", out]))
    assert "row 26624" in msg and "step dividing" in msg


def test_scene_product_writes_a_v2_scene_that_reloads(spot6, tmp_path):
    out = tmp_path / "s.json"
    r = run(["scene", "--product", SPOT6, "-o", out])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["pbsensor_scene"] == 2
    back = pbsensor.load_scene(out)
    lon, lat = spot6.model.localize([5.0, 20000.0], [7.0, 1000.0], 836.0)
    rr, cc = back.model.project(lon, lat, 836.0)
    # the same model (to 1e-9 px: test_product_scene), projected to the tolerance
    assert np.abs(rr - [5.0, 20000.0]).max() < 1e-6 and np.abs(cc - [7.0, 1000.0]).max() < 1e-6
    # and every command reads the written scene like the product
    r = run(["footprint", "--scene", out, "-o", tmp_path / "fp.json"])
    assert r.exit_code == 0, r.output
    # corrections are the reader's options
    r = run(["scene", "--product", WV, "--no-aberration", "--no-refraction", "-o", out])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["model"]["corrections"] == {
        "aberration": False,
        "refraction": False,
    }


def test_scene_product_refuses_preset_options(tmp_path):
    r = run(["scene", "--product", SPOT6, "--roll-deg", 3, "-o", tmp_path / "s.json"])
    assert r.exit_code == 2 and "--roll-deg" in r.output and "--product" in r.output
    r = run(["scene", "--aberration", "-o", tmp_path / "s.json"])
    assert r.exit_code == 2 and "--product" in r.output
    assert not (tmp_path / "s.json").exists()


def _gcp_csv(path, rows, cols, lon, lat, h):
    path.write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(
            f"g{k},{float(rows[k])!r},{float(cols[k])!r},{float(lon[k])!r},"
            f"{float(lat[k])!r},{float(h[k])!r}\n"
            for k in range(len(rows))
        )
    )


def test_refine_a_product_from_the_cli(tmp_path):
    """GCPs from the file's own RPB shifted by (+3, -2) px: the refined scene written
    by the command reloads with its correction and brings check points back."""
    rpc = read_rpc(WV)
    sc = pbsensor.load_scene(WV)
    rng = np.random.default_rng(11)
    r = rng.uniform(0.08, 0.92, 14) * (sc.n_rows - 1)
    c = rng.uniform(0.08, 0.92, 14) * (sc.n_cols - 1)
    h = rpc.height_off + rng.uniform(-150, 150, 14)
    lon, lat = rpc.localize(r, c, h)
    g = tmp_path / "g.csv"
    _gcp_csv(g, r + 3.0, c - 2.0, lon, lat, h)
    out = tmp_path / "refined.json"
    rep = tmp_path / "report.csv"
    plot = tmp_path / "r.png"
    res = run(["refine", "--scene", WV, "--gcp", g, "-o", out, "--report", rep, "--plot", plot])
    assert res.exit_code == 0, res.output
    assert rep.exists() and plot.read_bytes()[:4] == b"\x89PNG"
    back = pbsensor.load_scene(out)
    assert back.model.attitude_correction is not None
    rc = rng.uniform(0.1, 0.9, 40) * (sc.n_rows - 1)
    cc = rng.uniform(0.1, 0.9, 40) * (sc.n_cols - 1)
    lo, la = rpc.localize(rc, cc, rpc.height_off)
    pr, pc = back.model.project(lo, la, rpc.height_off)
    rms = float(np.sqrt(np.mean((pr - rc - 3.0) ** 2 + (pc - cc + 2.0) ** 2)))
    assert rms <= 0.6
    # the refined scene serves the other commands unchanged
    r2 = run(["rpc", "--scene", out, "-o", tmp_path / "r_RPC.TXT"])
    assert r2.exit_code == 0, r2.output
    r3 = run(["footprint", "--scene", out, "-o", tmp_path / "fp.json"])
    assert r3.exit_code == 0, r3.output


def test_bundle_on_a_product_is_one_line(spot6, tmp_path):
    r, c = np.array([100.0, 9000, 20000, 25000]), np.array([100.0, 20000, 5000, 25000])
    h = np.full(4, 836.0)
    lon, lat = spot6.model.localize(r, c, h)
    g = tmp_path / "g.csv"
    _gcp_csv(g, r, c, lon, lat, h)
    msg = _one_line_error(run(["bundle", "--scene", SPOT6, "--gcp", g, "-o", tmp_path / "b.json"]))
    assert "IPOL model" in msg


def test_bad_products_exit_2_one_line(tmp_path):
    text = SPOT6.read_text(encoding="utf-8")
    ortho = tmp_path / "ortho.XML"
    ortho.write_text(text.replace("S6_SENSOR", "S6_ORTHO"), encoding="utf-8")
    for cmd in (
        ["footprint"],
        ["rpc", "-o", tmp_path / "o_RPC.TXT"],
        ["locate"],
        ["refine", "--gcp", ortho],
    ):
        args = [cmd[0], "--scene", ortho, *cmd[1:]]
        if cmd[0] == "refine":
            args += ["-o", tmp_path / "x.json"]
        msg = _one_line_error(run(args, input="id,row,col\na,1,1\n"))
        assert str(ortho) in msg
    msg = _one_line_error(run(["scene", "--product", tmp_path / "nothing.XML"]))
    assert "nothing.XML" in msg
    notprod = tmp_path / "other.xml"
    notprod.write_text("<root/>")
    msg = _one_line_error(run(["scene", "--product", notprod]))
    assert "not a recognised product" in msg
