"""Bundle adjustment (Rodrigues & Machado 2019, §3).

Statistics, recovery from noiseless GCPs, bad inputs.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pbsensor
from pbsensor.attitude.orbit_attitude import OrbitAttitude
from pbsensor.cli.bundle import bundle_workflow
from pbsensor.errors import BundleError
from pbsensor.geodesy.wgs84 import WGS84Earth
from pbsensor.io.sigmas import parse_sigmas
from pbsensor.platforms import PolynomialPlatform, UCLKeplerPlatform
from pbsensor.refine.adjustment import adjust, chi2_test
from pbsensor.refine.bundle import bundle_adjust
from pbsensor.refine.checkpoints import check_point_stats, rmse_lgs, z_score

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples" / "cbers2b_hrc"
E = WGS84Earth(mu=3.986005e14)
INS = pbsensor.Instrument(3.398, 10e-6, 12246, 0.000345, 6123.0)
DEG = np.pi / 180


# -- hand-computed small cases --------------------------------------------------
def test_weighted_constraint_mean_by_hand():
    """mu from l = (1, 2, 3, 6), sigma 1, with the constraint mu = 0 (sigma 1):
    mu = 12 / 5 = 2.4; Omega = 1.96 + 0.16 + 0.36 + 12.96 + 5.76 = 21.2; dof = 4 + 1 - 1
    = 4; sigma0^2 = 5.3; sigma_mu = sqrt(5.3 / 5); chi2(4; 0.95) = 9.4877 -> rejected."""
    r = adjust(
        lambda x: np.full(4, x[0]), [0.0], [1.0, 2.0, 3.0, 6.0], 1.0, prior=[0.0], sigma_prior=[1.0]
    )
    assert r.x[0] == pytest.approx(2.4, abs=1e-9)
    assert r.omega == pytest.approx(21.2, abs=1e-9)
    assert r.dof == 4 and r.n_constraints == 1
    assert r.sigma0_sq == pytest.approx(5.3, abs=1e-9)
    assert r.std[0] == pytest.approx(np.sqrt(1.06), abs=1e-9)
    assert r.chi2 == pytest.approx(21.2, abs=1e-9)
    assert r.chi2_critical == pytest.approx(9.4877, abs=1e-4)
    assert not r.chi2_accepted
    assert r.residuals.tolist() == pytest.approx([-1.4, -0.4, 0.6, 3.6])


def test_rmse_and_z_by_hand():
    d = [1.0, 2.0, 3.0, -1.0]
    assert rmse_lgs(d) == pytest.approx(np.sqrt(15 / 3))  # eq. 14
    # mean 1.25, s = sqrt(8.75 / 3), Z = 1.25 / (s / 2)
    assert z_score(d) == pytest.approx(1.25 / (np.sqrt(8.75 / 3) / 2))


def test_chi2_critical_values_of_table8():
    assert chi2_test(89.1743, 138)[1] == pytest.approx(166.4153, abs=1e-4)  # 70 GCPs
    assert chi2_test(45.1080, 68)[1] == pytest.approx(88.2502, abs=1e-4)  # 35 GCPs
    assert chi2_test(89.1743, 138)[2] and chi2_test(45.1080, 68)[2]


def test_parse_sigmas():
    assert parse_sigmas("position_m=3000,attitude_deg=4,d1_deg_s=free") == {
        "position_m": 3000.0,
        "attitude_deg": 4.0,
        "d1_deg_s": None,
    }
    with pytest.raises(BundleError, match="unknown key"):
        parse_sigmas("nonsense=3")
    with pytest.raises(BundleError, match="not a number"):
        parse_sigmas("X0_m=abc")
    with pytest.raises(BundleError, match="positive"):
        parse_sigmas("X0_m=-1")


# -- recovery from noiseless GCPs ----------------------------------------------
def _truth(platform_kind="kepler"):
    x0 = np.array([4658116.208, -5095195.554, -1885419.044])
    v0 = np.array([-2523.933, 316.761, -7115.968])
    kep = UCLKeplerPlatform(x0, v0, -0.369)
    att = OrbitAttitude.rodrigues_machado(
        -1.59466 * DEG, 0.108791 * DEG, (3.74884 * DEG, 2e-3 * DEG, -4e-4 * DEG)
    )
    if platform_kind == "polynomial":
        t = np.arange(-3, 9) - 0.369
        S, V = kep.position_velocity(t, E)
        kep = PolynomialPlatform.fit(t, S, V).platform
    return pbsensor.PushbroomModel(INS, kep, att, E, n_rows=12246)


def _gcps(model, n=40, seed=5):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0, 12245, n)
    c = rng.uniform(0, 12245, n)
    h = rng.uniform(900, 1400, n)
    lon, lat = model.localize(r, c, h)
    return r, c, lon, lat, h


def _perturb(
    model,
    dx=(150.0, -90.0, 60.0),
    dv=(0.3, -0.2, 0.1),
    datt_deg=(0.01, -0.008, 0.02),
    dyaw=(-2e-3 * DEG, 4e-4 * DEG),
):
    p, a = model.orbit, model.attitude
    if isinstance(p, UCLKeplerPlatform):
        p = UCLKeplerPlatform(np.add(p.x0, dx), np.add(p.v0, dv), p.t0)
    else:
        pos = np.array(p.position)
        pos[:, 0] += dx
        pos[:, 1] += dv
        p = PolynomialPlatform(pos, p.velocity, p.t_ref, sigma=p.sigma)
    yaw = list(a.yaw)
    a = OrbitAttitude(
        a.roll[0] + datt_deg[0] * DEG,
        a.pitch[0] + datt_deg[1] * DEG,
        (yaw[0] + datt_deg[2] * DEG, yaw[1] + dyaw[0], yaw[2] + dyaw[1]),
        a.order,
        a.axes,
    )
    return model.replace(orbit=p, attitude=a)


def test_recovers_attitude_exactly_from_noiseless_gcps():
    truth = _truth()
    g = _gcps(truth)
    start = _perturb(truth, dx=(0, 0, 0), dv=(0, 0, 0))
    fixed = ("X0", "Y0", "Z0", "V0X", "V0Y", "V0Z")
    res = bundle_adjust(start, *g, sigmas={"attitude_deg": None}, fixed=fixed)
    want = np.array([truth.attitude.roll[0], truth.attitude.pitch[0], *truth.attitude.yaw])
    got = np.array(
        [res.model.attitude.roll[0], res.model.attitude.pitch[0], *res.model.attitude.yaw]
    )
    assert np.abs(got - want).max() < 1e-9
    assert res.rmse_x_px < 1e-5 and res.rmse_y_px < 1e-5
    assert res.names == ("R0", "P0", "PSI0", "d1", "d2")


@pytest.mark.parametrize("kind", ["kepler", "polynomial"])
def test_full_adjustment_recovers_the_geometry(kind):
    """All Table 7 unknowns perturbed, Rodrigues & Machado's constraints, noiseless GCPs:
    the adjusted model reproduces the truth on the ground; parameters within 3 a-priori sigma."""
    truth = _truth(kind)
    g = _gcps(truth, n=70)
    start = _perturb(truth)
    res = bundle_adjust(start, *g)
    # not exactly 0: the constraints pull the poorly separable position/attitude/velocity
    # combinations towards the perturbed priors, at a (tiny) cost in image residuals
    assert res.rmse_x_px < 0.01 and res.rmse_y_px < 0.01
    cp = _gcps(truth, n=30, seed=9)
    c = check_point_stats(res.model, *cp)
    assert c.rmse_planimetric_m < 0.05
    c0 = check_point_stats(start, *cp)
    assert c0.rmse_planimetric_m > 100.0  # it really was perturbed
    # a-priori covariance (sigma0 = 1): the truth within 3 sigma of the estimate
    a = res.adjustment
    cov0 = a.cov / a.sigma0_sq
    truth_x = bundle_adjust(truth, *g, max_iter=1)  # evaluates the truth's parameters
    dx = (res.adjusted - truth_x.initial) / np.array(
        [
            1.0 if u in ("m", "m/s", "m/s2") else 1 / DEG
            for u in (pbsensor.io.sigmas.PARAMETERS[n][0] for n in res.names)
        ]
    )
    assert np.all(np.abs(dx) <= 3 * np.sqrt(np.diag(cov0)) + 1e-9)


def test_noisy_statistics_follow_the_prior():
    truth = _truth()
    r, c, lon, lat, h = _gcps(truth, n=70)
    rng = np.random.default_rng(11)
    res = bundle_adjust(
        _perturb(truth),
        r + rng.normal(0, 3, r.size),
        c + rng.normal(0, 3, r.size),
        lon,
        lat,
        h,
        sigmas={"image_px": 3},
    )
    a = res.adjustment
    assert a.dof == 140 + 9 - 11
    assert 0.6 < a.sigma0_sq < 1.5 and a.chi2 == pytest.approx(a.sigma0_sq * a.dof)
    assert 2.0 < res.rmse_y_px < 4.0
    assert res.rmse_x_mm == pytest.approx(res.rmse_x_px * 0.01)


# -- bad input -----------------------------------------------------------------
def test_singular_normal_matrix_names_the_parameters():
    truth = _truth()
    r, c, lon, lat, h = _gcps(truth, n=20)
    r = np.full_like(r, 5000.0)  # every GCP on one image line: d1, d2 undetermined
    lon, lat = truth.localize(r, c, h)
    with pytest.raises(BundleError, match="singular normal matrix.*d[12]"):
        bundle_adjust(
            truth, r, c, lon, lat, h, fixed=("X0", "Y0", "Z0", "V0X", "V0Y", "V0Z", "R0", "P0")
        )


def test_too_few_observations():
    truth = _truth()
    g = _gcps(truth, n=2)
    with pytest.raises(BundleError, match="too few observations"):
        bundle_adjust(
            truth, *g, sigmas={"position_m": None, "velocity_m_s": None, "attitude_deg": None}
        )


def test_gcp_far_outside_the_scene():
    truth = _truth()
    r, c, lon, lat, h = _gcps(truth, n=10)
    lon = lon.copy()
    lon[3] += 2.0  # 200 km away
    with pytest.raises(pbsensor.GcpError, match="id 4.*far outside the scene"):
        bundle_adjust(truth, r, c, lon, lat, h)
    r = r.copy()
    r[0] = 50000.0
    with pytest.raises(pbsensor.GcpError, match="row 50000 is far outside the image"):
        bundle_adjust(truth, r, c, lon, lat, h)


def test_platform_without_parameters():
    m = pbsensor.load_scene("demo").model
    with pytest.raises(BundleError, match="ucl_kepler"):
        bundle_adjust(m, [1.0], [1.0], [30.0], [45.0], [0.0])


# -- the command and the example -----------------------------------------------
def test_bundle_command_writes_scene_and_report(tmp_path):
    out, rep = tmp_path / "adj.json", tmp_path / "report.json"
    text = bundle_workflow(
        str(EX / "scene_kepler.json"),
        str(EX / "gcp70.csv"),
        str(EX / "check43.csv"),
        output=str(out),
        report=str(rep),
    )
    assert "166.4153" in text and "Table 9" in text and "Table 10" in text
    doc = json.loads(rep.read_text())
    assert doc["adjustment"]["degrees_of_freedom"] == 138
    assert doc["check_points"]["n"] == 43
    adj = pbsensor.load_scene(out)
    assert adj.model.orbit.x0 != pbsensor.load_scene(EX / "scene_kepler.json").model.orbit.x0
    # state vectors are converted to the Kepler platform of the previous sample
    text2 = bundle_workflow(
        str(EX / "scene_state_vectors.json"), str(EX / "gcp35.csv"), sigmas={"image_px": 3}
    )
    assert "t = -0.369 s" in text2
    with pytest.raises(pbsensor.PbsensorError):
        bundle_workflow(str(EX / "scene_kepler.json"), str(EX / "gcp70.csv"), sigmas={"bogus": 1})
    assert not (tmp_path / "never.json").exists()


def test_bad_gcp_file_is_a_clean_error(tmp_path):
    bad = tmp_path / "g.csv"
    bad.write_text("id,row,col,lon,lat,h\nA,1,2,-47.6,-15.4,abc\n")
    with pytest.raises(pbsensor.PbsensorError, match="g.csv"):
        bundle_workflow(str(EX / "scene_kepler.json"), str(bad))


@pytest.mark.slow
def test_example_runs_and_both_platforms_agree():
    proc = subprocess.run(
        [sys.executable, str(EX / "run.py")], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for s in ("Table 8", "166.4153", "88.2502", "Table 9", "Table 10", "Exp. 4"):
        assert s in out
    rm = [
        float(x)
        for line in out.splitlines()
        if line.strip().startswith("Resulting RMSE")
        for x in line.split()[3:]
    ]
    assert len(rm) == 4 and abs(rm[0] - rm[1]) < 0.1 and abs(rm[2] - rm[3]) < 0.1
    assert all(5.0 < x < 20.0 for x in rm)


# -- the real command line (no stand-in for bundle_workflow) ---------------------
def _cli(*args):
    from click.testing import CliRunner

    from pbsensor.cli.main import cli

    return CliRunner().invoke(cli, list(args))


def test_cli_bundle_reports_without_output_and_takes_sigmas_text():
    base = [
        "bundle",
        "--scene",
        str(EX / "scene_kepler.json"),
        "--gcp",
        str(EX / "gcp70.csv"),
        "--check",
        str(EX / "check43.csv"),
    ]
    r3 = _cli(*base, "--sigmas", "image_px=3")
    assert r3.exit_code == 0, r3.output
    assert "Table 8" in r3.stdout and "Table 10" in r3.stdout
    r1 = _cli(*base, "--sigmas", "image_px=1")
    assert r1.exit_code == 0

    def s0(out):
        line = next(ln for ln in out.splitlines() if ln.strip().startswith("sigma0^2 a post"))
        return float(line.split()[-1])

    # 3 px of image noise: sigma0^2 ~ 1 with image_px=3, ~ 9 with image_px=1
    assert 0.5 < s0(r3.stdout) < 1.5 and 6 < s0(r1.stdout) < 12
    bad = _cli(*base, "--sigmas", "image_px=abc")  # a bad option: click's usage error
    assert bad.exit_code == 2 and bad.stdout == "" and "Traceback" not in bad.output
    (line,) = bad.stderr.splitlines()  # one line (pbsensor.cli.safety)
    assert line.startswith(
        "Error: Invalid value for '--sigmas': bad sigma text: image_px: 'abc' is not a number "
    ) and line.endswith(" bundle --help)")


@pytest.mark.parametrize(
    "extra", [["--plot", "p.png"], ["--degree", "2"], ["--refine-yaw"], ["--gcp-sigma-px", "3"]]
)
def test_cli_bundle_refuses_options_that_do_not_apply(extra, tmp_path):
    r = _cli(
        "bundle",
        "--scene",
        str(EX / "scene_kepler.json"),
        "--gcp",
        str(EX / "gcp35.csv"),
        *extra,
    )
    assert r.exit_code == 2 and r.stdout == "" and "Traceback" not in r.output
    err = r.stderr.splitlines()[-1]
    assert f"No such option '{extra[0]}'" in err and "it is an option of: pbsensor refine" in err


def test_cli_bundle_check_point_far_outside_is_refused(tmp_path):
    chk = tmp_path / "chk.csv"
    chk.write_text((EX / "check43.csv").read_text() + "X1,500,500,-40.0,-15.4,1000\n")
    rep = tmp_path / "rep.json"
    r = _cli(
        "bundle",
        "--scene",
        str(EX / "scene_kepler.json"),
        "--gcp",
        str(EX / "gcp70.csv"),
        "--check",
        str(chk),
        "--report",
        str(rep),
    )
    assert r.exit_code == 2 and "record id X1" in r.stderr and "far outside" in r.stderr
    assert not rep.exists()


def test_cli_bundle_warns_when_the_gcps_do_not_determine_the_solution(tmp_path):
    few = tmp_path / "two.csv"
    few.write_text("".join((EX / "gcp70.csv").read_text().splitlines(True)[:3]))
    r = _cli(
        "bundle",
        "--scene",
        str(EX / "scene_kepler.json"),
        "--gcp",
        str(few),
        "--check",
        str(EX / "check43.csv"),
    )
    # two GCPs: refused (issue 13: it "succeeded" on the a-priori constraints alone)
    assert r.exit_code == 2 and r.stdout == ""
    (line,) = r.stderr.splitlines()
    assert "too few observations: 2 GCPs" in line and "at least 3" in line
    # the well-determined case has no such warning
    r70 = _cli(
        "bundle",
        "--scene",
        str(EX / "scene_kepler.json"),
        "--gcp",
        str(EX / "gcp70.csv"),
    )
    assert "WARNING" not in r70.stdout


def test_cli_refine_checks_every_output_before_writing(tmp_path):
    out = tmp_path / "refined.json"
    r = _cli(
        "refine",
        "--scene",
        "demo",
        "--gcp",
        str(ROOT / "tests" / "data" / "gcps" / "demo_gcps.csv"),
        "-o",
        str(out),
        "--report",
        str(tmp_path / "nodir" / "r.csv"),
    )
    assert r.exit_code == 2 and "folder" in r.stderr and "does not exist" in r.stderr
    assert r.stderr.count("\n") == 1 and not out.exists()


def test_rpc_fit_refuses_to_extrapolate_state_vectors(tmp_path):
    d = json.loads((EX / "scene_state_vectors.json").read_text())
    o = d["orbit"]
    keep = [i for i, t in enumerate(o["times_s"]) if t <= 1.7]
    for k in ("times_s", "positions_m", "velocities_m_s"):
        o[k] = [o[k][i] for i in keep]
    sc = tmp_path / "short.json"
    sc.write_text(json.dumps(d))
    with pytest.raises(pbsensor.RpcError, match="no data for rows"):
        pbsensor.fit_rpc(pbsensor.load_scene(sc))
    out = tmp_path / "x_RPC.TXT"
    r = _cli("rpc", "--scene", str(sc), "-o", str(out))
    assert r.exit_code == 2 and "extrapolation" in r.stderr and not out.exists()


def test_bundle_adjust_reports_progress_and_can_be_cancelled():
    from pbsensor.errors import Cancelled
    from pbsensor.io.gcps import read_gcps
    from pbsensor.refine.bundle import bundle_input

    model, note = bundle_input(pbsensor.load_scene(EX / "scene_state_vectors.json").model)
    assert isinstance(model.orbit, UCLKeplerPlatform) and "state vectors" in note
    g = read_gcps(EX / "gcp35.csv")
    seen = []
    res = bundle_adjust(
        model, g.row, g.col, g.lon_deg, g.lat_deg, g.h, progress=lambda f: seen.append(f)
    )
    assert seen and all(0 <= f <= 1 for f in seen) and res.adjustment.iterations >= 1
    with pytest.raises(Cancelled):
        bundle_adjust(model, g.row, g.col, g.lon_deg, g.lat_deg, g.h, progress=lambda f: False)
