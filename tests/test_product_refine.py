"""Refinement of real products: a roll/pitch correction composed on top of the product's
own attitude (``ProductModel.with_attitude_correction``).

Truths, independent of the physical model being refined:

* WorldView: the vendor's own RPB in the same file (``pbsensor.io.rpc_files.read_rpc``)
  with a known image shift (+3 rows, -2 cols): GCPs made from it bring independent
  check points back to <= 0.6 px RMS (the model agrees with its RPB to well under
  1 px, so the shift is what the refinement must remove);
* SPOT 6: GCPs from its own model, shifted the same way, and GCPs from a model with a
  known correction polynomial, which the pointwise method must recover.
"""

import numpy as np
import pytest
from _shared import SHARED

import pbsensor
from pbsensor.attitude.polynomial import PolynomialAttitude
from pbsensor.errors import BundleError
from pbsensor.io.gcps import GcpSet
from pbsensor.io.rpc_files import read_rpc
from pbsensor.refine.bundle import bundle_adjust
from pbsensor.sensor.line_timing import AffineLineTiming

REAL = SHARED / "data" / "real_metadata"
WV = REAL / "worldview" / "wv_test1.xml"
SPOT6 = REAL / "dimap_v2" / "SPOT6.XML"
SHIFT = np.array([3.0, -2.0])  # rows, cols


def _points(n_rows, n_cols, n, seed, margin=0.08):
    rng = np.random.default_rng(seed)
    r = rng.uniform(margin, 1 - margin, n) * (n_rows - 1)
    c = rng.uniform(margin, 1 - margin, n) * (n_cols - 1)
    return r, c


def _shifted_gcps(ground_of, n_rows, n_cols, n, seed, h):
    """GCPs whose ground point comes from ``ground_of(row, col, h)`` and whose image
    point is shifted by SHIFT."""
    r, c = _points(n_rows, n_cols, n, seed)
    h = np.broadcast_to(np.asarray(h, dtype=float), r.shape)
    lon, lat = ground_of(r, c, h)
    ids = [f"g{k}" for k in range(n)]
    return GcpSet.from_arrays(ids, r + SHIFT[0], c + SHIFT[1], lon, lat, h)


def _rms_px(model, gcps):
    rr, cc = model.project(gcps.lon_deg, gcps.lat_deg, gcps.h)
    return float(np.sqrt(np.mean((rr - gcps.row) ** 2 + (cc - gcps.col) ** 2)))


WVS = sorted((REAL / "worldview").glob("*.xml"))


@pytest.fixture(scope="module", params=WVS, ids=[p.name for p in WVS])
def wv(request):
    return pbsensor.load_scene(request.param), read_rpc(request.param)


@pytest.mark.parametrize("method", ["pointwise", "global"])
def test_worldview_rpb_shift_is_removed(wv, method):
    sc, rpc = wv
    h0 = rpc.height_off
    rng = np.random.default_rng(1)
    h_gcp = h0 + rng.uniform(-200, 200, 16)
    gcps = _shifted_gcps(rpc.localize, sc.n_rows, sc.n_cols, 16, 2, h_gcp)
    checks = _shifted_gcps(rpc.localize, sc.n_rows, sc.n_cols, 60, 3, h0 + 100.0)
    before = _rms_px(sc.model, checks)
    res = pbsensor.refine_attitude(sc, gcps, method=method)
    after = _rms_px(res.scene.model, checks)
    print(f"{sc.name} {method}: check points RMS {before:.3f} px -> {after:.3f} px")
    assert before > 3.0
    assert after <= 0.6
    assert res.report.n_used == 16
    assert res.report.rmse_image_after_px <= 0.6 < 3.0 < res.report.rmse_image_before_px
    # the correction is composed on top of the product's own attitude, which is kept
    m = res.scene.model
    assert m.attitude == sc.model.attitude and m.attitude_correction is not None
    assert sc.model.attitude_correction is None


def test_worldview_own_model_shift_is_removed_exactly(wv):
    """GCPs from the model itself, shifted: the body-frame samples account for the
    ray corrections (aberration, refraction) at the GCP heights, so the shift goes."""
    sc, rpc = wv
    h = rpc.height_off + np.linspace(-300, 300, 12)
    gcps = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 12, 9, h)
    checks = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 40, 10, rpc.height_off)
    res = pbsensor.refine_attitude(sc, gcps, degree=1)
    assert _rms_px(res.scene.model, checks) < 0.02


@pytest.fixture(scope="module")
def spot6():
    return pbsensor.load_scene(SPOT6)


def test_spot6_own_model_shift_is_removed(spot6):
    sc = spot6
    gcps = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 12, 4, 836.0)
    checks = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 60, 5, 500.0)
    before = _rms_px(sc.model, checks)
    res = pbsensor.refine_attitude(sc, gcps, degree=1)
    after = _rms_px(res.scene.model, checks)
    print(f"SPOT 6: check points RMS {before:.3f} px -> {after:.3f} px")
    assert before == pytest.approx(np.hypot(*SHIFT), abs=0.01)
    assert after <= 0.6
    # far better in fact: the shift of a narrow-field camera is nearly a rotation
    assert after < 0.05


def test_spot6_known_correction_is_recovered(spot6):
    """GCPs from the model with a known correction: the pointwise fit recovers it
    (degree 2: three exact samples suffice, the rest are redundant)."""
    sc = spot6
    truth = PolynomialAttitude([4e-6, 1e-6, -2e-7], [-3e-6, 5e-7], [0.0])
    t_model = sc.model.with_attitude_correction(truth)
    r, c = _points(sc.n_rows, sc.n_cols, 10, 6)
    h = np.full(r.shape, 836.0)
    lon, lat = t_model.localize(r, c, h)
    gcps = GcpSet.from_arrays([f"p{k}" for k in range(10)], r, c, lon, lat, h)
    res = pbsensor.refine_attitude(sc, gcps, degree=2)
    got = res.scene.model.attitude_correction
    t = sc.model.time_s(np.linspace(0, sc.n_rows - 1, 9))
    for k in range(2):
        err = np.abs(np.asarray(got.angles(t)[k]) - np.asarray(truth.angles(t)[k])).max()
        assert err < 1e-9, (k, err)  # rad: < 1 nrad
    assert res.report.rmse_image_after_px < 1e-3


def test_spot6_yaw_correction_is_refined(spot6):
    """refine_yaw: the energy (21) over roll, pitch and yaw corrections, in the body
    frame; a 200 µrad yaw (about the look axis) is recovered to 2 %."""
    sc = spot6
    truth = PolynomialAttitude([4e-6], [-3e-6], [2e-4])
    t_model = sc.model.with_attitude_correction(truth)
    r, c = _points(sc.n_rows, sc.n_cols, 20, 12, margin=0.05)
    h = np.full(r.shape, 836.0)
    lon, lat = t_model.localize(r, c, h)
    gcps = GcpSet.from_arrays([f"p{k}" for k in range(20)], r, c, lon, lat, h)
    res = pbsensor.refine_attitude(
        sc, gcps, degree=1, refine_yaw=True, yaw_degree=0, eta_urad=500.0
    )
    got = res.scene.model.attitude_correction
    assert got.yaw[0] == pytest.approx(2e-4, rel=0.02)
    assert res.report.rmse_image_after_px < 0.05 < 2.0 < res.report.rmse_image_before_px


def test_reverse_scan_refines_to_the_same_correction(spot6):
    """The SPOT 6 acquisition as a reverse scan (row r' = N - 1 - r: the line period is
    negative, time decreases with the row, row 0 is the last line acquired): the same
    GCPs give the same correction on the time axis, and the check points come back."""
    sc = spot6
    n = sc.n_rows
    tim = sc.model.timing
    rev_model = sc.model.replace(timing=AffineLineTiming(float(tim.time_s(n - 1.0)), -tim.period_s))
    rev = sc.with_model(rev_model)
    truth = PolynomialAttitude([4e-6, 1e-6], [-3e-6, 5e-7], [0.0])
    r, c = _points(n, sc.n_cols, 10, 13)
    h = np.full(r.shape, 836.0)
    lon, lat = sc.model.with_attitude_correction(truth).localize(r, c, h)
    ids = [f"p{k}" for k in range(10)]
    fwd = pbsensor.refine_attitude(sc, GcpSet.from_arrays(ids, r, c, lon, lat, h), degree=1)
    bwd = pbsensor.refine_attitude(
        rev, GcpSet.from_arrays(ids, n - 1.0 - r, c, lon, lat, h), degree=1
    )
    assert float(rev_model.time_s(0.0)) > float(rev_model.time_s(1.0))
    t = sc.model.time_s(np.linspace(0, n - 1, 7))
    a = fwd.scene.model.attitude_correction.angles(t)
    b = bwd.scene.model.attitude_correction.angles(t)
    for k in range(2):
        assert np.abs(np.asarray(a[k]) - np.asarray(b[k])).max() < 1e-10  # rad
        assert np.abs(np.asarray(b[k]) - np.asarray(truth.angles(t)[k])).max() < 1e-9
    assert bwd.report.rmse_image_after_px < 1e-3 < 1.0 < bwd.report.rmse_image_before_px


def test_refined_product_scene_reloads_with_its_correction(spot6, tmp_path):
    sc = spot6
    gcps = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 8, 7, 836.0)
    res = pbsensor.refine_attitude(sc, gcps, degree=1)
    p = tmp_path / "refined.json"
    pbsensor.save_scene(res.scene, p)
    back = pbsensor.load_scene(p)
    assert back.model.attitude_correction == res.scene.model.attitude_correction
    assert _rms_px(back.model, gcps) == pytest.approx(_rms_px(res.scene.model, gcps), abs=1e-9)
    # the RPC export and the footprint work on it unchanged
    rpc, rep = pbsensor.fit_rpc(back)
    assert rep.g2i_max_px < 0.05
    fp = pbsensor.footprint(back)
    assert fp is not None


def test_bundle_refuses_a_product_in_one_line(spot6):
    sc = spot6
    gcps = _shifted_gcps(sc.model.localize, sc.n_rows, sc.n_cols, 8, 8, 836.0)
    with pytest.raises(BundleError) as exc:
        bundle_adjust(sc.model, gcps.row, gcps.col, gcps.lon_deg, gcps.lat_deg, gcps.h)
    msg = str(exc.value)
    assert "\n" not in msg and "IPOL model" in msg and "refine_attitude" in msg
