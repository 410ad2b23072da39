"""The terrain commands and options (issue 11): --rpc for locate/project/geoloc,
locate --dem, geoloc --dem, refine-rpc --size and the guessed size, ERR_BIAS of a
refined RPC, angles and triangulate."""

import csv
import io

import numpy as np
import pytest
from _shared import write_dem
from click.testing import CliRunner

import pbsensor
from pbsensor.cli.main import cli
from pbsensor.io.rpc_files import read_rpc, write_rpc

gdal = pytest.importorskip("osgeo.gdal")
rasterio = pytest.importorskip("rasterio")


@pytest.fixture(scope="module")
def scene():
    return pbsensor.load_scene("demo")


@pytest.fixture(scope="module")
def demo_rpc(scene):
    return pbsensor.fit_rpc(scene)[0]


def _run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def _rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def hills_dem(path, scene, res=1 / 3600):
    m = scene.model
    R = np.array([0, 0, scene.n_rows - 1, scene.n_rows - 1])
    C = np.array([0, scene.n_cols - 1, 0, scene.n_cols - 1])
    lon, lat = m.localize(R, C, 0.0)
    x0, y1 = lon.min() - 0.03, lat.max() + 0.03
    nx, ny = int((lon.max() + 0.03 - x0) / res), int((y1 - lat.min() + 0.03) / res)
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    Z = 800 + 600 * np.sin(X * 200) * np.cos(Y * 170)
    return write_dem(path, Z, (x0, res, 0.0, y1, 0.0, -res))


def test_locate_and_project_take_an_rpc(tmp_path, scene, demo_rpc):
    write_rpc(demo_rpc, tmp_path / "d_RPC.TXT")
    res = _run("locate", "--rpc", tmp_path / "d_RPC.TXT", input="row,col,h\n100,200,50\n")
    assert res.exit_code == 0, res.output
    row = _rows(res.stdout)[0]
    lon, lat = scene.model.localize(100.0, 200.0, 50.0)
    assert abs(float(row["lon"]) - lon) < 1e-8 and abs(float(row["lat"]) - lat) < 1e-8
    res = _run("project", "--rpc", tmp_path / "d_RPC.TXT", input=f"lon,lat,h\n{lon},{lat},50\n")
    assert res.exit_code == 0, res.output
    row = _rows(res.stdout)[0]
    assert abs(float(row["row"]) - 100.0) < 1e-3 and abs(float(row["col"]) - 200.0) < 1e-3
    res = _run("locate", "--rpc", tmp_path / "d_RPC.TXT", "--scene", "demo", input="row,col\n")
    assert res.exit_code == 2 and "not both" in res.output


def test_locate_on_a_dem(tmp_path, scene, demo_rpc):
    dem = hills_dem(tmp_path / "dem.tif", scene)
    pts = "id,row,col\na,100,200\nb,20000,15000\n"
    out = []
    for src in (("--scene", "demo"), ("--rpc", tmp_path / "d.RPB")):
        write_rpc(demo_rpc, tmp_path / "d.RPB")
        res = _run("locate", *src, "--dem", dem, input=pts)
        assert res.exit_code == 0, res.output
        rows = _rows(res.stdout)
        assert [r["id"] for r in rows] == ["a", "b"]
        out.append(np.array([[float(r[k]) for k in ("lon", "lat", "h")] for r in rows]))
    from pbsensor.sensor.terrain import read_dem

    z, ok = read_dem(dem)(out[0][:, 0], out[0][:, 1])
    assert ok.all() and np.abs(out[0][:, 2] - z).max() < 2e-3  # %.4f in the CSV
    assert np.abs(out[0] - out[1]).max() < 1e-3  # the RPC fit: the same points
    res = _run("locate", "--dem", dem, "--height", "3", input=pts)
    assert res.exit_code == 2 and "not both" in res.output
    res = _run("locate", "--dem", tmp_path / "missing.tif", input=pts)
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "missing.tif" in res.stderr


def test_geoloc_on_a_dem_and_from_an_rpc(tmp_path, scene, demo_rpc):
    dem = hills_dem(tmp_path / "dem.tif", scene)
    res = _run("geoloc", "--scene", "demo", "--dem", dem, "--step", 2048, "-o", tmp_path / "g.vrt")
    assert res.exit_code == 0, res.output
    assert "on the DEM" in res.stdout
    with rasterio.open(tmp_path / "g_lonlat.tif") as ds:
        lon = ds.read(1)
        lat = ds.read(2)
    lon0, lat0, h0 = scene.model.localize(2048.0, 4096.0, dem=dem)
    assert abs(lon[1, 2] - lon0) < 1e-10 and abs(lat[1, 2] - lat0) < 1e-10
    # a bare _RPC.TXT: the size is guessed, and said
    write_rpc(demo_rpc, tmp_path / "d_RPC.TXT")
    res = _run("geoloc", "--rpc", tmp_path / "d_RPC.TXT", "--step", 4096, "-o", tmp_path / "r.vrt")
    assert res.exit_code == 0, res.output
    assert "size" in res.stderr and "assumed" in res.stderr
    size = f"{scene.n_rows}x{scene.n_cols}"
    res = _run(
        "geoloc",
        "--rpc",
        tmp_path / "d_RPC.TXT",
        "--size",
        size,
        "--step",
        4096,
        "-o",
        tmp_path / "r2.vrt",
    )
    assert res.exit_code == 0 and "assumed" not in res.stderr
    assert gdal.Open(str(tmp_path / "r2.vrt")).RasterXSize == scene.n_cols


def test_geoloc_vrt_names_image_and_grid_relative_to_itself(tmp_path, scene, monkeypatch):
    import shutil

    d = tmp_path / "a"
    d.mkdir()
    small = pbsensor.load_scene("demo")
    img = d / "img.tif"
    drv = gdal.GetDriverByName("GTiff")
    ds = drv.Create(
        str(img),
        small.n_cols,
        small.n_rows,
        1,
        gdal.GDT_Byte,
        options=["TILED=YES", "SPARSE_OK=TRUE"],
    )
    del ds  # closes (writes) the file
    res = _run("geoloc", "--scene", "demo", "--image", img, "--step", 4096, "-o", d / "g.vrt")
    assert res.exit_code == 0, res.output
    text = (d / "g.vrt").read_text()
    assert '<SourceFilename relativeToVRT="1">img.tif</SourceFilename>' in text
    assert '<MDI key="X_DATASET">g_lonlat.tif</MDI>' in text
    assert str(tmp_path) not in text  # no absolute path left anywhere
    before = gdal.Transformer(gdal.Open(str(d / "g.vrt")), None, [])
    want = before.TransformPoint(0, 1234.5, 2345.5)[1]
    del before
    shutil.move(str(d), str(tmp_path / "b"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # neither the old folder nor the new one
    moved = gdal.Open(str(tmp_path / "b" / "g.vrt"))
    # the pixel data and the geolocation grid both follow the folder
    assert moved.GetRasterBand(1).ReadAsArray(0, 0, 4, 4).shape == (4, 4)
    ok, got = gdal.Transformer(moved, None, []).TransformPoint(0, 1234.5, 2345.5)
    assert ok and np.allclose(got[:2], want[:2], rtol=0, atol=1e-12)
    # and GDAL's warper orthorectifies from the moved folder
    gdal.Warp(str(elsewhere / "o.tif"), moved, width=16, height=16)
    assert gdal.Open(str(elsewhere / "o.tif")).GetGeoTransform()[1] > 0


def test_guessed_size_below_2x2_is_an_error(tmp_path, demo_rpc):
    tiny = demo_rpc.replace(line_off=0.2, samp_off=0.2, n_rows=None, n_cols=None)
    write_rpc(tiny, tmp_path / "t_RPC.TXT")
    for cmd in (("geoloc", "-o", tmp_path / "t.vrt"), ("footprint",)):
        res = _run(*cmd, "--rpc", tmp_path / "t_RPC.TXT")
        assert res.exit_code == 2, res.output
        err = res.stderr.strip().splitlines()
        assert len(err) == 1 and "below 2 x 2" in err[0] and "--size" in err[0], res.stderr
    assert not (tmp_path / "t.vrt").exists()


def _gcps_csv(path, rpc, shift=(1.0, -2.0)):
    r = np.array([100.0, 20000.0, 30000.0, 5000.0, 12000.0])
    c = np.array([300.0, 15000.0, 2000.0, 25000.0, 9000.0])
    lon, lat = rpc.localize(r, c, 0.0)
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 0.3, (2, r.size))
    with open(path, "w") as f:
        f.write("id,row,col,lon,lat,h\n")
        for k in range(r.size):
            f.write(
                f"g{k},{r[k] + shift[0] + noise[0, k]},{c[k] + shift[1] + noise[1, k]},"
                f"{lon[k]:.12f},{lat[k]:.12f},0\n"
            )
    return noise


def test_refine_rpc_takes_size_and_sets_err_bias(tmp_path, scene, demo_rpc):
    write_rpc(demo_rpc.replace(err_bias=12.5), tmp_path / "d_RPC.TXT")
    noise = _gcps_csv(tmp_path / "g.csv", demo_rpc)
    args = ("refine-rpc", "--rpc", tmp_path / "d_RPC.TXT", "--gcp", tmp_path / "g.csv")
    res = _run(*args, "-o", tmp_path / "n_RPC.TXT")
    assert res.exit_code == 0, res.output
    assert "assumed" in res.stdout  # the bare _RPC.TXT's size, guessed and said
    res = _run(*args, "--size", f"{scene.n_rows}x{scene.n_cols}", "-o", tmp_path / "m_RPC.TXT")
    assert res.exit_code == 0 and "assumed" not in res.stdout, res.output
    new = read_rpc(tmp_path / "m_RPC.TXT")
    # ERR_BIAS: the GCPs' residual after the shift (noise sd 0.3 px, GSD ~0.7 m),
    # not the vendor's 12.5 m any more
    n = noise.shape[1]
    left = noise - noise.mean(axis=1, keepdims=True)
    expect = np.sqrt((left**2).sum() / (n - 1)) * 0.7
    assert new.err_bias != 12.5 and abs(new.err_bias - expect) < 0.25 * expect + 0.02
    # one GCP for a shift: nothing is left to say the residual: -1
    with open(tmp_path / "g1.csv", "w") as f:
        f.write(open(tmp_path / "g.csv").read().splitlines()[0] + "\n")
        f.write(open(tmp_path / "g.csv").read().splitlines()[1] + "\n")
    res = _run(
        "refine-rpc",
        "--rpc",
        tmp_path / "d_RPC.TXT",
        "--gcp",
        tmp_path / "g1.csv",
        "-o",
        tmp_path / "o_RPC.TXT",
    )
    assert res.exit_code == 0, res.output
    assert read_rpc(tmp_path / "o_RPC.TXT").err_bias == -1.0


def test_angles_at_the_centre_and_per_point(tmp_path, scene, demo_rpc):
    from pbsensor.gis.angles import view_angles

    res = _run("angles", "--scene", "demo")
    assert res.exit_code == 0, res.output
    row = _rows(res.stdout)[0]
    inc, az, _, _ = view_angles(
        scene.model, 0.5 * (scene.n_rows - 1), 0.5 * (scene.n_cols - 1), 0.0
    )
    assert (
        abs(float(row["incidence_deg"]) - inc) < 1e-5 and abs(float(row["azimuth_deg"]) - az) < 1e-5
    )
    assert 0 < float(row["off_nadir_deg"]) < inc
    write_rpc(demo_rpc, tmp_path / "d_RPC.TXT")
    pts = "row,col,h\n100,200,0\n30000,20000,500\n"
    res = _run(
        "angles", "--rpc", tmp_path / "d_RPC.TXT", "--rpc2", tmp_path / "d_RPC.TXT", input=pts
    )
    assert res.exit_code == 0, res.output
    rows = _rows(res.stdout)
    assert rows[0]["off_nadir_deg"] == ""  # an RPC does not know the satellite
    # the same view twice: no convergence
    assert all(abs(float(r["convergence_deg"])) < 1e-4 for r in rows)
    # a stereo pair: the convergence of the two guidance pitches (+-10 deg)
    from test_triangulate import stereo_pair

    from pbsensor.io.scene import save_scene

    a, b = stereo_pair()
    save_scene(a, tmp_path / "a.json")
    save_scene(b, tmp_path / "b.json")
    res = _run("angles", "--scene", tmp_path / "a.json", "--scene2", tmp_path / "b.json")
    assert res.exit_code == 0, res.output
    row = _rows(res.stdout)[0]
    assert 20 < float(row["convergence_deg"]) < 26
    assert (
        abs(
            float(row["base_to_height"]) - 2 * np.tan(np.radians(float(row["convergence_deg"]) / 2))
        )
        < 1e-5
    )


def test_triangulate_command(tmp_path):
    from test_triangulate import stereo_pair

    from pbsensor.io.scene import save_scene

    a, b = stereo_pair()
    save_scene(a, tmp_path / "a.json")
    save_scene(b, tmp_path / "b.json")
    r = np.array([10000.0, 20000.0])
    c = np.array([8000.0, 21000.0])
    lon, lat = a.model.localize(r, c, 321.0)
    rb, cb = b.model.project(lon, lat, 321.0)
    text = "id,row1,col1,row2,col2\n" + "".join(
        f"p{k},{r[k]},{c[k]},{float(rb[k])!r},{float(cb[k])!r}\n" for k in range(2)
    )
    res = _run(
        "triangulate",
        "--scene1",
        tmp_path / "a.json",
        "--scene2",
        tmp_path / "b.json",
        "-o",
        tmp_path / "o.csv",
        input=text,
    )
    assert res.exit_code == 0, res.output
    rows = _rows((tmp_path / "o.csv").read_text())
    assert [r_["id"] for r_ in rows] == ["p0", "p1"]
    assert all(abs(float(r_["h"]) - 321.0) < 1e-3 for r_ in rows), rows
    assert all(float(r_["miss_m"]) < 1e-3 for r_ in rows)
    res = _run("triangulate", "--scene1", "demo", input=text)
    assert res.exit_code == 2 and "--scene2 or --rpc2" in res.output


def test_ortho_command(tmp_path):
    from test_ortho_terrain import marker_image, relief_dem, small_scene

    from pbsensor.io.scene import save_scene

    s = small_scene(400)
    save_scene(s, tmp_path / "s.json")
    dem = relief_dem(tmp_path / "dem.tif", s)
    img = marker_image(tmp_path / "raw.tif", s, [200.0], [200.0])
    res = _run(
        "ortho",
        img,
        "--scene",
        tmp_path / "s.json",
        "--dem",
        dem,
        "--res",
        1.0,
        "-o",
        tmp_path / "o.tif",
    )
    assert res.exit_code == 0, res.output
    assert "RPC fit of the exact model" in res.stdout
    with rasterio.open(tmp_path / "o.tif") as ds:
        assert ds.crs.to_string().startswith("EPSG:327") and ds.res == (1.0, 1.0)
    # bad input: one line, exit 2, nothing written
    res = _run("ortho", dem, "--scene", tmp_path / "s.json", "-o", tmp_path / "bad.tif")
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.output
    assert not (tmp_path / "bad.tif").exists()
    res = _run(
        "ortho", img, "--scene", tmp_path / "s.json", "--crs", "EPSG:0", "-o", tmp_path / "bad.tif"
    )
    assert res.exit_code == 2 and "CRS" in res.stderr and not (tmp_path / "bad.tif").exists()


def test_footprint_tolerance_counts_the_7_decimal_rounding(scene):
    from pbsensor.gis.footprint import footprint_feature

    # 7 decimals move a vertex by up to ~0.8 cm, ~0.011 px at 0.7 m: 0.002 px cannot
    # be drawn, and is refused rather than reported met
    with pytest.raises(pbsensor.ProjectionError, match="7-decimal"):
        footprint_feature(scene, tol_px=0.002)
    f = footprint_feature(scene, tol_px=0.02)
    assert f["properties"]["border_max_deviation_px"] <= 0.02
    # measured independently on the written (rounded) polygon, 21 points a segment
    from shapely.geometry import shape
    from test_footprint import _border_distance_px

    x = np.array(shape(f["geometry"]).exterior.coords)
    a, b = x[:-1], x[1:]
    pts = a + np.linspace(0, 1, 21)[:, None, None] * (b - a)
    d = _border_distance_px(
        scene.model, scene.n_rows, scene.n_cols, pts[..., 0].ravel(), pts[..., 1].ravel(), 0.0
    )
    assert d.max() <= 0.02 + 1e-3, d.max()
