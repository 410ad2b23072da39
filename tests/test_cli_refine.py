"""CLI: pbsensor refine, refine-rpc, bundle and simulate on real files (click's CliRunner)."""

import csv
import io
import json
import re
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
    return CliRunner().invoke(_cli(), args, prog_name="pbsensor")


def test_demo_gcps_fixture_is_what_it_says():
    s = pbsensor.load_scene("demo")
    truth = s.model.replace(
        attitude=s.model.attitude.corrected(roll=[20e-6, 4e-6], pitch=[-15e-6, 0.0, 3e-6])
    )
    g = pbsensor.read_gcps(DATA / "demo_gcps.csv")
    lon, lat = truth.localize(g.row, g.col, g.h)
    assert np.abs(lon - g.lon_deg).max() < 1e-10 and np.abs(lat - g.lat_deg).max() < 1e-10


def test_refine_writes_scene_report_plot(tmp_path):
    out, rep, png = tmp_path / "r.json", tmp_path / "r.csv", tmp_path / "r.png"
    r = run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(DATA / "demo_gcps.csv"),
            "-o",
            str(out),
            "--report",
            str(rep),
            "--plot",
            str(png),
        ]
    )
    assert r.exit_code == 0, r.output
    assert "ground RMSE (m)" in r.output and "image RMSE (px)" in r.output
    sc = pbsensor.load_scene(out)
    g = pbsensor.read_gcps(DATA / "demo_gcps.csv")
    row, col = sc.model.project(g.lon_deg, g.lat_deg, g.h)
    assert np.hypot(row - g.row, col - g.col).max() < 1e-3
    assert len(list(csv.DictReader(open(rep)))) == 8
    summary = json.loads((tmp_path / "r.summary.json").read_text())
    assert len(summary["corrections"]["roll"]["sigma_tau_urad"]) == 4
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(DATA / "demo_gcps.csv"),
            "-o",
            str(out),
            "--method",
            "global",
            "--refine-yaw",
        ]
    )
    assert r.exit_code == 0, r.output
    assert "global+yaw refinement" in r.output
    # the covariance information, per angle, for the CLI user
    for angle in ("roll", "pitch", "yaw"):
        assert re.search(
            rf"^  {angle} +1-sigma \(RMS over the scene\) +[0-9.e+-]+ µrad; "
            r"coefficients ",
            r.output,
            re.M,
        ), r.output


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
    r = run(["refine", "--scene", "demo", "--gcp", str(g), "-o", str(out), "--report", str(rep)])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and str(g) in lines[0]
    assert "Traceback" not in r.output
    assert not out.exists() and not rep.exists()
    assert list(tmp_path.iterdir()) == [g]


def test_unknown_crs_exit_2(tmp_path):
    g = tmp_path / "g.csv"
    g.write_text("id,row,col,x,y,h\nA,1,2,3,4,0\n")
    r = run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(g),
            "--gcp-crs",
            "EPSG:12345678",
            "-o",
            str(tmp_path / "o.json"),
        ]
    )
    assert r.exit_code == 2 and "unknown CRS" in r.output


# -- three commands, each with its own options; the old spellings for one release ------

EX = Path(__file__).resolve().parents[1] / "examples" / "cbers2b_hrc"
DEPRECATED = {
    "--rpc": "Warning: pbsensor refine --rpc is deprecated and will be removed in 0.3; "
    "use pbsensor refine-rpc",
    "--method bundle": "Warning: pbsensor refine --method bundle is deprecated and will be "
    "removed in 0.3; use pbsensor bundle",
}


@pytest.fixture(scope="module")
def rpc_case(tmp_path_factory):
    """A demo RPC file and 4 GCPs measured 1.5 px down and 0.5 px left of it."""
    d = tmp_path_factory.mktemp("rpc")
    rpc = pbsensor.fit_rpc(pbsensor.load_scene("demo"))[0]
    pbsensor.io.rpc_files.write_rpc(rpc, d / "demo_RPC.TXT")
    r = np.array([100.0, 9000.0, 20000.0, 35000.0])
    c = np.array([300.0, 25000.0, 15000.0, 2000.0])
    lon, lat = (np.asarray(a).tolist() for a in rpc.localize(r, c, 0.0))
    r, c = (r + 1.5).tolist(), (c - 0.5).tolist()
    (d / "g.csv").write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(f"g{k},{r[k]!r},{c[k]!r},{lon[k]!r},{lat[k]!r},0\n" for k in range(4))
    )
    return d / "demo_RPC.TXT", d / "g.csv"


def test_each_command_has_only_its_own_options_and_examples():
    from pbsensor.cli.bundle import bundle
    from pbsensor.cli.refine import refine
    from pbsensor.cli.refine_rpc import refine_rpc

    def names(cmd):
        return {o for p in cmd.params for o in p.opts}

    assert names(refine_rpc) == {
        "--rpc",
        "--gcp",
        "--gcp-crs",
        "--model",
        "--gcp-sigma-px",
        "--size",
        "-o",
        "--output",
        "--report",
    }
    assert names(bundle) == {
        "--scene",
        "--gcp",
        "--gcp-crs",
        "--check",
        "--sigmas",
        "-o",
        "--output",
        "--report",
    }
    assert not names(refine) & {"--rpc", "--model", "--check", "--sigmas"}
    assert {"--method", "--refine-yaw", "--eta-urad", "--plot", "--loss"} <= names(refine)
    for cmd in ("refine", "refine-rpc", "bundle"):
        r = run([cmd, "--help"])
        assert r.exit_code == 0 and "Examples:" in r.output
        assert f"  pbsensor {cmd} --" in r.output  # an example of this very command
        for p in pbsensor.cli.main.cli.get_command(None, cmd).params:
            assert p.help and len(p.help) > 10, (cmd, p.name)
    assert run(["--help"]).output.count("refine-rpc") >= 2  # listed, and in the summary


def test_refine_rpc_and_its_old_spelling_give_the_same_rpc(tmp_path, rpc_case):
    src, g = rpc_case
    new = run(["refine-rpc", "--rpc", str(src), "--gcp", str(g), "-o", str(tmp_path / "a_RPC.TXT")])
    assert new.exit_code == 0, new.output
    assert new.stderr == "" and "row_shift_px = 1.5" in new.stdout
    old = run(["refine", "--rpc", str(src), "--gcp", str(g), "-o", str(tmp_path / "b_RPC.TXT")])
    assert old.exit_code == 0, old.output
    assert old.stderr.splitlines() == [DEPRECATED["--rpc"]]
    assert old.stdout.replace("b_RPC", "a_RPC") == new.stdout
    assert (tmp_path / "a_RPC.TXT").read_text() == (tmp_path / "b_RPC.TXT").read_text()
    # --model and --report, in any order, reach the new command
    rep = tmp_path / "r.json"
    old = run(
        ["refine", "--model", "affine", "--gcp", str(g), "--report", str(rep), "--rpc", str(src)]
        + ["-o", str(tmp_path / "c_RPC.TXT")]
    )
    assert old.exit_code == 0, old.output
    assert json.loads(rep.read_text())["model"] == "affine"


def test_bundle_and_its_old_spelling_give_the_same_adjustment(tmp_path):
    args = ["--scene", str(EX / "scene_kepler.json"), "--gcp", str(EX / "gcp35.csv")]
    args += ["--check", str(EX / "check43.csv"), "--sigmas", "image_px=3"]
    new = run(["bundle", *args, "-o", str(tmp_path / "a.json"), "--report", str(tmp_path / "a.r")])
    assert new.exit_code == 0, new.output
    assert new.stderr == "" and "Table 10" in new.stdout
    old = run(
        ["refine", *args[:2], "--method", "bundle", *args[2:]]
        + ["-o", str(tmp_path / "b.json"), "--report", str(tmp_path / "b.r")]
    )
    assert old.exit_code == 0, old.output
    assert old.stderr.splitlines() == [DEPRECATED["--method bundle"]]
    assert old.stdout == new.stdout
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()
    assert (tmp_path / "a.r").read_text() == (tmp_path / "b.r").read_text()
    eq = run(["refine", "--method=bundle", *args])
    assert eq.exit_code == 0 and eq.stdout == new.stdout


@pytest.mark.parametrize(
    "args, command, option, owner",
    [
        (
            ["refine", "--rpc", "{rpc}", "--gcp", "{gcp}", "--degree", "2"],
            "refine-rpc",
            "--degree",
            "pbsensor refine",
        ),
        (
            ["refine", "--rpc", "{rpc}", "--gcp", "{gcp}", "--scene", "demo"],
            "refine-rpc",
            "--scene",
            "pbsensor angles, pbsensor bundle, pbsensor footprint",
        ),
        (
            [
                "refine",
                "--method",
                "bundle",
                "--scene",
                "{kepler}",
                "--gcp",
                "{gcp35}",
                "--plot",
                "{tmp}/p.png",
            ],
            "bundle",
            "--plot",
            "pbsensor refine",
        ),
        (
            [
                "refine",
                "--method",
                "bundle",
                "--scene",
                "{kepler}",
                "--gcp",
                "{gcp35}",
                "--refine-yaw",
            ],
            "bundle",
            "--refine-yaw",
            "pbsensor refine",
        ),
        (
            [
                "refine",
                "--scene",
                "demo",
                "--gcp",
                "{gcp}",
                "-o",
                "{tmp}/o.json",
                "--model",
                "affine",
            ],
            "refine",
            "--model",
            "pbsensor refine-rpc",
        ),
        (
            [
                "refine",
                "--scene",
                "demo",
                "--gcp",
                "{gcp}",
                "-o",
                "{tmp}/o.json",
                "--check",
                "{gcp}",
            ],
            "refine",
            "--check",
            "pbsensor bundle",
        ),
        (
            [
                "refine",
                "--scene",
                "demo",
                "--gcp",
                "{gcp}",
                "-o",
                "{tmp}/o.json",
                "--sigmas",
                "image_px=3",
            ],
            "refine",
            "--sigmas",
            "pbsensor bundle",
        ),
        (
            ["bundle", "--scene", "{kepler}", "--gcp", "{gcp35}", "--gcp-sigma-px", "3"],
            "bundle",
            "--gcp-sigma-px",
            "pbsensor refine",
        ),
        (
            ["refine-rpc", "--rpc", "{rpc}", "--gcp", "{gcp}", "--check", "{gcp}"],
            "refine-rpc",
            "--check",
            "pbsensor bundle",
        ),
    ],
)
def test_an_option_of_another_command_is_refused_and_named(
    tmp_path, rpc_case, args, command, option, owner
):
    values = dict(rpc=rpc_case[0], gcp=rpc_case[1], kepler=EX / "scene_kepler.json")
    values.update(gcp35=EX / "gcp35.csv", tmp=tmp_path)
    args = [a.format(**values) for a in args]
    r = run(args)
    warning = None  # an old spelling: the deprecation line first, then the new command's error
    if args[0] == "refine" and command != "refine":
        warning = DEPRECATED["--rpc" if command == "refine-rpc" else "--method bundle"]
    line = _usage_error(r, command, warning=warning)
    assert f"No such option '{option}'" in line or f"No such option: {option}" in line, line
    assert f"it is an option of: {owner}" in line, line
    assert list(tmp_path.iterdir()) == []


def test_option_values_are_usage_errors_naming_the_option(tmp_path, rpc_case):
    src, g = rpc_case
    base = ["refine", "--scene", "demo", "--gcp", str(DATA / "demo_gcps.csv")]
    base += ["-o", str(tmp_path / "o.json")]
    _usage_error(run([*base, "--eta-urad", "nan"]), "refine", "'--eta-urad'", "finite")
    _usage_error(run([*base, "--gcp-sigma-m", "0"]), "refine", "'--gcp-sigma-m'", "x>0")
    _usage_error(run([*base, "--degree", "-1"]), "refine", "'--degree'", "x>=0")
    _usage_error(run([*base, "--method", "bundles"]), "refine", "'--method'", "'bundles'")
    _usage_error(run(base[:-2]), "refine", "'-o' / '--output'")
    _usage_error(
        run(["refine-rpc", "--rpc", str(src), "--gcp", str(g), "-o", str(tmp_path / "x.tif")]),
        "refine-rpc",
        "'-o' / '--output'",
        "give it as --rpc without -o",
    )
    _usage_error(
        run(["refine-rpc", "--rpc", str(src), "--gcp", str(g), "--model", "cubic"]),
        "refine-rpc",
        "'--model'",
    )
    _usage_error(
        run(
            [
                "bundle",
                "--scene",
                str(EX / "scene_kepler.json"),
                "--gcp",
                str(EX / "gcp35.csv"),
                "--sigmas",
                "image_px=abc",
            ]
        ),
        "bundle",
        "'--sigmas'",
        "'abc' is not a number",
    )
    assert list(tmp_path.iterdir()) == []


def test_bad_inputs_of_the_new_commands_are_one_line_exit_2_nothing_written(tmp_path, rpc_case):
    src, _ = rpc_case
    g = tmp_path / "g.csv"
    g.write_text("id,row,col,lon,lat,h\nA,1,two,30,45,0\n")
    out, rep = tmp_path / "o_RPC.TXT", tmp_path / "r.json"
    _one_error_line(
        run(
            ["refine-rpc", "--rpc", str(src), "--gcp", str(g), "-o", str(out), "--report", str(rep)]
        ),
        str(g),
        "record 1",
        "field 'col'",
    )
    _one_error_line(
        run(
            ["refine-rpc", "--rpc", str(tmp_path / "none_RPC.TXT"), "--gcp", str(g), "-o", str(out)]
        ),
        "none_RPC.TXT",
    )
    _one_error_line(
        run(
            [
                "bundle",
                "--scene",
                str(EX / "scene_kepler.json"),
                "--gcp",
                str(g),
                "-o",
                str(tmp_path / "o.json"),
                "--report",
                str(rep),
            ]
        ),
        str(g),
        "field 'col'",
    )
    _one_error_line(
        run(
            [
                "bundle",
                "--scene",
                "demo",
                "--gcp",
                str(EX / "gcp35.csv"),
                "-o",
                str(tmp_path / "o.json"),
            ]
        ),
        "ucl_kepler",
    )
    assert sorted(tmp_path.iterdir()) == [g]


def test_translate_legacy_skips_option_values_and_stops_at_double_dash():
    from pbsensor.cli.refine import refine, translate_legacy

    assert translate_legacy(refine, ["--scene", "demo", "--report", "--rpc"]) is None
    assert translate_legacy(refine, ["--scene", "demo", "--", "--rpc"]) is None
    assert translate_legacy(refine, ["--method", "global", "--scene", "demo"]) is None
    assert translate_legacy(refine, ["--method", "pointwise", "--method", "global"]) is None
    cmd, args, old = translate_legacy(refine, ["--gcp", "g", "--rpc=i.tif", "--model", "x"])
    assert (cmd.name, args, old) == (
        "refine-rpc",
        ["--gcp", "g", "--rpc=i.tif", "--model", "x"],
        "--rpc",
    )
    cmd, args, _ = translate_legacy(refine, ["--scene", "s", "--method=bundle", "-o", "o"])
    assert (cmd.name, args) == ("bundle", ["--scene", "s", "-o", "o"])


def test_a_csv_without_crs_names_the_option_on_the_command_line_only(tmp_path):
    g = tmp_path / "g.csv"
    g.write_text("id,row,col,x,y,h\nA,1,2,3,4,0\n")
    with pytest.raises(pbsensor.GcpError) as exc:
        pbsensor.read_gcps(g)
    assert "crs=..." in str(exc.value) and "--" not in str(exc.value)
    line = _check_refine_fails(tmp_path, g, ["field 'crs'", "need a CRS"])
    assert "--gcp-crs" in line and "crs=..." not in line


def test_simulate_cli_json_and_plot(tmp_path):
    png = tmp_path / "f.png"
    r = run(
        [
            "simulate",
            "--n-gcp",
            "4",
            "--degree",
            "3",
            "--trials",
            "20",
            "--seed",
            "1",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["loc_rmse_after_m"]["median"] < doc["loc_rmse_before_m"]["median"] / 10
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run(["simulate", "--points", "100,200;30000,25000", "-d", "1", "--trials", "5"])
    assert r.exit_code == 0 and "loc. (m)" in r.output


def _usage_error(r, command, *needles, warning=None):
    """A bad option: click's usage error as one ``Error:`` line that points at the
    command's --help, exit status 2, no traceback, nothing on stdout; after the line
    ``warning`` if given."""
    assert r.exit_code == 2, r.output
    assert r.stdout == "" and "Traceback" not in r.output
    lines = r.stderr.splitlines()
    if warning is not None:
        assert lines[0] == warning, r.stderr
        lines = lines[1:]
    assert len(lines) == 1 and lines[0].startswith("Error: "), r.stderr
    assert lines[0].endswith(f"(see: pbsensor {command} --help)"), r.stderr
    for n in needles:
        assert n in lines[-1], lines[-1]
    return lines[-1]


def _one_error_line(r, *needles):
    assert r.exit_code == 2, r.output
    assert r.stdout == "" and "Traceback" not in r.output
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(
    "bad, needles",
    [
        (["--points", "1,a"], ["'--points'", "point 1"]),
        (
            ["--points", "100,200;90000,1"],
            ["'--points': point 2 (90000, 1) is outside the image", "rows 0 .. 35713"],
        ),
        (["--n-gcp", "3", "--view-deg", "5,1"], ["'--view-deg'", "3 comma-separated"]),
        (["--n-gcp", "3", "--view-deg", "5,1,nan"], ["'--view-deg'", "finite"]),
        (["--n-gcp", "3", "--view-deg", "60,1,192"], ["'--view-deg'", "(-45, 45)"]),
        (["--n-gcp", "3", "--node-lon-deg", "nan"], ["'--node-lon-deg'", "finite"]),
        (["--n-gcp", "3", "--sigma-world-m", "-1"], ["'--sigma-world-m'", ">= 0"]),
        (["--n-gcp", "3", "--eta-urad", "inf"], ["'--eta-urad'", "finite"]),
        (["--n-gcp", "3", "--preset", "nope"], ["'--preset'", "unknown sensor preset"]),
        (["--n-gcp", "3", "--trials", "0"], ["'--trials'", ">= 1"]),
        ([], ["--points or --n-gcp"]),
        (["--n-gcp", "3", "--points", "1,2"], ["--points or --n-gcp, not both"]),
    ],
)
def test_simulate_bad_options_are_usage_errors_nothing_written(tmp_path, bad, needles):
    png = tmp_path / "f.png"
    args = ["simulate", *bad, "--plot", str(png)]
    if "--trials" not in bad:
        args += ["--trials", "2"]
    _usage_error(run(args), "simulate", *needles)
    assert not png.exists() and list(tmp_path.iterdir()) == []


def test_simulate_help_gives_every_option_a_text():
    from pbsensor.cli.simulate import simulate

    for p in simulate.params:
        assert p.help and len(p.help) > 10, p.name
    text = run(["simulate", "--help"]).output
    for unit in ("(degrees)", "(pixels", "(metres)", "(µrad)", "(seconds)"):
        assert unit in text


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_simulate_progress_bar_only_on_a_terminal_and_fine_grained():
    from pbsensor.cli.simulate import _run_with_bar
    from pbsensor.refine.simulate import simulate

    tty = _Terminal()
    kwargs = dict(n_gcp=3, degree=2, trials=200, seed=0)
    res = _run_with_bar(simulate, "pleiades", (5, 1, 192), kwargs, tty)
    frames = [f for f in tty.getvalue().split("\r") if "trials" in f]
    assert len(frames) >= 21 and "100%" in frames[-1]
    assert res.trials == 200
    # stderr is not a terminal under CliRunner: no bar, the table only
    r = run(["simulate", "--n-gcp", "3", "-d", "2", "--trials", "50"])
    assert r.exit_code == 0 and r.stderr == "" and "loc. (m)" in r.stdout


# -- bad GCP files of every format through the CLI ----------------------------------

LOCAL_CS = 'LOCAL_CS["a",UNIT["metre",1]]'


def _feature(geom, props, fid=None):
    f = {"type": "Feature", "geometry": geom, "properties": props}
    if fid is not None:
        f["id"] = fid
    return f


def _pt(x=30.0, y=45.0, z=None):
    return {"type": "Point", "coordinates": [x, y] if z is None else [x, y, z]}


GEOJSON_BAD = {
    "not_json": ("{not json", ["not valid GeoJSON"]),
    "linestring": (
        {
            "type": "FeatureCollection",
            "features": [
                _feature(
                    {"type": "LineString", "coordinates": [[0, 0], [1, 1]]},
                    {"row": 1, "col": 2, "h": 0},
                )
            ],
        },
        ["record 1", "field 'geometry'", "Point"],
    ),
    "missing_row": (
        {"type": "FeatureCollection", "features": [_feature(_pt(), {"col": 2, "h": 0})]},
        ["record 1", "field 'properties.row'", "missing"],
    ),
    "non_numeric": (
        {
            "type": "FeatureCollection",
            "features": [
                _feature(_pt(), {"row": 1, "col": 2, "h": 0}),
                _feature(_pt(), {"row": 1, "col": "two", "h": 0}),
            ],
        },
        ["record 2", "field 'properties.col'", "'two'"],
    ),
    "no_height": (
        {"type": "FeatureCollection", "features": [_feature(_pt(), {"row": 1, "col": 2})]},
        ["record 1", "field 'properties.h'"],
    ),
    "duplicate": (
        {
            "type": "FeatureCollection",
            "features": [
                _feature(_pt(), {"id": "A", "row": 1, "col": 2, "h": 0}),
                _feature(_pt(), {"id": "A", "row": 3, "col": 4, "h": 0}),
            ],
        },
        ["record 2 (id A)", "field 'id'", "duplicate"],
    ),
    "outside": (
        {
            "type": "FeatureCollection",
            "features": [_feature(_pt(), {"id": "A", "row": 99999, "col": 2, "h": 0})],
        },
        ["record 1 (id A)", "field 'row'", "outside the image"],
    ),
    "geocentric_crs_member": (
        {
            "type": "FeatureCollection",
            "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::4978"}},
            "features": [_feature(_pt(), {"row": 1, "col": 2, "h": 0})],
        },
        ["field 'crs'", "geocentric"],
    ),
}


def _check_refine_fails(tmp_path, gcp, needles, extra=()):
    before = sorted(tmp_path.iterdir())
    out, rep = tmp_path / "out.json", tmp_path / "rep.csv"
    r = run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(gcp),
            "-o",
            str(out),
            "--report",
            str(rep),
            *extra,
        ]
    )
    line = _one_error_line(r, str(gcp), *needles)
    assert sorted(tmp_path.iterdir()) == before  # nothing written
    return line


@pytest.mark.parametrize("case", sorted(GEOJSON_BAD))
def test_bad_geojson_gcp_files(tmp_path, case):
    doc, needles = GEOJSON_BAD[case]
    g = tmp_path / "g.geojson"
    g.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    _check_refine_fails(tmp_path, g, needles)


def _ogr(
    path, driver, *, wkt="EPSG:4326", fields=("row", "col", "h"), geom="POINT (30 45)", values=None
):
    ogr = pytest.importorskip("osgeo.ogr")  # skip, not fail, without GDAL's bindings
    osr = pytest.importorskip("osgeo.osr")

    ogr.UseExceptions()
    ds = ogr.GetDriverByName(driver).CreateDataSource(str(path))
    srs = None
    if wkt is not None:
        srs = osr.SpatialReference()
        srs.SetFromUserInput(wkt)
    lyr = ds.CreateLayer("gcps", srs, ogr.wkbUnknown)
    for name in fields:
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for vals, g in values or [({n: 1.0 for n in fields}, geom)]:
        f = ogr.Feature(lyr.GetLayerDefn())
        for name, v in vals.items():
            f.SetField(name, v)
        f.SetGeometry(ogr.CreateGeometryFromWkt(g))
        lyr.CreateFeature(f)
    ds = None
    return path


OGR_BAD = {
    "missing_col": (dict(fields=("row", "h")), ["field 'col'", "missing field"]),
    "linestring": (
        dict(geom="LINESTRING (30 45, 31 46)"),
        ["record 1", "field 'geometry'", "Point"],
    ),
    "outside": (
        dict(
            values=[
                ({"row": 1.0, "col": 2.0, "h": 0.0}, "POINT (30 45)"),
                ({"row": 1.0, "col": 99999.0, "h": 0.0}, "POINT (30 45)"),
            ]
        ),
        ["record 2", "field 'col'", "outside the image"],
    ),
    "no_height": (dict(fields=("row", "col")), ["record 1", "field 'h'", "no height"]),
    "local_crs": (dict(wkt=LOCAL_CS), ["field 'crs'", "cannot be converted to WGS 84"]),
}


@pytest.mark.parametrize("driver, ext", [("ESRI Shapefile", ".shp"), ("GPKG", ".gpkg")])
@pytest.mark.parametrize("case", sorted(OGR_BAD))
def test_bad_shapefile_and_geopackage_gcp_files(tmp_path, driver, ext, case):
    kw, needles = OGR_BAD[case]
    g = _ogr(tmp_path / ("g" + ext), driver, **kw)
    _check_refine_fails(tmp_path, g, needles)


def test_shapefile_without_crs_and_bad_gcp_crs_override(tmp_path):
    g = _ogr(tmp_path / "g.shp", "ESRI Shapefile", wkt=None)
    _check_refine_fails(tmp_path, g, ["field 'crs'", "no CRS"])
    _check_refine_fails(tmp_path, g, ["field 'crs'", "vertical CRS"], ["--gcp-crs", "EPSG:5703"])


@pytest.mark.parametrize(
    "text, crs, needles",
    [
        (
            "id,row,col,x,y,h\nA,1,2,3,4,0\n",
            LOCAL_CS,
            ["field 'crs'", "cannot be converted to WGS 84"],
        ),
        (
            "id,row,col,x,y,h\nA,1,2,3,4,0\n",
            "IAU_2015:49900",
            ["field 'crs'", "cannot convert from CRS"],
        ),
        (
            "id,row,col,lon,lat,h\nA,1,2,30,45,0\n",
            "EPSG:32705",
            ["field 'crs'", "columns lon,lat hold degrees", "projected"],
        ),
        ("id,row,col,x,y,h\nA,1,2,3,4,0\n", "EPSG:4978", ["field 'crs'", "geocentric"]),
        ("id,row,col,x,y,h\nA,1,2,3,4,0\n", "EPSG:5703", ["field 'crs'", "vertical CRS"]),
    ],
)
def test_csv_with_a_crs_that_cannot_give_wgs84(tmp_path, text, crs, needles):
    g = tmp_path / "g.csv"
    g.write_text(text)
    _check_refine_fails(tmp_path, g, needles, ["--gcp-crs", crs])


def test_no_usable_gcp_line_is_short_for_many_gcps(tmp_path):
    s = pbsensor.load_scene("demo")
    n = 500
    rows = np.linspace(100, s.n_rows - 100, n)
    cols = np.linspace(100, s.n_cols - 100, n)
    truth = s.model.replace(attitude=s.model.attitude.corrected(pitch=[0.7]))
    lon, lat = truth.localize(rows, cols, 0.0)
    g = tmp_path / "g.csv"
    g.write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(f"G{k + 1},{rows[k]},{cols[k]},{lon[k]:.12f},{lat[k]:.12f},0\n" for k in range(n))
    )
    line = _check_refine_fails(
        tmp_path, g, [f"no usable GCP among {n}: {n} GCPs rejected", "(first: G1, "]
    )
    assert len(line) - len(str(g)) < 300


def test_yaw_advice_names_the_option(tmp_path):
    """The library's advice says ``refine_yaw=False``; the CLI user reads the option."""
    scene = pbsensor.load_scene("demo")
    truth = scene.model.replace(
        attitude=scene.model.attitude.corrected(roll=[20e-6, 4e-6, -1e-6], pitch=[-15e-6, 0, 3e-6])
    )
    rng = np.random.default_rng(1)
    n = 12
    r = rng.uniform(0, scene.n_rows - 1, n)
    c = rng.uniform(0, scene.n_cols - 1, n)
    h = rng.uniform(0, 1000, n)
    lon, lat = truth.localize(r, c, h)
    lat = lat + rng.normal(0, 0.5 / 111.2e3, n)
    lon = lon + rng.normal(0, 0.5 / 111.2e3 / np.cos(np.radians(lat)), n)
    r, c = r + rng.normal(0, 0.5, n), c + rng.normal(0, 0.5, n)
    gcp = tmp_path / "g.csv"
    rows = "".join(
        f"G{k},{r[k]:.17g},{c[k]:.17g},{lon[k]:.17g},{lat[k]:.17g},{h[k]:.17g}\n" for k in range(n)
    )
    gcp.write_text("id,row,col,lon,lat,h\n" + rows)
    res = run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(gcp),
            "--refine-yaw",
            "--gcp-sigma-px",
            "0.5",
            "--gcp-sigma-m",
            "0.5",
            "-o",
            str(tmp_path / "o.json"),
        ]
    )
    assert res.exit_code == 0, res.output
    assert "yaw is poorly determined" in res.output
    assert "(drop --refine-yaw)" in res.output and "refine_yaw=False" not in res.output
