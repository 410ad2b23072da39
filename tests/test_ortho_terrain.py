"""``pbsensor ortho`` (GDAL's warper with RPC_DEM): markers drawn at known ground
points of a small scene, placed with the exact model on a DEM with relief, land on
those ground points in the orthoimage."""

import numpy as np
import pytest
from _shared import write_dem

import pbsensor
from pbsensor.io.scene import scene_from_dict, scene_to_dict
from pbsensor.sensor.terrain import read_dem

gdal = pytest.importorskip("osgeo.gdal")
rasterio = pytest.importorskip("rasterio")
from pbsensor.gis.ortho import orthorectify, utm_crs  # noqa: E402


def small_scene(n=1200, roll_deg=15.0):
    """A demo-like scene of n x n px, looking 15 deg across track (relief displaces
    the image by ~0.27 m per m of height)."""
    d = scene_to_dict(pbsensor.load_scene("demo"))
    d["instrument"] = {**d["instrument"], "n_cols": n}
    d["n_rows"] = n
    d.pop("duration_s", None)
    d["attitude"] = {"guidance": {**d["attitude"]["guidance"], "roll_deg": roll_deg}}
    return scene_from_dict(d)


def relief_dem(path, scene, res=1 / 7200):
    m = scene.model
    R = np.array([0, 0, scene.n_rows - 1, scene.n_rows - 1])
    C = np.array([0, scene.n_cols - 1, 0, scene.n_cols - 1])
    lon, lat = m.localize(R, C, 0.0)
    x0, y1 = lon.min() - 0.04, lat.max() + 0.04
    nx, ny = int((lon.max() + 0.04 - x0) / res), int((y1 - lat.min() + 0.04) / res)
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    lc, pc = lon.mean(), lat.mean()
    Z = 400 + 150 * np.sin((X - lc) * 900) * np.cos((Y - pc) * 700)  # hills of 400 +- 150 m
    return write_dem(path, Z, (x0, res, 0.0, y1, 0.0, -res))


def marker_image(path, scene, rows, cols, sigma=1.5):
    img = np.zeros((scene.n_rows, scene.n_cols), np.float32)
    R, C = np.mgrid[0 : scene.n_rows, 0 : scene.n_cols]
    for r, c in zip(rows, cols):
        sl = (slice(int(r) - 8, int(r) + 9), slice(int(c) - 8, int(c) + 9))
        img[sl] += 200 * np.exp(-((R[sl] - r) ** 2 + (C[sl] - c) ** 2) / (2 * sigma**2))
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=scene.n_cols,
        height=scene.n_rows,
        count=1,
        dtype="float32",
    ) as ds:
        ds.write(img, 1)
    return str(path)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("ortho")
    s = small_scene()
    dem = relief_dem(d / "dem.tif", s)
    grid = read_dem(dem)
    # ground points on a grid inside the scene, on the DEM (its bilinear heights)
    rr, cc = np.meshgrid(np.linspace(150, 1050, 5), np.linspace(150, 1050, 5))
    lon, lat, h = s.model.localize(rr.ravel(), cc.ravel(), dem=grid)
    z, ok = grid(lon, lat)
    assert ok.all() and np.abs(z - h).max() < 1e-3
    rows, cols = s.model.project(lon, lat, z)  # the exact model places the markers
    img = marker_image(d / "raw.tif", s, rows, cols)
    return d, s, dem, img, lon, lat


def _centroids(path, lon, lat, crs):
    from pyproj import Transformer

    with rasterio.open(path) as ds:
        a = ds.read(1).astype(float)
        tr = ds.transform
        assert ds.crs.to_string() == crs
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    fx, fy = ~tr * (np.asarray(x), np.asarray(y))
    fx, fy = fx - 0.5, fy - 0.5  # pixel-centre indices
    err = []
    for px, py in zip(fx, fy):
        j0, i0 = int(round(px)), int(round(py))
        w = a[i0 - 6 : i0 + 7, j0 - 6 : j0 + 7]
        w = np.where(w > 0.05 * w.max(), w, 0.0)
        II, JJ = np.mgrid[i0 - 6 : i0 + 7, j0 - 6 : j0 + 7]
        ci, cj = (w * II).sum() / w.sum(), (w * JJ).sum() / w.sum()
        err.append(np.hypot(ci - py, cj - px))
    return np.array(err)


def test_markers_land_on_their_ground_points(setup):
    d, s, dem, img, lon, lat = setup
    rep = orthorectify(img, s, d / "ortho.tif", dem=dem, res=0.7)
    crs = utm_crs(float(lon.mean()), float(lat.mean()))
    assert rep.crs == crs and "RPC fit" in rep.rpc_source
    err = _centroids(d / "ortho.tif", lon, lat, crs)
    print("ortho marker error px: max", err.max(), "mean", err.mean())
    assert err.max() < 0.5
    # without the DEM the relief displaces them by many pixels: the test can fail
    orthorectify(img, s, d / "flat.tif", res=0.7)
    # (a marker displaced out of its 13 x 13 px window has no centroid: NaN)
    flat = np.nan_to_num(_centroids(d / "flat.tif", lon, lat, crs), nan=np.inf)
    assert np.median(flat) > 5.0


def test_vendor_rpc_cog_and_bad_input(setup, tmp_path):
    d, s, dem, img, lon, lat = setup
    rpc, _ = pbsensor.fit_rpc(s, height_range=(0, 800))
    rep = orthorectify(
        img, rpc, tmp_path / "c.tif", dem=dem, res=1.0, cog=True, resampling="cubic", nodata=-1
    )
    assert rep.rpc_source == "vendor RPC"
    ds = gdal.Open(str(tmp_path / "c.tif"))
    assert ds.GetMetadataItem("LAYOUT", "IMAGE_STRUCTURE") == "COG"
    assert ds.GetRasterBand(1).GetNoDataValue() == -1
    ds = None
    assert _centroids(tmp_path / "c.tif", lon, lat, rep.crs).max() < 0.5
    with pytest.raises(pbsensor.InputError, match="rows x"):
        orthorectify(dem, s, tmp_path / "x.tif")
    with pytest.raises(pbsensor.InputError, match="resampling"):
        orthorectify(img, s, tmp_path / "x.tif", resampling="nearest-ish")
    assert not (tmp_path / "x.tif").exists()
