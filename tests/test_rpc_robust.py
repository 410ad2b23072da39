"""Outliers in the vendor-RPC bias correction (issue 13, item 5): the robust rule of
the attitude refinement (externally studentised residuals, redundancy-aware)."""

import numpy as np
import pytest
from click.testing import CliRunner

import pbsensor
from pbsensor.cli.main import cli
from pbsensor.errors import GcpError
from pbsensor.io.rpc_files import write_rpc
from pbsensor.refine.rpc_bias import refine_rpc

SHIFT = (3.2, -1.5)  # the true bias (row, col), px


@pytest.fixture(scope="module")
def demo_rpc():
    return pbsensor.fit_rpc(pbsensor.load_scene("demo"))[0]


def _gcps(rpc, n=12, noise_px=0.3, seed=7):
    """GCPs that see the RPC shifted by SHIFT, with Gaussian noise of ``noise_px``."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(500, rpc.extent_rows - 500, n)
    c = rng.uniform(500, rpc.extent_cols - 500, n)
    lon, lat = rpc.localize(r, c, 0.0)
    r = r + SHIFT[0] + rng.normal(0, noise_px, n)
    c = c + SHIFT[1] + rng.normal(0, noise_px, n)
    return r, c, lon, lat, np.zeros(n)


def _shift(rep):
    return rep.params["row_shift_px"], rep.params["col_shift_px"]


def test_clean_gcps_reject_nothing(demo_rpc):
    _, rep = refine_rpc(demo_rpc, *_gcps(demo_rpc), "shift")
    assert rep.rejected == () and rep.warnings == ()
    assert _shift(rep) == pytest.approx(SHIFT, abs=0.3)


@pytest.mark.parametrize("off_px", [50.0, 16800.0])
def test_one_gross_gcp_is_rejected_and_does_not_move_the_correction(demo_rpc, off_px):
    r, c, lon, lat, h = _gcps(demo_rpc)
    _, clean = refine_rpc(demo_rpc, r, c, lon, lat, h, "shift")
    r = r.copy()
    k = int(np.argmin(r))  # the row stays inside the image with the offset
    r[k] += off_px
    ids = [f"g{i}" for i in range(r.size)]
    _, rep = refine_rpc(demo_rpc, r, c, lon, lat, h, "shift", ids=ids)
    assert [i for i, _ in rep.rejected] == [ids[k]]
    assert "sigmas off" in rep.rejected[0][1]
    # the same correction as without the outlier (the mean of the others)
    assert _shift(rep) == pytest.approx(_shift(clean), abs=0.05)
    assert rep.to_dict()["rms_after_px"] < 1.0
    assert rep.to_dict()["gcps"][k]["used"] is False


def test_affine_rejects_the_outlier_too(demo_rpc):
    r, c, lon, lat, h = _gcps(demo_rpc, n=15)
    c = c.copy()
    c[3] -= 80.0
    _, rep = refine_rpc(demo_rpc, r, c, lon, lat, h, "affine", ids=list("abcdefghijklmno"))
    assert [i for i, _ in rep.rejected] == ["d"]
    assert rep.params["a0_px"] + rep.params["a1"] * 0 == pytest.approx(SHIFT[0], abs=1.0)


def test_no_rejection_without_redundancy(demo_rpc):
    """Two GCPs for a shift: one wrong one cannot be told from the right one (a
    warning); 50 px apart, they are no consistent set (an error)."""
    r, c, lon, lat, h = _gcps(demo_rpc, n=2)
    r = r.copy()
    r[0] += 10.0
    _, rep = refine_rpc(demo_rpc, r, c, lon, lat, h, "shift")
    assert rep.rejected == ()
    assert rep.warnings and "times what a GCP accuracy" in rep.warnings[0]
    r[0] += 40.0
    with pytest.raises(GcpError, match="no consistent set of GCPs"):
        refine_rpc(demo_rpc, r, c, lon, lat, h, "shift")


def test_nothing_consistent_is_an_error(demo_rpc):
    r, c, lon, lat, h = _gcps(demo_rpc, n=10)
    r = r.copy()
    r[:4] += np.array([40.0, -90.0, 150.0, -220.0])  # 40 % outliers, beyond the 20 % budget
    with pytest.raises(GcpError, match="no consistent set of GCPs"):
        refine_rpc(demo_rpc, r, c, lon, lat, h, "shift", path="g.csv")


def test_rms_far_above_the_stated_accuracy_warns(demo_rpc):
    g = _gcps(demo_rpc, noise_px=6.0)
    _, rep = refine_rpc(demo_rpc, *g, "shift", gcp_sigma_px=1.0)
    assert rep.warnings and "check the GCPs" in rep.warnings[0]
    _, rep = refine_rpc(demo_rpc, *g, "shift", gcp_sigma_px=6.0)
    assert rep.warnings == ()


def _write(path, r, c, lon, lat, h):
    lines = ["id,row,col,lon,lat,h"]
    for i in range(r.size):
        lines.append(",".join([f"g{i}"] + [repr(float(a[i])) for a in (r, c, lon, lat, h)]))
    path.write_text("\n".join(lines) + "\n")


def test_cli_reports_the_rejected_gcp_and_exits_2_when_nothing_is_consistent(tmp_path, demo_rpc):
    write_rpc(demo_rpc, tmp_path / "in_RPC.TXT")
    r, c, lon, lat, h = _gcps(demo_rpc)
    r = r.copy()
    r[2] += 50.0
    _write(tmp_path / "g.csv", r, c, lon, lat, h)
    out = tmp_path / "out_RPC.TXT"
    args = ["refine-rpc", "--rpc", str(tmp_path / "in_RPC.TXT"), "--gcp", str(tmp_path / "g.csv")]
    res = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert res.stderr.startswith("Warning: GCP g2 rejected: residual")
    assert "rejected: residual" in res.stdout and out.exists()
    out.unlink()
    r[:5] += np.array([40.0, -90.0, 150.0, -220.0, 300.0])
    _write(tmp_path / "g.csv", r, c, lon, lat, h)
    res = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert res.exit_code == 2 and not out.exists()
    (line,) = res.stderr.splitlines()
    assert line.startswith("Error: ") and "no consistent set of GCPs" in line
