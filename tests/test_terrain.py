"""Image points on a DEM (pbsensor.sensor.terrain): closed forms (flat DEM, tilted
plane), the first hit of a ray grazing a ridge, nodata, DEM files in any CRS, geoid
heights, and GDAL's own RPC_DEM transformer on the same points."""

import os

import numpy as np
import pytest
from _shared import write_dem

import pbsensor
from pbsensor.enums import Status
from pbsensor.errors import InputError
from pbsensor.gis.rpc_fit import fit_rpc
from pbsensor.sensor.terrain import DemGrid, grid_sampler, localize_on_dem, read_dem


@pytest.fixture(scope="module")
def scene():
    return pbsensor.load_scene("demo")


@pytest.fixture(scope="module")
def rpc(scene):
    return fit_rpc(scene)[0]


def _box(model, scene, margin=0.03):
    R = np.array([0, 0, scene.n_rows - 1, scene.n_rows - 1])
    C = np.array([0, scene.n_cols - 1, 0, scene.n_cols - 1])
    lon, lat = model.localize(R, C, 0.0)
    return lon.min() - margin, lat.min() - margin, lon.max() + margin, lat.max() + margin


def _grid(box, res, fn):
    x0, y0, x1, y1 = box
    nx, ny = int((x1 - x0) / res), int((y1 - y0) / res)
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    return fn(X, Y), (x0, res, 0.0, y1, 0.0, -res)


def _points(scene, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, scene.n_rows - 1, n), rng.uniform(0, scene.n_cols - 1, n)


def _write_dem(path, Z, gt, crs="EPSG:4326"):
    return write_dem(path, Z, gt, crs, nodata=-32768)


def _hills(X, Y):
    return 800 + 600 * np.sin(X * 200) * np.cos(Y * 170) + 200 * np.sin(X * 900 + Y * 700)


# -- closed forms ----------------------------------------------------------------------


@pytest.mark.parametrize("which", ["physical", "rpc"])
def test_flat_dem_is_the_constant_height(scene, rpc, which):
    model = scene.model if which == "physical" else rpc
    Z, gt = _grid(_box(scene.model, scene), 1 / 1200, lambda X, Y: np.full(X.shape, 437.25))
    r, c = _points(scene, 2000)
    lon, lat, h, st = model.localize(r, c, dem=DemGrid(Z, gt), return_status=True)
    assert not st.any()
    assert np.abs(h - 437.25).max() <= 1e-3
    lon0, lat0 = model.localize(r, c, 437.25)
    # 1e-3 m of height is < 1e-4 m of ground at this incidence
    assert np.abs(lon - lon0).max() < 1e-8 and np.abs(lat - lat0).max() < 1e-8


def test_tilted_plane_meets_the_ray_and_the_plane(scene):
    # bilinear interpolation of a plane is the plane: z(lon, lat) in closed form
    a, b, c_ = 500.0, 4.0e4, -2.5e4  # m, m/deg: slopes of ~0.36 and 0.23
    box = _box(scene.model, scene)
    lon_c, lat_c = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])

    def plane(X, Y):
        return a + b * (X - lon_c) + c_ * (Y - lat_c)

    Z, gt = _grid(box, 1 / 1200, plane)
    r, c = _points(scene, 5000, seed=2)
    m = scene.model
    lon, lat, h, st = m.localize(r, c, dem=grid_sampler(Z, gt), return_status=True)
    assert not st.any()
    assert np.abs(h - plane(lon, lat)).max() <= 1e-3  # on the plane
    rr, cc = m.project(lon, lat, h)  # on the line of sight
    assert np.hypot(rr - r, cc - c).max() < 1e-6
    # the plane is crossed once: the result is the only root, compare a fine scan
    k = 17
    hs = np.linspace(h[k] - 5000, h[k] + 5000, 100001)
    lo_, la_ = m.localize(np.full(hs.size, r[k]), np.full(hs.size, c[k]), hs)
    f = hs - plane(lo_, la_)
    root = hs[np.flatnonzero(np.diff(np.sign(f)))[0]]
    assert np.count_nonzero(np.diff(np.sign(f))) == 1 and abs(root - h[k]) < 0.1 + 1e-3


def test_grazing_ray_takes_the_first_hit_on_the_ridge(scene):
    m = scene.model
    row, col = 17000.0, 1000.0  # far across-track: the largest incidence of the demo
    # a line of sight's ground trace between 0 and 800 m
    lon0, lat0 = m.localize(row, col, 0.0)
    lon8, lat8 = m.localize(row, col, 800.0)
    res = 1 / 36000  # ~3 m
    box = (min(lon0, lon8) - 0.01, min(lat0, lat8) - 0.01, max(lon0, lon8) + 0.01, 0)
    box = (box[0], box[1], box[2], max(lat0, lat8) + 0.01)
    Z, gt = _grid(box, res, lambda X, Y: np.zeros(X.shape))
    dem = DemGrid(Z, gt)
    # a two-pixel-wide wall 700 m high where the ray is at 600 m: the valley (0 m)
    # behind it is also on the ray, a fixed-point iteration would land there
    lon6, lat6 = m.localize(row, col, 600.0)
    fx, fy = dem.pixel(lon6, lat6)
    j, i = int(round(float(fx))), int(round(float(fy)))
    Z[i - 3 : i + 4, j - 1 : j + 1] = 700.0
    Z[i - 1 : i + 1, j - 3 : j + 4] = 700.0
    dem = DemGrid(Z, gt)
    lon, lat, h, st = localize_on_dem(m, row, col, dem, return_status=True)
    assert st == 0
    assert h > 550.0  # on the wall, not the valley floor
    zz, _ = dem(lon, lat)
    assert abs(h - zz) <= 1e-3
    # nothing higher on the ray meets the terrain: a fine scan from the top
    hs = np.linspace(710.0, h + 0.01, 20001)
    lo_, la_ = m.localize(np.full(hs.size, row), np.full(hs.size, col), hs)
    z, _ = dem(lo_, la_)
    assert (hs - z > -1e-3).all()


def test_nodata_and_no_intersection_have_their_status(scene):
    m = scene.model
    Z, gt = _grid(_box(m, scene), 1 / 1200, lambda X, Y: np.full(X.shape, 100.0))
    dem = DemGrid(Z, gt)
    r, c = _points(scene, 200, seed=4)
    lon, lat = m.localize(r[:2], c[:2], 100.0)
    # a nodata hole under the first point
    fx, fy = dem.pixel(lon[0], lat[0])
    j, i = int(fx), int(fy)
    Z2 = Z.copy()
    Z2[i - 5 : i + 6, j - 5 : j + 6] = np.nan
    out = localize_on_dem(m, r, c, DemGrid(Z2, gt), return_status=True)
    st = out[3]
    # exactly the points whose line of sight meets the hole (the terrain is flat)
    lo_all, la_all = m.localize(r, c, 100.0)
    in_hole = ~DemGrid(Z2, gt)(lo_all, la_all)[1]
    assert in_hole[0] and np.array_equal(st == Status.NO_DEM_DATA, in_hole)
    assert not st[~in_hole].any()
    assert np.isnan(out[2][0]) and np.isnan(out[0][0])
    assert "nodata" in Status.describe(Status.NO_DEM_DATA)
    # a height range that misses the terrain
    st = localize_on_dem(m, r, c, dem, h_range=(500.0, 900.0), return_status=True)[3]
    assert (st == Status.NO_INTERSECTION).all()
    # off the DEM: a tiny grid somewhere else
    far = DemGrid(np.zeros((3, 3)), (10.0, 0.1, 0, 10.0, 0, -0.1))
    st = localize_on_dem(m, r[:5], c[:5], far, return_status=True)[3]
    assert (st == Status.NO_DEM_DATA).all()
    # NaN input
    st = localize_on_dem(m, [np.nan], [0.0], dem, return_status=True)[3]
    assert st[0] == Status.INVALID_INPUT
    with pytest.raises(pbsensor.ProjectionError, match="nodata"):
        localize_on_dem(m, r, c, DemGrid(Z2, gt), errcheck=True)


def test_a_sampler_callable_works_too(scene):
    m = scene.model
    f = grid_sampler(*_grid(_box(m, scene), 1 / 1200, _hills))
    r, c = _points(scene, 300, seed=5)

    def plain(lon, lat):
        return f(lon, lat)

    a = localize_on_dem(m, r, c, f)
    b = localize_on_dem(m, r, c, plain, h_range=(0, 1700), step_deg=1 / 2400)
    assert np.abs(a[2] - b[2]).max() < 2e-3


# -- files: window, CRS, geoid -----------------------------------------------------------


def test_dem_file_in_geographic_and_utm_give_the_same_points(scene, tmp_path):
    pytest.importorskip("rasterio")
    from pyproj import Transformer

    m = scene.model
    box = _box(m, scene)
    Z, gt = _grid(box, 1 / 3600, _hills)
    p = _write_dem(tmp_path / "geo.tif", Z, gt)
    r, c = _points(scene, 3000, seed=6)
    lon, lat, h, st = m.localize(r, c, dem=p, return_status=True)
    assert not st.any()
    z, _ = DemGrid(Z.astype("float32"), gt)(lon, lat)
    assert np.abs(h - z).max() <= 1e-3
    # only the window the points need is read
    r2, c2 = r[:10] * 0.01, c[:10] * 0.01
    lo2, la2 = m.localize(r2, c2, 0.0)
    g = read_dem(p, (lo2.min(), la2.min(), lo2.max(), la2.max()))
    assert g.values.size < 0.01 * Z.size
    # the same terrain in UTM (zone 6S): a DEM of z at the UTM pixel centres
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32706", always_xy=True)
    back = Transformer.from_crs("EPSG:32706", "EPSG:4326", always_xy=True)
    xs, ys = to_utm.transform(np.array(box[::2]), np.array(box[1::2]))
    res = 20.0
    x0, y1 = min(xs), max(ys)
    nx, ny = int((max(xs) - x0) / res), int((y1 - min(ys)) / res)
    XX, YY = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    LL, PP = back.transform(XX, YY)
    pu = _write_dem(tmp_path / "utm.tif", _hills(LL, PP), (x0, res, 0, y1, 0, -res), "EPSG:32706")
    lon_u, lat_u, h_u, st_u = m.localize(r, c, dem=pu, return_status=True)
    assert not st_u.any()
    # two bilinear resamplings of the same surface: heights agree to the DEM's
    # interpolation error (20-30 m pixels on hills of slope <= ~0.5)
    assert np.median(np.abs(h_u - h)) < 1.0
    zu, ok = read_dem(pu)(lon_u, lat_u)
    assert ok.all() and np.abs(h_u - zu).max() <= 1e-3


def test_geoid_heights_missing_grid_is_named(scene, tmp_path):
    pytest.importorskip("rasterio")
    import pyproj

    m = scene.model
    Z, gt = _grid(_box(m, scene), 1 / 1200, lambda X, Y: np.full(X.shape, 100.0))
    p = _write_dem(tmp_path / "geoid.tif", Z, gt)
    group = pyproj.transformer.TransformerGroup("EPSG:4326+5773", "EPSG:4979")
    if group.best_available:
        pytest.skip("the EGM96 grid is installed in pyproj's data: nothing is missing")
    with pytest.raises(InputError, match="egm96"):
        m.localize(0.0, 0.0, dem=p, geoid="egm96")


def test_geoid_grid_file_adds_the_undulation(scene, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    grid = "/usr/share/proj/egm96_15.gtx"
    if not os.path.exists(grid):
        pytest.skip(f"{grid} not installed (Debian's proj-data)")
    m = scene.model
    Z, gt = _grid(_box(m, scene), 1 / 1200, lambda X, Y: np.full(X.shape, 100.0))
    p = _write_dem(tmp_path / "geoid.tif", Z, gt)
    r, c = _points(scene, 50, seed=7)
    lon, lat, h, st = m.localize(r, c, dem=p, geoid=grid, return_status=True)
    assert not st.any()
    # N from the grid file itself, bilinear between its 15' nodes, read with rasterio
    with rasterio.open(grid) as g:
        tr = g.transform
        fx, fy = ~tr * ((np.asarray(lon) - tr.c) % 360.0 + tr.c, np.asarray(lat))
        band = g.read(1).astype(float)
    fx, fy = fx - 0.5, fy - 0.5
    j, i = np.floor(fx).astype(int), np.floor(fy).astype(int)
    wx, wy = fx - j, fy - i
    N = (1 - wy) * ((1 - wx) * band[i, j] + wx * band[i, j + 1]) + wy * (
        (1 - wx) * band[i + 1, j] + wx * band[i + 1, j + 1]
    )
    # the DEM window is converted at its pixel centres, then interpolated
    assert np.abs(h - (100.0 + N)).max() < 0.02
    assert np.ptp(N) > 0.0 and abs(N.mean()) > 1.0


# -- GDAL's RPC_DEM ---------------------------------------------------------------------


def test_rpc_on_dem_agrees_with_gdal_rpc_dem(scene, rpc, tmp_path):
    gdal = pytest.importorskip("osgeo.gdal")
    pytest.importorskip("rasterio")
    gdal.UseExceptions()
    Z, gt = _grid(_box(scene.model, scene), 1 / 3600, _hills)
    p = _write_dem(tmp_path / "dem.tif", Z, gt)
    mem = gdal.GetDriverByName("MEM").Create("", scene.n_cols, scene.n_rows, 1)
    mem.SetMetadata(rpc.to_gdal(), "RPC")
    tr = gdal.Transformer(
        mem,
        None,
        [
            "METHOD=RPC",
            f"RPC_DEM={p}",
            "RPC_DEMINTERPOLATION=bilinear",
            "RPC_PIXEL_ERROR_THRESHOLD=1e-7",
            "RPC_MAX_ITERATIONS=100",
        ],
    )
    r, c = _points(scene, 3000, seed=8)
    out, ok = tr.TransformPoints(0, np.c_[c + 0.5, r + 0.5, np.zeros(r.size)].tolist())
    out = np.array(out)
    assert all(ok)
    lon, lat, h, st = rpc.localize(r, c, dem=p, return_status=True)
    assert not st.any()
    # metres on the ground; GDAL's own convergence threshold is 1e-7 px (~7e-8 m)
    dx = (out[:, 0] - lon) * 111320.0 * np.cos(np.radians(lat))
    dy = (out[:, 1] - lat) * 110574.0
    assert np.hypot(dx, dy).max() < 1e-3
    z, _ = read_dem(p)(lon, lat)
    assert np.abs(h - z).max() <= 1e-3


# -- the cell walk against the march; a vendor product model ------------------------------


def test_cell_walk_agrees_with_the_march_on_hills(scene):
    # the default search (an exact walk through the DEM cells) and the march on the
    # quadratic ray (the search of models without rays, and the fallback) meet the
    # same points on the same terrain
    from pbsensor.sensor import terrain

    m = scene.model
    Z, gt = _grid(_box(m, scene), 1 / 3600, _hills)
    dem = DemGrid(Z, gt)
    r, c = _points(scene, 20000, seed=9)
    lo_h, hi_h = dem.height_range()
    walk = terrain._intersect(m, r, c, dem, lo_h, hi_h, 1e-3, 0.5)
    march = terrain._intersect(m, r, c, dem, lo_h, hi_h, 1e-3, 0.5, walk=False)
    assert not walk[3].any() and not march[3].any()
    assert np.abs(walk[2] - march[2]).max() <= 1e-3
    z, _ = dem(walk[0], walk[1])
    assert np.abs(walk[2] - z).max() <= 1e-3
    # the result is the model's own localization at the height found
    lon0, lat0 = m.localize(r, c, walk[2])
    assert np.abs(lon0 - walk[0]).max() < 1e-10 and np.abs(lat0 - walk[1]).max() < 1e-10


WV1 = "/work/shared/data/real_metadata/worldview/wv_test1.xml"


@pytest.mark.skipif(not os.path.exists(WV1), reason="WorldView fixture not available")
def test_product_model_on_a_dem_projects_back_to_the_pixel():
    from pbsensor.readers.worldview import read_worldview

    s = read_worldview(WV1)
    m = s.model
    R = np.array([0, 0, s.n_rows - 1, s.n_rows - 1.0])
    C = np.array([0, s.n_cols - 1, 0, s.n_cols - 1.0])
    lon, lat = m.localize(R, C, 0.0)
    Z, gt = _grid(
        (lon.min() - 0.01, lat.min() - 0.01, lon.max() + 0.01, lat.max() + 0.01), 1 / 3600, _hills
    )
    dem = DemGrid(Z, gt)
    rng = np.random.default_rng(10)
    r = rng.uniform(0, s.n_rows - 1, 3000)
    c = rng.uniform(0, s.n_cols - 1, 3000)
    lo_, la_, h, st = localize_on_dem(m, r, c, dem, return_status=True)
    ok = st == 0
    # a few rays at the image's far edge leave the synthetic DEM
    assert ok.mean() > 0.99 and (st[~ok] == Status.NO_DEM_DATA).all()
    z, _ = dem(lo_[ok], la_[ok])
    assert np.abs(h[ok] - z).max() <= 1e-3
    rr, cc = m.project(lo_[ok], la_[ok], h[ok])
    assert np.hypot(rr - r[ok], cc - c[ok]).max() < 1e-6
    # the line of sight meets the terrain there and nowhere higher: a scan from the top
    k = int(np.flatnonzero(ok)[0])
    hs = np.linspace(1700.0, h[k] + 0.01, 40001)
    a, b = m.localize(np.full(hs.size, r[k]), np.full(hs.size, c[k]), hs)
    zz, _ = dem(a, b)
    assert (hs - zz > -1e-3).all()


# -- the footprint on a DEM --------------------------------------------------------------


def test_footprint_on_a_dem_reads_its_window_and_meets_the_terrain(scene, tmp_path, monkeypatch):
    pytest.importorskip("rasterio")
    from pbsensor.gis import footprint as fp

    m = scene.model
    x0, y0, x1, y1 = _box(m, scene)
    # a DEM four times the scene's extent each way: only the window is read
    w, h = x1 - x0, y1 - y0
    big = (x0 - 1.5 * w, y0 - 1.5 * h, x1 + 1.5 * w, y1 + 1.5 * h)
    Z, gt = _grid(big, 1 / 1200, _hills)
    p = _write_dem(tmp_path / "big.tif", Z, gt)
    sizes = []
    real = fp.read_dem

    def spy(*a, **k):
        g = real(*a, **k)
        sizes.append(g.values.size)
        return g

    monkeypatch.setattr(fp, "read_dem", spy)
    feat = fp.footprint_feature(scene, dem=p)
    assert sizes and sizes[0] < 0.25 * Z.size
    # every vertex is on the terrain and on its pixel's line of sight
    ring = np.array(feat["geometry"]["coordinates"][0])
    lon, lat = ring[:-1, 0], ring[:-1, 1]
    z, ok = DemGrid(Z.astype("float32"), gt)(lon, lat)
    assert ok.all()
    rr, cc = m.project(lon, lat, z)
    on_border = np.minimum.reduce(
        [
            np.abs(rr + 0.5),
            np.abs(rr - scene.n_rows + 0.5),
            np.abs(cc + 0.5),
            np.abs(cc - scene.n_cols + 0.5),
        ]
    )
    # 7 decimals of a degree are ~1 cm: well under a pixel
    assert on_border.max() < 0.05


def test_near_lonlat_is_the_spheres_own(scene):
    # the points of a ray at the search heights, from the one at the middle height
    from pbsensor.sensor.terrain import _near_lonlat

    m = scene.model
    r, c = _points(scene, 5000, seed=11)
    S, u = m.ray(r, c)
    S, u = S.T.copy(), u.T.copy()
    Xm, _ = m.earth.intersect(S, u, np.full(r.size, 800.0))
    lon_m, lat_m = m.earth.surface_lonlat_deg(Xm, 800.0)
    for h in (-500.0, 1600.0, 9000.0):
        X, _ = m.earth.intersect(S, u, np.full(r.size, h))
        lon, lat = m.earth.surface_lonlat_deg(X, h)
        lo2, la2 = _near_lonlat(Xm, lon_m, lat_m, X)
        assert np.abs(lo2 - lon).max() < 1e-12 and np.abs(la2 - lat).max() < 1e-12


def test_walk_without_cell_rows_is_the_same(scene):
    # a grid too large for the per-cell rows walks on the heights themselves
    m = scene.model
    Z, gt = _grid(_box(m, scene), 1 / 3600, _hills)
    r, c = _points(scene, 5000, seed=12)
    a = localize_on_dem(m, r, c, DemGrid(Z, gt), return_status=True)
    g = DemGrid(Z, gt)
    g.__dict__["_cell_rows"] = None
    b = localize_on_dem(m, r, c, g, return_status=True)
    assert not a[3].any() and not b[3].any()
    assert np.abs(a[2] - b[2]).max() <= 1e-3


def test_footprint_on_a_dem_of_nodata_is_refused(scene, tmp_path):
    pytest.importorskip("rasterio")
    Z, gt = _grid(_box(scene.model, scene), 1 / 1200, lambda X, Y: np.full(X.shape, np.nan))
    p = _write_dem(tmp_path / "holes.tif", Z, gt)
    with pytest.raises(InputError, match="does not cover the scene"):
        pbsensor.footprint(scene, dem=p)
