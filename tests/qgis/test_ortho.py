"""``pbsensor:orthorectify`` (GDAL's warper through pbsensor's RPC) and
``pbsensor:localizepoints`` on a DEM with relief, in-process and through
``qgis_process`` on the installed zip: the output has the requested CRS and
resolution, and a marker painted in the raw image lands where the library's own
``orthorectify`` puts it and where the model localizes it on the terrain."""

import json

import numpy as np
import pytest
from test_processing import fresh_profile, points_layer, qp_run, run  # noqa: F401

MARKER = (1000, 750)  # (row, col) centre of the 5 x 5 marker of the raw image
RES_M = 2.0


def raw_image(path, n_rows, n_cols):
    """A uint8 GeoTIFF of the scene's size, 0 but a 5 x 5 block of 255 at MARKER."""
    from osgeo import gdal

    a = np.zeros((n_rows, n_cols), np.uint8)
    r, c = MARKER
    a[r - 2 : r + 3, c - 2 : c + 3] = 255
    ds = gdal.GetDriverByName("GTiff").Create(str(path), n_cols, n_rows, 1, gdal.GDT_Byte)
    ds.GetRasterBand(1).WriteArray(a)
    ds = None
    return path


def hill_dem(path, lon, lat):
    """A lon/lat DEM (Float32, 0.2° square around lon, lat) with an 1800 m Gaussian
    hill whose flank is under the marker (slope and height both matter)."""
    from osgeo import gdal, osr

    n, step = 400, 0.0005
    lon0, lat1 = lon - 0.1, lat + 0.1
    xc = lon0 + (np.arange(n) + 0.5) * step
    yc = lat1 - (np.arange(n) + 0.5) * step
    x, y = np.meshgrid(xc, yc)
    z = 200.0 + 1800.0 * np.exp(-(((x - lon - 0.004) / 0.01) ** 2 + ((y - lat) / 0.012) ** 2))
    ds = gdal.GetDriverByName("GTiff").Create(str(path), n, n, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((lon0, step, 0, lat1, 0, -step))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    return path


def marker_xy(path):
    """(x, y) in the raster's CRS of the centroid of its 255 pixels, and the raster."""
    from osgeo import gdal

    ds = gdal.Open(str(path))
    a = ds.GetRasterBand(1).ReadAsArray()
    gt = ds.GetGeoTransform()
    i, j = np.nonzero(a == 255)
    assert i.size > 0, path
    x = gt[0] + (j.mean() + 0.5) * gt[1]
    y = gt[3] + (i.mean() + 0.5) * gt[5]
    return (x, y), ds


@pytest.fixture(scope="module")
def ortho_case(tmp_path_factory, small_scene_doc):
    import pbsensor
    from pbsensor.gis.ortho import utm_crs
    from pbsensor.io.scene import scene_from_dict

    d = tmp_path_factory.mktemp("ortho")
    scene = scene_from_dict(small_scene_doc)
    sfile = d / "s.json"
    pbsensor.save_scene(scene, sfile)
    image = raw_image(d / "raw.tif", scene.n_rows, scene.n_cols)
    lon, lat = scene.model.localize(*MARKER, 0.0)
    dem = hill_dem(d / "dem.tif", lon, lat)
    # not the default CRS (the scene's own UTM zone): the next zone east
    crs = utm_crs(lon + 6.0, lat)
    assert crs != utm_crs(lon, lat)
    return dict(scene=scene, sfile=sfile, image=image, dem=dem, crs=crs, dir=d)


def expected_marker(case, crs):
    """The marker's ground point on the DEM (the model's own localize) in ``crs``."""
    from pyproj import Transformer

    lon, lat, h = case["scene"].model.localize(*MARKER, dem=str(case["dem"]))
    assert 400.0 < h < 2000.0  # on the hill's flank: relief displacement ≈ 0.1 h
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    return np.array([x, y]), h


def check_ortho(path, case, crs):
    from osgeo import osr

    xy, ds = marker_xy(path)
    gt = ds.GetGeoTransform()
    assert gt[1] == pytest.approx(RES_M) and gt[5] == pytest.approx(-RES_M)
    srs = osr.SpatialReference(wkt=ds.GetProjection())
    want = osr.SpatialReference()
    want.SetFromUserInput(crs)
    assert srs.IsSame(want), (srs.GetAuthorityCode(None), crs)
    return np.array(xy), ds


def test_orthorectify_algorithm_places_the_marker_as_the_library(installed, ortho_case):
    from qgis.core import QgsProject, QgsRasterLayer

    from pbsensor.gis.ortho import RESAMPLINGS, orthorectify
    from pushbroom_qgis.processing_provider import Orthorectify

    assert Orthorectify.RESAMPLINGS == RESAMPLINGS
    case = ortho_case
    img = QgsRasterLayer(str(case["image"]), "raw")
    dem = QgsRasterLayer(str(case["dem"]), "dem")
    assert img.isValid() and dem.isValid()
    QgsProject.instance().addMapLayers([img, dem])
    out = str(case["dir"] / "ortho_alg.tif")
    res, ok, fb, _ = run(
        "pbsensor:orthorectify",
        {
            "INPUT": img.id(),
            "SCENE": str(case["sfile"]),
            "DEM": dem.id(),
            "RESOLUTION": RES_M,
            "TARGET_CRS": case["crs"],
            "RESAMPLING": RESAMPLINGS.index("near"),
            "OUTPUT": out,
        },
    )
    assert ok and res["OUTPUT"] == out, fb.errors
    # GDAL's warper calls the progress callback from its threads too: their signals are
    # queued to this thread
    from conftest import process_events

    process_events(50)
    assert max(fb.progress) == 100 and len(fb.progress) > 5, fb.progress
    assert any(5.0 < p < 100.0 for p in fb.progress), fb.progress
    assert any("DEM layer's heights" in i for i in fb.infos), fb.infos
    got, ds = check_ortho(out, case, case["crs"])
    # the library's own orthorectify of the same image, scene, DEM and options
    ref = str(case["dir"] / "ortho_lib.tif")
    rep = orthorectify(
        case["image"],
        case["scene"],
        ref,
        dem=case["dem"],
        res=RES_M,
        crs=case["crs"],
        resampling="near",
    )
    lib, ds_lib = check_ortho(ref, case, case["crs"])
    assert ds.GetGeoTransform() == ds_lib.GetGeoTransform()
    assert (ds.RasterXSize, ds.RasterYSize) == (rep.width, rep.height)
    np.testing.assert_allclose(got, lib, atol=0.25 * RES_M, rtol=0)
    # and where the model puts the marker on the terrain (GDAL's RPC DEM transformer,
    # near resampling: within a pixel)
    want, h = expected_marker(case, case["crs"])
    np.testing.assert_allclose(got, want, atol=1.0 * RES_M, rtol=0)
    # the relief matters: at the scene's reference height the marker would be far off
    from pyproj import Transformer

    lon0, lat0 = case["scene"].model.localize(*MARKER, 0.0)
    flat = Transformer.from_crs("EPSG:4326", case["crs"], always_xy=True).transform(lon0, lat0)
    assert np.hypot(*(np.array(flat) - want)) > 20 * RES_M
    del ds, ds_lib


def test_orthorectify_defaults_and_cancel(installed, ortho_case):
    from qgis.core import QgsProject, QgsRasterLayer

    from pbsensor.gis.ortho import utm_crs

    case = ortho_case
    img = QgsRasterLayer(str(case["image"]), "raw")
    QgsProject.instance().addMapLayer(img)
    out = str(case["dir"] / "ortho_default.tif")
    # the default CRS is the scene's UTM zone
    res, ok, fb, _ = run(
        "pbsensor:orthorectify",
        {"INPUT": img.id(), "SCENE": str(case["sfile"]), "RESOLUTION": 4.0, "OUTPUT": out},
    )
    assert ok, fb.errors
    from osgeo import gdal, osr

    ds = gdal.Open(out)
    lon, lat = case["scene"].model.localize(*MARKER, 0.0)
    srs = osr.SpatialReference(wkt=ds.GetProjection())
    assert srs.GetAuthorityCode(None) == utm_crs(lon, lat).split(":")[1]
    assert res["CRS"] == utm_crs(lon, lat) and res["RESOLUTION"] == 4.0
    ds = None
    # a raw image of another size, or no model at all: one-line errors; Cancel stops
    from qgis.core import QgsProcessingContext, QgsProcessingException
    from test_processing import feedback_recorder, registry

    alg = registry().algorithmById("pbsensor:orthorectify")
    ctx = QgsProcessingContext()
    ctx.setProject(QgsProject.instance())
    for params, text in (
        ({"INPUT": img.id(), "SCENE": "demo", "OUTPUT": out}, "rows x"),
        ({"INPUT": img.id(), "OUTPUT": out}, "has no RPC"),
    ):
        fb = feedback_recorder()
        with pytest.raises(QgsProcessingException) as exc:
            alg.processAlgorithm(params, ctx, fb)
        assert text in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    fb = feedback_recorder()
    fb.cancel()
    with pytest.raises(QgsProcessingException, match="Cancelled"):
        alg.processAlgorithm(
            {"INPUT": img.id(), "SCENE": str(case["sfile"]), "RESOLUTION": 4.0, "OUTPUT": out},
            ctx,
            fb,
        )


def test_qgis_process_orthorectify_on_the_installed_zip(fresh_profile, ortho_case):  # noqa: F811
    from pbsensor.gis.ortho import orthorectify

    _base, env = fresh_profile
    case = ortho_case
    out = case["dir"] / "ortho_qp.tif"
    res = qp_run(
        env,
        "run",
        "pbsensor:orthorectify",
        "--",
        f"INPUT={case['image']}",
        f"SCENE={case['sfile']}",
        f"DEM={case['dem']}",
        f"RESOLUTION={RES_M}",
        f"TARGET_CRS={case['crs']}",
        "RESAMPLING=0",
        f"OUTPUT={out}",
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    doc = json.loads(res.stdout)
    assert doc["results"]["OUTPUT"] == str(out)
    got, ds = check_ortho(out, case, case["crs"])
    ref = case["dir"] / "ortho_lib_qp.tif"
    orthorectify(
        case["image"],
        case["scene"],
        ref,
        dem=case["dem"],
        res=RES_M,
        crs=case["crs"],
        resampling="near",
    )
    lib, ds_lib = check_ortho(ref, case, case["crs"])
    assert ds.GetGeoTransform() == ds_lib.GetGeoTransform()
    np.testing.assert_allclose(got, lib, atol=0.25 * RES_M, rtol=0)
    want, _h = expected_marker(case, case["crs"])
    np.testing.assert_allclose(got, want, atol=1.0 * RES_M, rtol=0)
    del ds, ds_lib


def test_localize_points_on_a_dem_with_relief_equals_the_library(installed, ortho_case):
    from qgis.core import QgsProject, QgsRasterLayer

    import pushbroom_qgis.dem_layer as dl

    case = ortho_case
    scene = case["scene"]
    rows = np.array([0.0, 400.0, 1000.0, 1000.0, 1500.5, 1999.0])
    cols = np.array([0.0, 300.0, 750.0, 760.25, 1200.0, 1499.0])
    layer = points_layer(rows, cols)
    dem = QgsRasterLayer(str(case["dem"]), "dem")
    QgsProject.instance().addMapLayers([layer, dem])
    windows = []
    real = dl.read_dem_layer

    def spy(lyr, window=None):
        windows.append(window)
        return real(lyr, window)

    dl.read_dem_layer = spy
    try:
        res, ok, fb, ctx = run(
            "pbsensor:localizepoints",
            {
                "SCENE": str(case["sfile"]),
                "INPUT": layer.id(),
                "DEM": dem.id(),
                "OUTPUT": "memory:",
            },
        )
    finally:
        dl.read_dem_layer = real
    assert ok, fb.errors
    # only the DEM window under the scene was read, not the whole band
    (w,) = windows
    assert w is not None and w[2] * w[3] < 0.5 * dem.width() * dem.height()
    out = ctx.getMapLayer(res["OUTPUT"])
    feats = sorted(out.getFeatures(), key=lambda f: (f["row"], f["col"]))
    lon, lat, h = scene.model.localize(rows, cols, dem=str(case["dem"]))
    assert np.ptp(h) > 300.0  # the points sit at very different terrain heights
    np.testing.assert_allclose([f["lon_deg"] for f in feats], lon, atol=1e-9, rtol=0)
    np.testing.assert_allclose([f["lat_deg"] for f in feats], lat, atol=1e-9, rtol=0)
    np.testing.assert_allclose([f["h_m"] for f in feats], h, atol=2e-3, rtol=0)
    assert [f["ok"] for f in feats] == [1] * rows.size
    # each ground point is on the terrain: the DEM's height there
    from pushbroom_qgis.dem_layer import dem_layer_grid

    z, inside = dem_layer_grid(dem, scene)(np.array(lon), np.array(lat))
    assert inside.all()
    np.testing.assert_allclose([f["h_m"] for f in feats], z, atol=2e-3, rtol=0)


def test_menu_entry_opens_the_processing_dialog_with_the_scene(
    plugin, ortho_case, qgis_iface, monkeypatch
):
    from qgis.core import QgsProject, QgsRasterLayer
    from qgis.gui import QgsBrowserGuiModel

    import pbsensor

    # pytest-qgis's iface answers browserModel() with a MagicMock, which Processing's
    # parameter widgets refuse; QGIS's own iface gives its browser model
    model = QgsBrowserGuiModel()
    monkeypatch.setattr(qgis_iface, "browserModel", lambda: model, raising=False)
    case = ortho_case
    img = QgsRasterLayer(str(case["image"]), "raw")
    QgsProject.instance().addMapLayer(img)
    qgis_iface.setActiveLayer(img)
    plugin.set_scene(case["scene"])
    action = plugin.actions["ortho"]
    assert action.text() == "Orthorectify…" and action.isEnabled()
    action.trigger()
    dlg = plugin.ortho_dialog
    try:
        assert dlg.isVisible()
        assert dlg.algorithm().id() == "pbsensor:orthorectify"
        params = dlg.mainWidget().createProcessingParameters()
        from pbsensor.io.scene import scene_to_dict

        got = pbsensor.load_scene(params["SCENE"])
        assert scene_to_dict(got) == scene_to_dict(case["scene"])
        assert params["INPUT"] in (img.id(), img.source(), img)
    finally:
        plugin.close_ortho_dialog()
    assert plugin.ortho_dialog is None


def test_cancel_during_the_warp_stops_gdal_and_writes_nothing(installed, ortho_case):
    from qgis.core import QgsProcessingContext, QgsProcessingException, QgsProject, QgsRasterLayer
    from test_processing import feedback_recorder, registry

    case = ortho_case
    img = QgsRasterLayer(str(case["image"]), "raw")
    QgsProject.instance().addMapLayer(img)
    out = case["dir"] / "ortho_cancelled.tif"
    alg = registry().algorithmById("pbsensor:orthorectify")
    ctx = QgsProcessingContext()
    ctx.setProject(QgsProject.instance())
    fb = feedback_recorder()
    # the user presses Cancel as soon as GDAL's warper reports progress (past the 5 % of
    # the RPC fit); GDAL calls back from its threads, so this is not a signal slot
    report = fb.setProgress

    def set_progress(p):
        report(p)
        fb.progress.append(p)
        if p > 5.0:
            fb.cancel()

    fb.setProgress = set_progress
    params = {
        "INPUT": img.id(),
        "SCENE": str(case["sfile"]),
        "RESOLUTION": 0.5,
        "OUTPUT": str(out),
    }
    with pytest.raises(QgsProcessingException, match="Cancelled"):
        alg.processAlgorithm(params, ctx, fb)
    assert any(p > 5.0 for p in fb.progress) and max(fb.progress) < 100.0, fb.progress
    assert not out.exists()
    assert not [p for p in case["dir"].iterdir() if p.name.startswith("ortho_cancelled")]


def test_qgis_process_localizepoints_on_a_dem(fresh_profile, ortho_case):  # noqa: F811
    from qgis.core import QgsVectorLayer

    _base, env = fresh_profile
    case = ortho_case
    rows, cols = np.array([10.0, 1000.0, 1990.5]), np.array([20.0, 750.0, 1400.0])
    csv = case["dir"] / "pts.csv"
    csv.write_text(
        "row,col\n" + "".join(f"{r},{c}\n" for r, c in zip(rows, cols)), encoding="utf-8"
    )
    out = case["dir"] / "ground.gpkg"
    res = qp_run(
        env,
        "run",
        "pbsensor:localizepoints",
        "--",
        f"SCENE={case['sfile']}",
        f"INPUT={csv}",
        f"DEM={case['dem']}",
        f"OUTPUT={out}",
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    layer = QgsVectorLayer(str(out), "g", "ogr")
    feats = sorted(layer.getFeatures(), key=lambda f: float(f["row"]))
    lon, lat, h = case["scene"].model.localize(rows, cols, dem=str(case["dem"]))
    np.testing.assert_allclose([f["lon_deg"] for f in feats], lon, atol=1e-9, rtol=0)
    np.testing.assert_allclose([f["lat_deg"] for f in feats], lat, atol=1e-9, rtol=0)
    np.testing.assert_allclose([f["h_m"] for f in feats], h, atol=2e-3, rtol=0)
    assert [f["ok"] for f in feats] == [1, 1, 1]
    del layer


def test_orthorectify_through_the_rasters_own_rpc(installed, ortho_case):
    import shutil

    from qgis.core import QgsProject, QgsRasterLayer

    import pbsensor
    from pbsensor.io.rpc_files import write_rpc_into_raster

    case = ortho_case
    rpc, _ = pbsensor.fit_rpc(case["scene"], height_range=(0.0, 2500.0))
    image = case["dir"] / "raw_rpc.tif"
    shutil.copy(case["image"], image)
    write_rpc_into_raster(rpc, image)
    img = QgsRasterLayer(str(image), "raw_rpc")
    dem = QgsRasterLayer(str(case["dem"]), "dem")
    QgsProject.instance().addMapLayers([img, dem])
    out = str(case["dir"] / "ortho_rpc.tif")
    res, ok, fb, _ = run(
        "pbsensor:orthorectify",
        {
            "INPUT": img.id(),
            "DEM": dem.id(),
            "RESOLUTION": RES_M,
            "TARGET_CRS": case["crs"],
            "RESAMPLING": 0,
            "OUTPUT": out,
        },
    )
    assert ok, fb.errors
    assert any("vendor RPC" in i for i in fb.infos), fb.infos
    got, ds = check_ortho(out, case, case["crs"])
    want, _h = expected_marker(case, case["crs"])
    np.testing.assert_allclose(got, want, atol=1.0 * RES_M, rtol=0)
    del ds
