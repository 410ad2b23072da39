"""RPC00B model, fit and evaluation, checked against GDAL's and rasterio's own RPC
transformers, vendor files and closed forms."""

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from _shared import VENDOR_DIR

import pbsensor
from pbsensor.gis.options import RpcFitOptions
from pbsensor.gis.rpc_fit import fit_rpc
from pbsensor.io.rpc_files import read_rpc, write_rpc, write_rpc_into_raster
from pbsensor.sensor.rpc import RPC, TERM_ORDER, rpc_monomials

gdal = pytest.importorskip("osgeo.gdal")
gdal.UseExceptions()

VENDOR = VENDOR_DIR
VENDOR_FILES = [
    "rpc_PLEIADES.xml",
    "rpc_SPOT6.xml",
    "rpc_WV2.xml",
    "rpc_IKONOS.txt",
    "rpc_PLANET_L1A.txt",
    "rpc_PLANET_L1B.txt",
    "20191015_073816_ssc1d3_0011_basic_l1a_panchromatic_dn_RPC.TXT",
]


@pytest.fixture(scope="module")
def demo_scene():
    return pbsensor.load_scene("demo")


@pytest.fixture(scope="module")
def fitted(demo_scene):
    return fit_rpc(demo_scene)


def _random_image_points(n_rows, n_cols, n, seed=1, h_lo=-500.0, h_hi=9000.0):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-0.5, n_rows - 0.5, n),
        rng.uniform(-0.5, n_cols - 0.5, n),
        rng.uniform(h_lo, h_hi, n),
    )


def _sparse_tif(path, n_rows, n_cols):
    ds = gdal.GetDriverByName("GTiff").Create(
        str(path), n_cols, n_rows, 1, gdal.GDT_Byte, options=["TILED=YES", "SPARSE_OK=TRUE"]
    )
    del ds  # closes (writes) the file


def _gdal_transformer(ds):
    return gdal.Transformer(
        ds, None, ["METHOD=RPC", "RPC_PIXEL_ERROR_THRESHOLD=1e-7", "RPC_MAX_ITERATIONS=100"]
    )


# -- closed forms ---------------------------------------------------------------


def test_monomials_follow_gdal_term_order():
    L, P, H = 2.0, 3.0, 5.0
    expected = {
        "1": 1,
        "L": L,
        "P": P,
        "H": H,
        "LP": L * P,
        "LH": L * H,
        "PH": P * H,
        "L2": L * L,
        "P2": P * P,
        "H2": H * H,
        "PLH": P * L * H,
        "L3": L**3,
        "LP2": L * P * P,
        "LH2": L * H * H,
        "L2P": L * L * P,
        "P3": P**3,
        "PH2": P * H * H,
        "L2H": L * L * H,
        "P2H": P * P * H,
        "H3": H**3,
    }
    m = rpc_monomials(L, P, H)
    assert [float(v) for v in m] == [expected[t] for t in TERM_ORDER]


def test_affine_rpc_evaluates_in_closed_form():
    num = np.zeros(20)
    num[1], num[2], num[3] = 0.5, -0.25, 0.125
    den = np.zeros(20)
    den[0] = 1.0
    rpc = RPC(
        100,
        200,
        10,
        20,
        50,
        100,
        200,
        0.1,
        0.2,
        500,
        num,
        den,
        num[[0, 2, 1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]],
        den,
    )
    lon, lat, h = 20.05, 10.02, 300.0
    L, P, H = (lon - 20) / 0.2, (lat - 10) / 0.1, (h - 50) / 500
    row, col = rpc.project(lon, lat, h)
    assert row == pytest.approx(100 + 100 * (0.5 * L - 0.25 * P + 0.125 * H), abs=1e-9)
    assert col == pytest.approx(200 + 200 * (0.5 * P - 0.25 * L + 0.125 * H), abs=1e-9)
    assert rpc.localize(row, col, h) == pytest.approx((lon, lat), abs=1e-9)


def test_longitudes_are_taken_around_long_off():
    den = np.r_[1.0, np.zeros(19)]
    num = np.zeros(20)
    num[1] = 1.0
    numc = np.zeros(20)
    numc[2] = 1.0
    rpc = RPC(0, 0, 0, 179.9, 0, 1, 1, 1, 0.2, 1, num, den, numc, den)
    assert rpc.project(-179.9, 0.0, 0.0)[0] == pytest.approx(1.0)  # 0.2 deg east
    lon, _ = rpc.localize(1.0, 1.0, 0.0)
    assert lon == pytest.approx(-179.9)


# -- the fit -----------------------------------------------------------------------


def test_fit_meets_the_accuracy_target(fitted):
    rpc, rep = fitted
    assert rep.g2i_max_px <= 1e-4 and rep.i2g_max_px <= 1e-4
    assert rep.g2i_rms_px <= rep.g2i_max_px and rep.i2g_rms_px <= rep.i2g_max_px
    assert rep.n_check_points == 20 * 20 * 6 and rep.grid == (21, 21, 7)
    assert rep.n_failed == 0
    assert rpc.n_rows == 35714 and rpc.n_cols == 30000
    assert rpc.line_off == (35714 - 1) / 2 and rpc.samp_off == (30000 - 1) / 2
    assert rpc.height_off == 0.0 and rpc.height_scale == 9000.0


def test_fit_agrees_with_the_model_at_random_points(fitted, demo_scene):
    rpc, _ = fitted
    r, c, h = _random_image_points(demo_scene.n_rows, demo_scene.n_cols, 5000, seed=7)
    lon, lat = demo_scene.model.localize(r, c, h)
    rr, cc = rpc.project(lon, lat, h)
    assert np.hypot(rr - r, cc - c).max() < 1e-4
    lon2, lat2, st = rpc.localize(r, c, h, return_status=True)
    assert not st.any()
    r2, c2 = demo_scene.model.project(lon2, lat2, h)
    assert np.hypot(r2 - r, c2 - c).max() < 1e-4


def test_fit_report_text_and_dict(fitted):
    _, rep = fitted
    text = str(rep)
    assert "ground -> image" in text and "image -> ground" in text
    d = rep.to_dict()
    assert d["g2i_max_px"] == rep.g2i_max_px and d["grid"] == [21, 21, 7]


def test_fit_refuses_bad_height_range(demo_scene):
    with pytest.raises(pbsensor.RpcError, match="height range"):
        fit_rpc(demo_scene, height_range=(100, -100))


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(height_range=(0, 1), dem="dem.tif"), pbsensor.RpcError, "not both"),
        (dict(height_range="ab"), pbsensor.RpcError, "must be two numbers"),
        (dict(height_range=(0, float("inf"))), pbsensor.RpcError, "increasing finite"),
        (dict(n_layers=4), ValueError, "^n_layers must be >= 5$"),
        (dict(n_layers=6.5), ValueError, "^n_layers must be an integer"),
        (dict(grid_size=(21, 4)), ValueError, "^grid_size must be at least 5 x 5$"),
        (dict(regularization=-1.0), ValueError, "^regularization must be a finite number"),
        (dict(n_iter=-1), ValueError, "^n_iter must be an integer >= 0"),
        (dict(height_off=float("nan")), ValueError, "^height_off must be a finite number"),
        (dict(n_rows=0), ValueError, "^n_rows must be a positive integer"),
    ],
)
def test_fit_options_are_checked_before_the_fit(demo_scene, kwargs, error, match):
    """RpcFitOptions checks every option once, before the DEM is read or the model is
    called (the DEM named here does not exist)."""
    with pytest.raises(error, match=match):
        RpcFitOptions(**kwargs)
    with pytest.raises(error, match=match):
        fit_rpc(demo_scene, **kwargs)


def test_fit_options_are_normalised():
    o = RpcFitOptions(height_range=[-100, 2000], grid_size=(11.0, 9), n_layers=5.0)
    assert o.height_range == (-100.0, 2000.0) and o.grid_size == (11, 9) and o.n_layers == 5
    assert RpcFitOptions().height_range is None  # the default range, or the DEM's


def test_a_poor_fit_is_reported_not_hidden(demo_scene):
    """Fitting only 0..10 m but checking over the full range must show larger errors
    than the well-posed fit: the report measures, it does not echo the fit residual."""
    from pbsensor.gis.rpc_fit import check_rpc

    rpc, rep = fit_rpc(demo_scene, height_range=(0.0, 10.0))
    wide = check_rpc(
        rpc,
        demo_scene.model,
        n_rows=demo_scene.n_rows,
        n_cols=demo_scene.n_cols,
        height_range=(-500.0, 9000.0),
    )
    assert wide.g2i_max_px > 100 * rep.g2i_max_px


# -- inverse evaluation ------------------------------------------------------------


def test_localize_status_for_invalid_input(fitted):
    rpc, _ = fitted
    lon, lat, st = rpc.localize([np.nan, 10.0], [1.0, 10.0], 0.0, return_status=True)
    assert st[0] == pbsensor.Status.INVALID_INPUT and np.isnan(lon[0])
    assert st[1] == 0 and np.isfinite(lon[1])
    with pytest.raises(pbsensor.ProjectionError):
        rpc.localize([np.nan], [1.0], 0.0, errcheck=True)


def test_localize_reports_non_convergence_per_point():
    """Points the rational function cannot reach get NOT_CONVERGED (NaN), the
    others are exact."""
    den = np.r_[1.0, np.zeros(19)]
    num = np.zeros(20)
    num[1] = 1.0
    num[11] = 1.0  # row = L + L^3: monotonic, fine
    numc = np.zeros(20)
    numc[8] = 1.0  # col = P^2 + 0.1 P >= -0.0025: col = -1 is unreachable
    numc[2] = 0.1
    rpc = RPC(0, 0, 0, 0, 0, 1, 1, 1, 1, 1, num, den, numc, den)
    lon, lat, st = rpc.localize([0.5, 0.5], [0.25, -1.0], 0.0, return_status=True)
    assert st[0] == 0 and rpc.project(lon[0], lat[0], 0.0)[1] == pytest.approx(0.25)
    assert st[1] == pbsensor.Status.NOT_CONVERGED and np.isnan(lon[1])


def test_skysat_corner_that_defeats_fixed_point_iterations_converges():
    """rpcm's localization of the top-left corner at 70 m does not converge; our Newton
    does, and the result projects back onto the corner (verified, not assumed)."""
    rpc = read_rpc(os.path.join(VENDOR, VENDOR_FILES[-1]))
    lon, lat, st = rpc.localize(0.0, 0.0, 70.0, return_status=True)
    assert st == 0
    r, c = rpc.project(lon, lat, 70.0)
    assert abs(r) < 1e-6 and abs(c) < 1e-6


# -- GDAL and rasterio evaluate what we write -------------------------------------


@pytest.mark.parametrize("form", ["geotiff", "rpc_txt", "rpb"])
def test_written_rpc_evaluated_by_gdal_matches_localize(tmp_path, fitted, demo_scene, form):
    rpc, _ = fitted
    tif = tmp_path / "scene.tif"
    _sparse_tif(tif, demo_scene.n_rows, demo_scene.n_cols)
    if form == "geotiff":
        write_rpc_into_raster(rpc, tif)
    elif form == "rpc_txt":
        write_rpc(rpc, tmp_path / "scene_RPC.TXT")
    else:
        write_rpc(rpc, tmp_path / "scene.RPB")
    ds = gdal.Open(str(tif))
    assert ds.GetMetadata("RPC"), form
    tr = _gdal_transformer(ds)
    r, c, h = _random_image_points(demo_scene.n_rows, demo_scene.n_cols, 300, seed=3)
    r = np.r_[r, 0.0, 0.0, demo_scene.n_rows - 1.0]  # integer pixel centres too
    c = np.r_[c, 0.0, demo_scene.n_cols - 1.0, 0.0]
    h = np.r_[h, 0.0, 100.0, 2000.0]
    lon, lat = demo_scene.model.localize(r, c, h)
    # ground -> image: GDAL pixel/line = col + 0.5 / row + 0.5
    out, ok = tr.TransformPoints(1, np.c_[lon, lat, h].tolist())
    out = np.array(out)
    assert all(ok)
    assert np.hypot(out[:, 0] - 0.5 - c, out[:, 1] - 0.5 - r).max() < 1e-3
    # image -> ground, measured in pixels through the exact model
    out, ok = tr.TransformPoints(0, np.c_[c + 0.5, r + 0.5, h].tolist())
    out = np.array(out)
    rr, cc = demo_scene.model.project(out[:, 0], out[:, 1], h)
    assert np.hypot(rr - r, cc - c).max() < 1e-3
    ds = None


def test_rasterio_rpc_transformer_matches_localize(tmp_path, fitted, demo_scene):
    import rasterio
    from rasterio.transform import RPCTransformer

    rpc, _ = fitted
    tif = tmp_path / "scene.tif"
    _sparse_tif(tif, demo_scene.n_rows, demo_scene.n_cols)
    write_rpc_into_raster(rpc, tif)
    with rasterio.open(tif) as ds:
        rpcs = ds.rpcs
    r, c, h = _random_image_points(demo_scene.n_rows, demo_scene.n_cols, 200, seed=5)
    r = np.r_[np.round(r[:100]), r[100:]]
    c = np.r_[np.round(c[:100]), c[100:]]
    lon, lat = demo_scene.model.localize(r, c, h)
    with RPCTransformer(rpcs, RPC_PIXEL_ERROR_THRESHOLD=1e-7) as t:
        xs, ys = t.xy(r, c, zs=h, offset="center")
        rows, cols = t.rowcol(lon, lat, zs=h, op=lambda v: v)
    rr, cc = demo_scene.model.project(np.asarray(xs), np.asarray(ys), h)
    assert np.hypot(rr - r, cc - c).max() < 1e-3
    assert np.hypot(np.asarray(rows) - 0.5 - r, np.asarray(cols) - 0.5 - c).max() < 1e-3


@pytest.mark.parametrize("name", VENDOR_FILES)
def test_vendor_rpc_evaluation_matches_gdal(name):
    rpc = read_rpc(os.path.join(VENDOR, name))
    ds = gdal.GetDriverByName("MEM").Create("", rpc.extent_cols, rpc.extent_rows, 1)
    ds.SetMetadata(rpc.to_gdal(), "RPC")
    tr = _gdal_transformer(ds)
    r, c, _ = _random_image_points(rpc.extent_rows, rpc.extent_cols, 200, seed=11)
    h = rpc.height_off + np.linspace(-0.5, 0.5, r.size) * abs(rpc.height_scale)
    lon, lat, st = rpc.localize(r, c, h, return_status=True)
    assert not st.any()
    out, ok = tr.TransformPoints(1, np.c_[lon, lat, h].tolist())
    out = np.array(out)
    assert np.hypot(out[:, 0] - 0.5 - c, out[:, 1] - 0.5 - r).max() < 1e-6
    out, ok = tr.TransformPoints(0, np.c_[c + 0.5, r + 0.5, h].tolist())
    out = np.array(out)
    rr, cc = rpc.project(out[:, 0], out[:, 1], h)
    assert np.hypot(rr - r, cc - c).max() < 1e-4


@pytest.mark.parametrize("name", ["rpc_PLEIADES.xml", "rpc_SPOT6.xml"])
def test_dimap_counts_from_one(name):
    """DIMAP ships a direct (image -> ground) model in the same 1-based image
    coordinates; our 0-based inverse of the inverse model must agree with it far better
    than the 1 px the convention is worth."""
    path = os.path.join(VENDOR, name)
    rpc = read_rpc(path)
    root = ET.parse(path).getroot()
    d = root.find("Rational_Function_Model/Global_RFM/Direct_Model")
    v = root.find("Rational_Function_Model/Global_RFM/RFM_Validity")

    def co(k):
        return np.array([float(d.find(f"{k}_COEFF_{i}").text) for i in range(1, 21)])

    def g(k):
        return float(v.find(k).text)

    rows = np.array([0.0, 1000.0, 12000.0, rpc.n_rows - 1.0])
    cols = np.array([0.0, 3000.0, 9000.0, rpc.n_cols - 1.0])
    h = rpc.height_off
    M = rpc_monomials(
        (cols + 1 - g("SAMP_OFF")) / g("SAMP_SCALE"),
        (rows + 1 - g("LINE_OFF")) / g("LINE_SCALE"),
        (h - g("HEIGHT_OFF")) / g("HEIGHT_SCALE"),
    )
    lon = co("SAMP_NUM") @ M / (co("SAMP_DEN") @ M) * g("LONG_SCALE") + g("LONG_OFF")
    lat = co("LINE_NUM") @ M / (co("LINE_DEN") @ M) * g("LAT_SCALE") + g("LAT_OFF")
    rr, cc = rpc.project(lon, lat, h)
    assert np.hypot(rr - rows, cc - cols).max() < 0.05
    assert rpc.line_off == g("LINE_OFF") - 1 and rpc.samp_off == g("SAMP_OFF") - 1


def test_planet_l1a_and_l1b_are_one_model():
    """The two SkySat RPCs differ only in offsets and scales (rpcm's fact): their
    normalised image coordinates agree."""
    a = read_rpc(os.path.join(VENDOR, "rpc_PLANET_L1A.txt"))
    b = read_rpc(os.path.join(VENDOR, "rpc_PLANET_L1B.txt"))
    lon, lat = a.localize([10.0, 500.0, 1000.0], [10.0, 1200.0, 2500.0], 31.0)
    ra, ca = a.project(lon, lat, 31.0)
    rb, cb = b.project(lon, lat, 31.0)
    np.testing.assert_allclose(
        (ra - a.line_off) / a.line_scale, (rb - b.line_off) / b.line_scale, atol=1e-9
    )
    np.testing.assert_allclose(
        (ca - a.samp_off) / a.samp_scale, (cb - b.samp_off) / b.samp_scale, atol=1e-9
    )


def test_worldview_rpc_corner_near_the_imd_corner():
    rpc = read_rpc(os.path.join(VENDOR, "rpc_WV2.xml"))
    assert (rpc.n_rows, rpc.n_cols, rpc.sensor) == (20289, 28244, "WV02")
    lon, lat = rpc.localize(0.0, 0.0, 77.1)
    # IMD upper-left corner: -0.38829375, 45.69999975 (0.5 m GSD, ~1e-5 deg)
    assert abs(lon - -0.38829375) < 5e-5 and abs(lat - 45.69999975) < 5e-5


def test_fit_never_puts_a_pole_in_the_scene():
    """A physical model a cubic cannot follow exactly (Hermite-interpolated noisy state
    vectors of the CBERS-2B example) once drove the free denominator through zero
    (783 px errors).  The fit now keeps the polynomial or a pole-free rational."""
    from pathlib import Path

    scene = pbsensor.load_scene(
        Path(__file__).resolve().parent.parent
        / "examples"
        / "cbers2b_hrc"
        / "scene_state_vectors.json"
    )
    rpc, rep = fit_rpc(scene)
    assert rep.g2i_max_px < 10 and rep.i2g_max_px < 10
    L, P, H = (a.ravel() for a in np.meshgrid(*[np.linspace(-1, 1, 41)] * 3, indexing="ij"))
    M = rpc_monomials(L, P, H)
    for den in (rpc.line_den, rpc.samp_den):
        assert (np.asarray(den) @ M).min() > 0.1


# -- height range from a DEM -------------------------------------------------------------


def _dem_for_demo(path, demo_scene, crs="EPSG:4326", n=600):
    """300 m everywhere, 1000 m around the image centre's ground point, 8000 m in a patch
    far outside the scene, and a nodata (-9999) patch inside it."""
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_bounds

    fp = pbsensor.footprint(demo_scene)
    x0, y0, x1, y1 = fp.bounds
    lon_c, lat_c = demo_scene.model.localize(demo_scene.n_rows / 2, demo_scene.n_cols / 2, 0.0)
    b = (x0 - 0.3, y0 - 0.3, x1 + 0.3, y1 + 0.3)
    to = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    (bx0, bx1), (by0, by1) = to.transform([b[0], b[2]], [b[1], b[3]])
    tr = from_bounds(bx0, by0, bx1, by1, n, n)
    cols, rows = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    X = tr.c + tr.a * cols
    Y = tr.f + tr.e * rows
    lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(X, Y)
    z = np.full((n, n), 300.0, "float32")
    z[np.hypot(lon - lon_c, lat - lat_c) < 0.002] = 1000.0
    z[(lon > x1 + 0.15) & (lat > y1 + 0.15)] = 8000.0  # not seen by the scene
    z[np.hypot(lon - lon_c - 0.03, lat - lat_c) < 0.01] = -9999.0  # nodata
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=n,
        height=n,
        count=1,
        dtype="float32",
        crs=crs,
        transform=tr,
        nodata=-9999.0,
    ) as ds:
        ds.write(z, 1)
    return fp


@pytest.mark.parametrize("crs", ["EPSG:4326", "EPSG:3857"])
def test_fit_height_range_from_a_dem(tmp_path, demo_scene, crs):
    _dem_for_demo(tmp_path / "dem.tif", demo_scene, crs=crs)
    rpc, rep = fit_rpc(demo_scene, dem=tmp_path / "dem.tif")
    # DEM min 300, max 1000 over the area (the 8000 m patch outside and nodata ignored),
    # widened by 10 % of the range (70 m)
    assert rep.height_range == pytest.approx((230.0, 1070.0))
    assert rep.dem == str(tmp_path / "dem.tif") and "from the DEM" in str(rep)
    assert rep.g2i_max_px < 1e-4 and rep.i2g_max_px < 1e-4
    assert 230.0 <= rpc.height_off <= 1070.0
    with pytest.raises(pbsensor.RpcError, match="not both"):
        fit_rpc(demo_scene, dem=tmp_path / "dem.tif", height_range=(0, 100))


def test_dem_not_covering_or_all_nodata(tmp_path, demo_scene):
    import rasterio
    from rasterio.transform import from_bounds

    x0, y0, x1, y1 = pbsensor.footprint(demo_scene).bounds
    with rasterio.open(
        tmp_path / "half.tif",
        "w",
        driver="GTiff",
        width=10,
        height=10,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=from_bounds(x0, y0, 0.5 * (x0 + x1), y1, 10, 10),
    ) as ds:
        ds.write(np.zeros((10, 10), "float32"), 1)
    with pytest.raises(pbsensor.InputError, match="does not cover"):
        fit_rpc(demo_scene, dem=tmp_path / "half.tif")
    with rasterio.open(
        tmp_path / "nd.tif",
        "w",
        driver="GTiff",
        width=10,
        height=10,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        nodata=-1.0,
        transform=from_bounds(x0 - 1, y0 - 1, x1 + 1, y1 + 1, 10, 10),
    ) as ds:
        ds.write(np.full((10, 10), -1.0, "float32"), 1)
    with pytest.raises(pbsensor.InputError, match="no valid height"):
        fit_rpc(demo_scene, dem=tmp_path / "nd.tif")


def test_cli_rpc_dem(tmp_path, demo_scene):
    import json

    from click.testing import CliRunner

    from pbsensor.cli.main import cli

    _dem_for_demo(tmp_path / "dem.tif", demo_scene)
    out = tmp_path / "a_RPC.TXT"
    res = CliRunner().invoke(
        cli,
        ["rpc", "--scene", "demo", "-o", str(out), "--dem", str(tmp_path / "dem.tif"), "--json"],
    )
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["height_range"] == pytest.approx([230.0, 1070.0])
    assert read_rpc(out).height_off >= 230.0
    out.unlink()
    for args, msg, usage in [  # options that do not fit: click's usage error; a bad file: one line
        (["--dem", str(tmp_path / "dem.tif"), "--height-range", "0,10"], "not both", True),
        (["--dem", str(tmp_path / "none.tif")], "cannot open DEM", False),
    ]:
        res = CliRunner().invoke(cli, ["rpc", "--scene", "demo", "-o", str(out), *args])
        assert res.exit_code == 2 and msg in res.stderr and not out.exists(), res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and ("--help" in lines[0]) == usage  # usage errors: one line


def test_blocked_qr_least_squares_matches_lapack():
    """The fit's least squares (block-updated Householder QR, every BLAS call too small
    to be threaded) gives LAPACK's lstsq solution on the fit's own kind of system: the
    Tao & Hu matrix of a rational function, condition number ~1e9."""
    from pbsensor.gis.rpc_fit import _lstsq

    rng = np.random.default_rng(0)
    L, P, H = rng.uniform(-1, 1, (3, 3000))
    M = rpc_monomials(L, P, H)
    y = (0.3 * L - 0.9 * P + 0.01 * H + 0.002 * L * P) / (1 + 1e-3 * L - 2e-3 * H)
    A = np.concatenate([M.T, -(y[:, None] * M[1:].T)], axis=1)
    A = np.concatenate([A, 1e-7 * np.eye(39)])
    b = np.concatenate([y, np.zeros(39)])
    assert np.linalg.cond(A) > 1e6
    ref = np.linalg.lstsq(A, b, rcond=None)[0]
    x = _lstsq(A, b)
    assert np.abs(x - ref).max() < 1e-6 * np.abs(ref).max()
    assert np.linalg.norm(A @ x - b) <= np.linalg.norm(A @ ref - b) * (1 + 1e-9) + 1e-15
    # an exactly solvable small system, and the column scaling
    B = rng.normal(size=(500, 5)) * [1e-3, 1.0, 1e3, 1.0, 1e2]
    xt = rng.normal(size=5)
    assert np.allclose(_lstsq(B, B @ xt), xt, rtol=1e-9, atol=0)
