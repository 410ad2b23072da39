"""Every command on every hostile input (issue 13): the corpus and the properties.

The corpus (``tests/hostile/corpus.py``) crosses every command of ``COMMANDS`` with
hostile files in each of its input slots, outputs that collide with inputs or with each
other or cannot be written, and hostile values of its options.  Every case must keep
the command line's promise:

* exit status 0 or 2, and no traceback (no exception escapes click);
* on failure: exactly one stderr line, ``Error: ...``, and nothing written (no new
  file in the case folder, no temporary left);
* on success: only ``Warning:``/``note:`` lines on stderr, and new files only among the
  command's declared outputs (no hidden temporary);
* every input file byte-identical afterwards (an ``--into`` target may be rewritten on
  success only).

The cases marked ``slow`` are the ones that may run a whole command.  The property part
(hypothesis) checks the strict parsers and the output guard on generated input.
"""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from hostile import corpus
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbsensor._limits import loads_json, parse_number
from pbsensor.cli.main import cli
from pbsensor.errors import InputError
from pbsensor.io.outputs import OutputGuard
from pbsensor.io.points_csv import read_points_csv

pytest.importorskip("rasterio")

CASES = corpus.cases()
#: the tally the session reports (cases run, clean errors, inputs unchanged)
TALLY = {"cases": 0, "exit_0": 0, "clean_errors": 0, "inputs_unchanged": 0}


@pytest.fixture(scope="module", autouse=True)
def _write_tally():
    """With ``PBSENSOR_CORPUS_TALLY=FILE``, the tally of the cases run is written there
    as JSON when the module ends (the counts a report gives)."""
    yield
    target = os.environ.get("PBSENSOR_CORPUS_TALLY")
    if target:
        import json

        Path(target).write_text(json.dumps(TALLY) + "\n")


@pytest.fixture(scope="session")
def library(tmp_path_factory):
    return corpus.build_library(tmp_path_factory.mktemp("hostile_library"))


def test_the_corpus_is_large_and_covers_every_command():
    from pbsensor.cli.main import COMMANDS

    assert len(CASES) >= 300
    assert {c.command for c in CASES} == set(COMMANDS)
    assert len({c.id for c in CASES}) == len(CASES)  # ids are unique
    fast = [c for c in CASES if not c.slow]
    assert len(fast) >= 300 and {c.command for c in fast} == set(COMMANDS)


def _check(case, res, before, after, folder):
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        f"{case.id}: {type(res.exception).__name__}: {res.exception}"
    )
    assert res.exit_code in (0, 2), (case.id, res.exit_code, res.stderr)
    if case.must_fail:  # a collision or an unwritable output: refused, always
        assert res.exit_code == 2, (case.id, res.stdout[-300:])
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout, case.id
    lines = res.stderr.splitlines()
    inputs = {n: h for n, h in before.items() if n in after and after[n] == h}
    if res.exit_code == 2:
        assert len(lines) == 1 and lines[0].startswith("Error: "), (case.id, res.stderr)
        assert set(after) == set(before), (case.id, sorted(set(after) ^ set(before)))
        assert after == before, (case.id, "an input changed")
    else:
        assert all(ln.startswith(("Warning: ", "note: ")) for ln in lines), (case.id, lines)
        new = set(after) - set(before)
        # an output folder (catalog -o DIR) holds what it writes
        outside = {n for n in new if not any(n.startswith(o + "/") for o in case.outputs)}
        assert outside <= set(case.outputs), (case.id, sorted(outside - set(case.outputs)))
        changed = {n for n in before if after.get(n) != before[n]}
        assert changed <= set(case.outputs) | set(case.in_place), (case.id, sorted(changed))
    return len(inputs) == len(before)


#: commands that need an optional package (GDAL's bindings for the warper, pystac for
#: STAC): without it, one line naming it and exit status 2
NEEDS = {"ortho": "osgeo", "catalog": "pystac"}


def _have(module):
    try:
        importlib.import_module(module)  # make test-no-gdal blocks osgeo
    except ImportError:
        return False
    return True


HAVE = {m: _have(m) for m in set(NEEDS.values())}


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.slow else []) for c in CASES],
)
def test_corpus(case, library, tmp_path, monkeypatch):
    """One case of the corpus (the module docstring says what is checked)."""
    folder = tmp_path / "case"
    corpus.prepare(case, library, folder)
    monkeypatch.chdir(folder)
    before = corpus.digest(folder)
    res = CliRunner().invoke(cli, [case.command, *case.args], prog_name="pbsensor")
    after = corpus.digest(folder)
    unchanged = _check(case, res, before, after, folder)
    if case.id.endswith("-baseline"):  # the good command line works (else nothing is tested)
        need = NEEDS.get(case.command)
        if need is not None and not HAVE[need]:  # a clean refusal instead
            assert res.exit_code == 2 and need in res.stderr, (case.id, res.stderr)
        else:
            assert res.exit_code == 0, (case.id, res.stderr)
    TALLY["cases"] += 1
    TALLY["exit_0" if res.exit_code == 0 else "clean_errors"] += 1
    TALLY["inputs_unchanged"] += bool(unchanged or res.exit_code == 0)


def pytest_terminal_summary_tally():  # pragma: no cover - printed by conftest if wanted
    return dict(TALLY)


# -- regression tests, one per class of the issue -----------------------------------


def _run(args, **kw):
    return CliRunner().invoke(cli, args, prog_name="pbsensor", **kw)


def test_data_loss_an_output_onto_an_input_is_refused(tmp_path):
    pts = tmp_path / "pts.csv"
    pts.write_text("row,col\n0,0\n")
    for spelling in (str(pts), str(tmp_path / "." / "pts.csv"), str(tmp_path / "ln.csv")):
        if spelling.endswith("ln.csv") and not os.path.lexists(spelling):
            os.link(pts, spelling)  # a hard link is the same file too
        res = _run(["locate", "--scene", "demo", str(pts), "-o", spelling])
        assert res.exit_code == 2 and "refusing to overwrite an input" in res.stderr
        assert pts.read_text() == "row,col\n0,0\n"


def test_data_loss_symlink_policy_follow_and_keep_the_link(tmp_path):
    pts = tmp_path / "pts.csv"
    pts.write_text("row,col\n0,0\n")
    target = tmp_path / "data" / "out.csv"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "out.csv"
    link.symlink_to(target)
    res = _run(["locate", "--scene", "demo", str(pts), "-o", str(link)])
    assert res.exit_code == 0, res.stderr
    assert link.is_symlink() and target.read_text().startswith("row,col,lon,lat")
    # a link onto an input is the input
    link2 = tmp_path / "in.csv"
    link2.symlink_to(pts)
    res = _run(["locate", "--scene", "demo", str(pts), "-o", str(link2)])
    assert res.exit_code == 2 and pts.read_text() == "row,col\n0,0\n"


def test_data_loss_read_only_output_is_refused(tmp_path):
    out = tmp_path / "out.csv"
    out.write_text("keep\n")
    out.chmod(0o444)
    res = _run(["locate", "--scene", "demo", "-o", str(out)], input="row,col\n0,0\n")
    assert res.exit_code == 2 and "read-only" in res.stderr and out.read_text() == "keep\n"


def test_data_loss_a_failing_last_output_leaves_the_first_unwritten(tmp_path, demo):
    """refine whose summary path is a folder: nothing written (was: out.json written)."""
    r = [3000.0, 12000.0, 21000.0, 32000.0]
    c = [2000.0, 9000.0, 20000.0, 27000.0]
    lon, lat = demo.model.localize(r, c, 0.0)
    g = tmp_path / "g.csv"
    g.write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(f"{k},{r[k]},{c[k]},{lon[k]!r},{lat[k]!r},0\n" for k in range(4))
    )
    (tmp_path / "r.summary.json").mkdir()
    out = tmp_path / "out.json"
    res = _run(
        [
            "refine",
            "--scene",
            "demo",
            "--gcp",
            str(g),
            "-o",
            str(out),
            "--report",
            str(tmp_path / "r.csv"),
        ]
    )
    assert res.exit_code == 2 and "is a folder" in res.stderr and not out.exists()
    for args in (
        ["--report", str(out)],
        ["--plot", str(out)],
        ["--report", str(tmp_path / "x.csv"), "--plot", str(tmp_path / "x.summary.json")],
    ):
        res = _run(["refine", "--scene", "demo", "--gcp", str(g), "-o", str(out), *args])
        assert res.exit_code == 2 and "twice" in res.stderr and not out.exists(), res.stderr


def test_data_loss_geoloc_vrt_onto_its_image(tmp_path):
    img = tmp_path / "img.tif"
    img.write_bytes(b"II*\x00precious")
    res = _run(["geoloc", "--image", str(img), "-o", str(img)])
    assert res.exit_code == 2 and img.read_bytes() == b"II*\x00precious"


def test_signals_sigterm_during_a_long_write_leaves_no_temporary(tmp_path):
    """A command that writes slowly through the guard gets SIGTERM in the middle: exit
    143, one line, the temporary removed, the old file intact."""
    script = textwrap.dedent(
        f"""
        import sys, time, click
        from pbsensor.cli import safety
        from pbsensor.io.atomic import atomic_path

        @click.command()
        @click.option("-o", "output")
        @safety.files(outputs={{"-o": "output"}})
        def slow(output):
            with atomic_path(output) as tmp:
                with open(tmp, "w") as fh:
                    for i in range(600):
                        fh.write("x" * 100000); fh.flush()
                        if i == 2:
                            open({str(tmp_path / "started")!r}, "w").close()
                        time.sleep(0.05)

        safety.run(slow.main, sys.argv[1:], "slow", None, {{}})
        """
    )
    (tmp_path / "out.bin").write_text("old\n")
    p = subprocess.Popen(
        [sys.executable, "-c", script, "-o", str(tmp_path / "out.bin")],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    for _ in range(600):
        if (tmp_path / "started").exists():
            break
        time.sleep(0.05)
    assert any(n.startswith(".out.") for n in os.listdir(tmp_path))  # a temporary exists
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143 and err.splitlines() == [
        "Error: interrupted by SIGTERM; no output written"
    ]
    assert sorted(os.listdir(tmp_path)) == ["out.bin", "started"]
    assert (tmp_path / "out.bin").read_text() == "old\n"


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signals_on_a_real_command(tmp_path, sig, status):
    """geoloc at a fine step (seconds of work), interrupted: nothing left behind."""
    p = subprocess.Popen(
        [sys.executable, "-m", "pbsensor", "geoloc", "--step", "8", "-o", str(tmp_path / "g.vrt")],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    time.sleep(3.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:  # finished before the signal (a fast machine): nothing to see
        pytest.skip("the command finished before the signal")
    assert p.returncode == status, err
    assert len(err.splitlines()) == 1 and "interrupted by" in err
    assert os.listdir(tmp_path) == []


def test_tracebacks_become_one_line(tmp_path):
    big = "9" * 4500
    cases = {
        "scene.json": '{"pbsensor_scene": ' + big + "}",
        "deep.json": "[" * 50000 + "]" * 50000,
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        res = _run(["locate", "--scene", str(tmp_path / name)], input="row,col\n0,0\n")
        assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.stderr
        assert str(tmp_path / name) in res.stderr
    res = _run(["refine", "--scene", "demo", "--gcp", "x.csv", "-o", "o.json", "--eta-urad", "inf"])
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1


def test_stdout_full_or_closed(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    with open("/dev/full", "w") as full:
        p = subprocess.run(
            [sys.executable, "-m", "pbsensor", "footprint", "--scene", "demo"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
    assert p.returncode == 2 and p.stderr.splitlines() == [
        "Error: cannot write to standard output: No space left on device"
    ]
    # a closed pipe: the Unix convention, silent, 128 + SIGPIPE
    p = subprocess.run(
        f"{sys.executable} -m pbsensor footprint --scene demo | head -c 10 >/dev/null; "
        "exit ${PIPESTATUS[0]}",
        shell=True,
        executable="/bin/bash",
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert p.returncode in (0, 141) and p.stderr == ""


def test_unbounded_work_is_refused_before_it_starts():
    for args, words in [
        (["simulate", "--n-gcp", "4", "--trials", "1000000000000"], "PBSENSOR_MAX_TRIALS"),
        (["simulate", "--n-gcp", "1000000"], "PBSENSOR_MAX_GCPS"),
        (["simulate", "--n-gcp", "4", "--duration-s", "1e6"], "at most 21600"),
        (["geoloc", "--step", "1", "-o", "x.vrt"], "PBSENSOR_MAX_GRID_NODES"),
        (["simulate", "--n-gcp", "4", "--degree", "1000"], "at most 20"),
        (["scene", "--n-rows", "10000000000", "--dwell-time-s", "1e-6"], "2^31 - 1"),
        (["scene", "--n-rows", "10000000000"], "6 hours"),
        (["scene", "--duration-s", "1e9"], "6 hours"),
    ]:
        res = _run(args)
        assert res.exit_code == 2 and words in res.stderr, (args, res.stderr)
        assert len(res.stderr.splitlines()) == 1
    from pbsensor.refine.options import RefineOptions

    with pytest.raises(ValueError, match="at most 20"):
        RefineOptions(degree=1000)


def test_accepted_garbage_is_refused(tmp_path):
    for args, stdin, words in [
        (["locate"], "row,col,h\n0,0,-10000000\n", "outside [-12000, 100000] m"),
        (["locate", "--height", "-1e7"], "row,col\n0,0\n", "outside [-12000"),
        (["locate", "--height", "nan"], "row,col\n0,0\n", "not a finite number"),
        (["project"], "lon,lat\n-149.4,-90.0098\n", "outside [-90, 90]"),
        (["locate"], "row,col\n1_000,0\n", "expected a number, got '1_000'"),
        (["project"], "lon,lat\n-149.4,12.5 degrees north\n", "expected a number"),
        (["locate"], "row,col,col\n0,0,0\n", "appears twice"),
        (["geoloc", "--height", "-1e7", "-o", str(tmp_path / "g.vrt")], None, "outside"),
        (
            ["rpc", "--height-range", "-9e6,-8e6", "-o", str(tmp_path / "r_RPC.TXT")],
            None,
            "outside",
        ),
        (
            ["rpc", "--height-range", "1000,2000", "-o", str(tmp_path / "r_RPC.TXT")],
            None,
            "does not contain the scene's reference height",
        ),
        (["scene", "--dwell-time-s", "1e-300"], None, "line period"),
    ]:
        res = _run(args, input=stdin)
        assert res.exit_code == 2 and words in res.stderr, (args, res.stderr)
        assert len(res.stderr.splitlines()) == 1
    assert os.listdir(tmp_path) == []


def test_number_options_are_strict():
    """click takes what Python's float()/int() take (``1_000``); pbsensor does not, for
    every command's number options (``LazyGroup.get_command``)."""
    for args in (
        ["locate", "--height", "1_000"],
        ["scene", "--n-cols", "1_000"],
        ["geoloc", "--step", "1_0", "-o", "g.vrt"],
        ["simulate", "--trials", "1_000"],
    ):
        res = _run(args, input="row,col\n0,0\n")
        assert res.exit_code == 2 and "'1_" in res.stderr, (args, res.stderr)
        assert len(res.stderr.splitlines()) == 1


def test_error_format_usage_errors_are_one_line():
    for args in (["locate", "--bogus"], ["locate", "--plot", "x"], ["nosuch"], ["refine"]):
        res = _run(args)
        assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.stderr
        assert res.stderr.startswith("Error: ") and "Usage:" not in res.stderr


def test_error_format_no_library_warning_on_stderr(tmp_path):
    """rasterio's NotGeoreferencedWarning (a raster with no georeferencing) never shows."""
    import rasterio

    import pbsensor

    demo = pbsensor.load_scene("demo")
    img = tmp_path / "img.tif"
    with rasterio.open(
        img,
        "w",
        driver="GTiff",
        width=demo.n_cols,
        height=demo.n_rows,
        count=1,
        dtype="uint8",
        tiled=True,
        sparse_ok=True,
    ):
        pass
    res = _run(["rpc", "--scene", "demo", "--into", str(img)])
    assert res.exit_code == 0 and res.stderr == "", res.stderr
    res = _run(["geoloc", "--image", str(img), "--step", "2048", "-o", str(tmp_path / "g.vrt")])
    assert res.exit_code == 0 and res.stderr == "", res.stderr


# -- properties (hypothesis) --------------------------------------------------------

_PROPS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_PROPS
@given(st.text(max_size=80))
def test_parse_number_is_strict_and_never_crashes(text):
    try:
        v = parse_number(text, path="f", record=1, field="x")
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    t = text.strip()
    assert v == float(t) and "_" not in t and not any(ch.isalpha() and ch not in "eE" for ch in t)


@_PROPS
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_parse_number_round_trips_finite_floats(x):
    assert parse_number(repr(x)) == x


@_PROPS
@given(
    st.recursive(
        st.none()
        | st.booleans()
        | st.integers()
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(max_size=5),
        lambda kids: (
            st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=3), kids, max_size=3)
        ),
        max_leaves=20,
    )
)
def test_loads_json_accepts_what_json_writes_within_the_limits(doc):
    import json

    text = json.dumps(doc)
    try:
        assert loads_json(text) == json.loads(text)
    except InputError as exc:
        assert "digits" in str(exc)  # only an integer past the limit is refused


@_PROPS
@given(st.text(alphabet=st.sampled_from(list('[]{}",:0123456789eE.-+ ntrufalsNI\\')), max_size=200))
def test_loads_json_never_crashes(text):
    try:
        loads_json(text, path="f.json")
    except InputError as exc:
        assert str(exc).startswith("f.json: ") and "\n" not in str(exc)


@_PROPS
@given(st.text(alphabet=st.sampled_from(list('rowclh,\n"0123456789.e-+_ nafi')), max_size=300))
def test_points_csv_never_crashes(text):
    try:
        read_points_csv(text, "p.csv", ["row", "col"], {"h": 0.0})
    except InputError as exc:
        assert str(exc).startswith("p.csv") and "\n" not in str(exc)


@settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.sampled_from(["./", "sub/../", "", ".//"]), min_size=1, max_size=4))
def test_output_guard_sees_every_spelling_of_an_input(tmp_path, parts):
    (tmp_path / "sub").mkdir(exist_ok=True)
    f = tmp_path / "in.csv"
    f.write_text("x")
    spelled = str(tmp_path) + "/" + "".join(parts) + "in.csv"
    with pytest.raises(InputError, match="refusing to overwrite an input"):
        OutputGuard(inputs={"INPUT": str(f)}, outputs={"-o": spelled}).check()
    with pytest.raises(InputError, match="twice"):
        OutputGuard(
            outputs={"-o": str(tmp_path / "o.csv"), "--report": spelled.replace("in.csv", "o.csv")}
        ).check()
