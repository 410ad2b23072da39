"""Vendor-RPC bias correction (Grodecki & Dial 2003) and its refit, verified by GDAL."""

import json
import os

import numpy as np
import pytest
from _shared import VENDOR_DIR

import pbsensor
from pbsensor.cli.refine_rpc import refine_rpc_workflow
from pbsensor.io.rpc_files import read_rpc, write_rpc, write_rpc_into_raster
from pbsensor.refine.rpc_bias import CorrectedRPC, refine_rpc

gdal = pytest.importorskip("osgeo.gdal")
gdal.UseExceptions()

PLEIADES = VENDOR_DIR + "/rpc_PLEIADES.xml"


@pytest.fixture(scope="module")
def vendor():
    return read_rpc(PLEIADES)


def _gcps(rpc, truth, n, seed, noise_px=0.0):
    """GCPs: ground points of random image points through ``truth`` (a corrected RPC);
    the measured image point is where the *truth* sees them."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0, rpc.extent_rows - 1, n)
    c = rng.uniform(0, rpc.extent_cols - 1, n)
    h = rpc.height_off + rng.uniform(-1, 1, n) * rpc.height_scale
    lon, lat = truth.localize(r, c, h)
    return r + rng.normal(0, noise_px, n), c + rng.normal(0, noise_px, n), lon, lat, h


def _gdal_project(rpc, lon, lat, h):
    ds = gdal.GetDriverByName("MEM").Create("", rpc.extent_cols, rpc.extent_rows, 1)
    ds.SetMetadata(rpc.to_gdal(), "RPC")
    tr = gdal.Transformer(ds, None, ["METHOD=RPC"])
    out, ok = tr.TransformPoints(1, np.c_[lon, lat, h].tolist())
    out = np.array(out)
    return out[:, 1] - 0.5, out[:, 0] - 0.5


def test_shift_recovered_and_refit_exact(vendor):
    truth = CorrectedRPC(vendor, (3.25, -1.75), ((0.0, 0.0), (0.0, 0.0)))
    r, c, lon, lat, h = _gcps(vendor, truth, 6, seed=1)
    new, rep = refine_rpc(vendor, r, c, lon, lat, h, "shift")
    assert rep.params["row_shift_px"] == pytest.approx(3.25, abs=1e-6)
    assert rep.params["col_shift_px"] == pytest.approx(-1.75, abs=1e-6)
    assert np.hypot(*rep.before_px.T).min() > 3.0
    assert np.abs(rep.after_px).max() < 1e-6 and np.abs(rep.after_refit_px).max() < 1e-4
    # GDAL, reading the new coefficients, puts every GCP where it was measured
    gr, gc = _gdal_project(new, lon, lat, h)
    assert np.hypot(gr - r, gc - c).max() < 1e-3


def test_affine_recovered_with_noise(vendor):
    t, A = (2.0, -4.0), ((3e-5, -2e-5), (1e-5, 4e-5))
    truth = CorrectedRPC(vendor, t, A)
    r, c, lon, lat, h = _gcps(vendor, truth, 20, seed=2, noise_px=0.05)
    new, rep = refine_rpc(vendor, r, c, lon, lat, h, "affine")
    p = rep.params
    assert p["a0_px"] == pytest.approx(2.0, abs=0.1) and p["b0_px"] == pytest.approx(-4.0, abs=0.1)
    assert p["a1"] == pytest.approx(3e-5, abs=5e-6) and p["b2"] == pytest.approx(4e-5, abs=5e-6)
    rms_after = rep.to_dict()["rms_after_refit_px"]
    assert rms_after < 0.1 < rep.to_dict()["rms_before_px"]
    # the new RPC reproduces the true correction everywhere (not only at the GCPs)
    rr, cc, lo2, la2, h2 = _gcps(vendor, truth, 200, seed=9)
    gr, gc = _gdal_project(new, lo2, la2, h2)
    assert np.hypot(gr - rr, gc - cc).max() < 0.1
    assert rep.refit.g2i_max_px < 1e-3


def test_refine_errors(vendor):
    with pytest.raises(pbsensor.GcpError, match="at least 3"):
        refine_rpc(vendor, [1, 2], [1, 2], [-56.2, -56.1], [-34.9, -34.8], [0, 0], "affine")
    with pytest.raises(pbsensor.GcpError, match="one line"):
        lon, lat = vendor.localize([0.0, 100.0, 200.0], [0.0, 100.0, 200.0], 70.0)
        refine_rpc(vendor, [0, 100, 200], [0, 100, 200], lon, lat, 70.0, "affine")
    with pytest.raises(pbsensor.GcpError, match="unknown correction model"):
        refine_rpc(vendor, [1], [1], [-56.2], [-34.9], [0], "spline")


def _write_csv(path, r, c, lon, lat, h):
    lines = ["id,row,col,lon,lat,h"]
    lines += [
        f"g{i},{float(r[i])!r},{float(c[i])!r},{float(lon[i])!r},{float(lat[i])!r},{float(h[i])!r}"
        for i in range(len(r))
    ]
    path.write_text("\n".join(lines) + "\n")


def test_command_into_a_geotiff_and_report(tmp_path, vendor):
    tif = tmp_path / "img.tif"
    ds = gdal.GetDriverByName("GTiff").Create(
        str(tif),
        vendor.n_cols,
        vendor.n_rows,
        1,
        gdal.GDT_Byte,
        options=["TILED=YES", "SPARSE_OK=TRUE"],
    )
    del ds  # closes (writes) the file
    write_rpc_into_raster(vendor, tif)
    truth = CorrectedRPC(vendor, (1.5, 0.5), ((0.0, 0.0), (0.0, 0.0)))
    r, c, lon, lat, h = (np.asarray(a, float) for a in _gcps(vendor, truth, 5, seed=4))
    _write_csv(tmp_path / "g.csv", r, c, lon, lat, h)
    text = refine_rpc_workflow(
        rpc=str(tif),
        gcp=str(tmp_path / "g.csv"),
        model="shift",
        output=None,
        report=str(tmp_path / "rep.json"),
    )
    assert "before" in text and "g3" in text
    new = read_rpc(tif)
    gr, gc = _gdal_project(new, lon, lat, h)
    assert np.hypot(gr - r, gc - c).max() < 1e-3
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["rms_after_refit_px"] < 1e-3 < rep["rms_before_px"]


def test_command_to_sidecar_and_bad_output(tmp_path, vendor):
    src = tmp_path / "v_RPC.TXT"
    write_rpc(vendor, src)
    truth = CorrectedRPC(vendor, (0.0, 2.0), ((0.0, 0.0), (0.0, 0.0)))
    r, c, lon, lat, h = _gcps(vendor, truth, 3, seed=5)
    _write_csv(tmp_path / "g.csv", r, c, lon, lat, h)
    refine_rpc_workflow(rpc=str(src), gcp=str(tmp_path / "g.csv"), output=str(tmp_path / "new.RPB"))
    new = read_rpc(tmp_path / "new.RPB")
    assert np.hypot(*(np.array(new.project(lon, lat, h)) - [r, c])).max() < 1e-4
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(pbsensor.RpcError, match="use -o"):
        refine_rpc_workflow(rpc=str(src), gcp=str(tmp_path / "g.csv"), output=None)
    with pytest.raises(pbsensor.RpcError, match="does not exist"):
        refine_rpc_workflow(
            rpc=str(src), gcp=str(tmp_path / "g.csv"), output=str(tmp_path / "no" / "x_RPC.TXT")
        )
    assert sorted(os.listdir(tmp_path)) == before


# -- GCPs the RPC cannot describe (the audit: lon 500 or lon 10 for the demo RPC gave a
# 510143 px "correction", exit 0, numpy overflow warnings) ----------------------------


@pytest.fixture(scope="module")
def demo_rpc():
    return pbsensor.fit_rpc(pbsensor.load_scene("demo"))[0]


def _good_gcps(rpc):
    r = np.array([100.0, 20000.0, 30000.0])
    c = np.array([300.0, 15000.0, 2000.0])
    lon, lat = rpc.localize(r, c, 0.0)
    return r + 1.0, c - 2.0, lon, lat, np.zeros(3)


@pytest.mark.parametrize(
    "change,field,msg",
    [
        (("lon", 1, 500.0), "lon", "not a longitude"),
        (("lon", 1, 10.0), "lon", "outside the RPC's domain"),
        (("lat", 2, 5.0), "lat", "outside the RPC's domain"),
        (("row", 0, -9000.0), "row", "far outside the image"),
        (("col", 2, 1e6), "col", "far outside the image"),
        (("h", 1, 60000.0), "h", "height range"),
    ],
)
def test_far_out_gcps_are_refused_by_record_and_field(tmp_path, demo_rpc, change, field, msg):
    import warnings

    r, c, lon, lat, h = (a.copy() for a in _good_gcps(demo_rpc))
    arrays = {"row": r, "col": c, "lon": lon, "lat": lat, "h": h}
    name, k, value = change
    arrays[name][k] = value
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings either
        with pytest.raises(pbsensor.GcpError) as exc:
            refine_rpc(demo_rpc, r, c, lon, lat, h, ids=["a", "b", "c"], path="g.csv")
    assert exc.value.field == field and exc.value.record == f"id {'abc'[k]}"
    assert msg in str(exc.value) and "g.csv" in str(exc.value)


def test_absurd_correction_is_refused(demo_rpc):
    """Every GCP inside the image and the domain, but measured 0.6 image heights away
    from where the RPC puts it: no vendor bias is that large."""
    r = np.array([100.0, 500.0, 1000.0])
    c = np.array([300.0, 1500.0, 2000.0])
    lon, lat = demo_rpc.localize(r, c, 0.0)
    with pytest.raises(pbsensor.GcpError, match="more than half the image"):
        refine_rpc(demo_rpc, r + 0.6 * 35714, c, lon, lat, 0.0)
    with pytest.raises(pbsensor.GcpError, match="more than half the image"):
        refine_rpc(demo_rpc, r, c + 0.6 * 30000, lon, lat, 0.0, "shift")
    new, rep = refine_rpc(demo_rpc, r + 0.4 * 35714, c, lon, lat, 0.0)  # large but allowed
    assert rep.params["row_shift_px"] == pytest.approx(0.4 * 35714, abs=1e-3)


def test_cli_far_out_gcp_exit_2_one_line_nothing_written(tmp_path, demo_rpc):
    from click.testing import CliRunner

    from pbsensor.cli.main import cli

    write_rpc(demo_rpc, tmp_path / "demo_RPC.TXT")
    r, c, lon, lat, h = (a.copy() for a in _good_gcps(demo_rpc))
    for bad_lon, msg, rec in (
        (500.0, "is outside [-360, 360] degrees", "record 2"),  # the GCP reader's limit
        (10.0, "outside the RPC's domain", "record id g1"),
    ):
        lon2 = lon.copy()
        lon2[1] = bad_lon
        _write_csv(tmp_path / "g.csv", r, c, lon2, lat, h)
        out = tmp_path / "y_RPC.TXT"
        res = CliRunner().invoke(
            cli,
            [
                "refine-rpc",
                "--rpc",
                str(tmp_path / "demo_RPC.TXT"),
                "--size",
                f"{demo_rpc.extent_rows}x{demo_rpc.extent_cols}",
                "--gcp",
                str(tmp_path / "g.csv"),
                "-o",
                str(out),
            ],
        )
        assert res.exit_code == 2 and not out.exists()
        err = res.stderr.strip().splitlines()
        assert len(err) == 1 and msg in err[0], res.stderr
        assert "g.csv" in err[0] and rec in err[0] and "field 'lon'" in err[0]
