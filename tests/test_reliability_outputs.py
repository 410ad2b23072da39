"""Issue 13, second round: a command's outputs are replaced all together or not at all.

The output guard moves every existing target aside to a backup (same folder), renames
every temporary onto its target, then deletes the backups; when a rename fails, the
targets already renamed get their backups back.  The failures are real ones: a target
that turns into a folder between the check and the commit, and a rename refused by the
operating system (``os.replace`` raising on its n-th call, as a full or read-only file
system would).
"""

from __future__ import annotations

import os

import pytest

from pbsensor.errors import InputError
from pbsensor.io import outputs as outputs_mod
from pbsensor.io.atomic import LIVE_TEMPORARIES, write_atomic
from pbsensor.io.outputs import OutputGuard


def _three(tmp_path):
    a, b, c = (str(tmp_path / n) for n in ("a.txt", "b.txt", "c.txt"))
    return a, b, c


def test_second_target_turned_folder_leaves_the_first_as_it_was(tmp_path):
    a, b, c = _three(tmp_path)
    with open(a, "w") as f:
        f.write("old a")
    with pytest.raises(InputError, match="b.txt: cannot write: .*no output replaced"):
        with OutputGuard(outputs={"-o": a, "--report": b, "--plot": c}):
            write_atomic(a, "new a")
            write_atomic(b, "new b")
            write_atomic(c, "new c")
            os.mkdir(b)  # the target becomes a folder after the check: 2nd rename fails
    assert open(a).read() == "old a"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]  # no temporary, no backup
    assert os.path.isdir(b) and not os.path.exists(c)
    assert not LIVE_TEMPORARIES


@pytest.mark.parametrize("fail_at", [1, 2, 3, 4, 5])
def test_any_failing_rename_restores_every_target(tmp_path, monkeypatch, fail_at):
    """Targets a and b exist, c does not: renames are 2 backups then 3 temporaries;
    whichever fails, a and b keep their old content and c is not created."""
    a, b, c = _three(tmp_path)
    for p in (a, b):
        with open(p, "w") as f:
            f.write("old " + os.path.basename(p))
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append((src, dst))
        if len(calls) == fail_at:
            raise OSError(28, "No space left on device")
        return real(src, dst)

    with pytest.raises(InputError, match="No space left on device; no output replaced"):
        with OutputGuard(outputs={"-o": a, "--report": b, "--plot": c}):
            write_atomic(a, "new a")
            write_atomic(b, "new b")
            write_atomic(c, "new c")
            monkeypatch.setattr(outputs_mod.os, "replace", replace)
    monkeypatch.setattr(outputs_mod.os, "replace", real)
    assert open(a).read() == "old a.txt" and open(b).read() == "old b.txt"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]
    assert len(calls) >= fail_at


def test_success_replaces_all_and_leaves_no_backup(tmp_path):
    a, b, c = _three(tmp_path)
    for p in (a, b, c):
        with open(p, "w") as f:
            f.write("old")
    link = tmp_path / "link.txt"
    link.symlink_to(c)
    with OutputGuard(outputs={"-o": a, "--report": b, "--plot": str(link)}):
        write_atomic(a, "new a")
        write_atomic(b, "new b")
        write_atomic(link, "new c")
    assert [open(p).read() for p in (a, b, c)] == ["new a", "new b", "new c"]
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt", "c.txt", "link.txt"]
    assert link.is_symlink()


def test_a_failing_refine_output_on_the_command_line_keeps_the_old_files(tmp_path, monkeypatch):
    """refine -o out.json --report r.csv (writes r.csv, r.summary.json, out.json): the
    last rename fails; the three old files are all still there, unchanged."""
    from click.testing import CliRunner

    import pbsensor
    from pbsensor.cli.main import cli

    demo = pbsensor.load_scene("demo")
    r = [3000.0, 12000.0, 21000.0, 32000.0, 8000.0]
    c = [2000.0, 9000.0, 20000.0, 27000.0, 15000.0]
    lon, lat = demo.model.localize(r, c, 0.0)
    g = tmp_path / "g.csv"
    g.write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(f"{k},{r[k]},{c[k]},{float(lon[k])!r},{float(lat[k])!r},0\n" for k in range(5))
    )
    olds = {n: f"old {n}\n" for n in ("out.json", "r.csv", "r.summary.json")}
    for n, t in olds.items():
        (tmp_path / n).write_text(t)
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 6:  # 3 backups, then the third temporary
            raise OSError(5, "Input/output error")
        return real(src, dst)

    monkeypatch.setattr(outputs_mod.os, "replace", replace)
    res = CliRunner().invoke(
        cli,
        ["refine", "--scene", "demo", "--gcp", str(g), "-o", str(tmp_path / "out.json")]
        + ["--report", str(tmp_path / "r.csv")],
        prog_name="pbsensor",
    )
    monkeypatch.setattr(outputs_mod.os, "replace", real)
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.stderr
    assert "no output replaced" in res.stderr and len(calls) == 6 + 3  # + 3 restorations
    assert {p.name: p.read_text() for p in tmp_path.iterdir() if p.name != "g.csv"} == olds


def test_an_interruption_after_the_commit_says_the_outputs_were_written(tmp_path):
    """SIGTERM after the outputs were renamed into place (while the command still
    prints): the line says so, never "no output written"; the new file is whole."""
    import signal
    import subprocess
    import sys
    import textwrap
    import time
    from pathlib import Path

    script = textwrap.dedent(
        f"""
        import sys, time, click
        from pbsensor.cli import safety
        from pbsensor.io.atomic import write_atomic

        @click.command()
        @click.option("-o", "output")
        def slow(output):
            with safety.guard(outputs={{"-o": output}}):
                write_atomic(output, "new\\n")
            open({str(tmp_path / "committed")!r}, "w").close()
            time.sleep(60)

        safety.run(slow.main, sys.argv[1:], "slow", None, {{}})
        """
    )
    out = tmp_path / "out.txt"
    out.write_text("old\n")
    p = subprocess.Popen(
        [sys.executable, "-c", script, "-o", str(out)],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    for _ in range(600):
        if (tmp_path / "committed").exists():
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143
    assert err.splitlines() == ["Error: interrupted by SIGTERM; 1 output(s) already written"]
    assert out.read_text() == "new\n"
    assert sorted(os.listdir(tmp_path)) == ["committed", "out.txt"]
