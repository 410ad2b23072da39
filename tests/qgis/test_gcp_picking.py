"""The Georeferencer-like GCP workflow of the GCP table: picking the image point on the
raw image layer and the ground point on the canvas (real mouse events through the map
tools), live dX/dY/residual under the current model, .points files read and written,
the CRS chosen for files without one, heights from a DEM layer, and the smaller table
fixes (decimal comma, the summary with one bad cell)."""

import numpy as np
import pytest
from conftest import N, critical
from test_gcp_refine import gcp_dlg, utm_epsg, write_csv


def table_values(dlg, key):
    from pushbroom_qgis.gcp_dialog import COLUMNS

    return [dlg.table.item(r, COLUMNS.index(key)).text() for r in range(dlg.table.rowCount())]


def test_live_residuals_follow_the_current_model(plugin, truth, tmp_path):
    plugin.set_scene(truth["scene"])
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    live = np.array(dlg.live_values(), dtype=float)
    # independent: the model's own projection of each ground point
    r, c = truth["scene"].model.project(truth["lon"], truth["lat"], truth["h"])
    np.testing.assert_allclose(live[:, 0], c - truth["col"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(live[:, 1], r - truth["row"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(live[:, 2], np.hypot(c - truth["col"], r - truth["row"]), atol=1e-9)
    assert live[:, 2].max() > 0.5  # the truth's attitude is perturbed: pixels off
    assert table_values(dlg, "live_px")[0] == f"{live[0, 2]:.3f}"
    # a refinement makes the refined scene current: the live columns follow it
    task = plugin.refine(method="pointwise", eta_urad=50.0, degree=3)
    from conftest import wait_for

    wait_for(lambda: not task.is_running(), 120)
    after = np.array(dlg.live_values(), dtype=float)
    assert after[:, 2].max() < 0.05 < live[:, 2].max()
    # editing a ground point updates its row at once
    from pushbroom_qgis.gcp_dialog import COLUMNS

    dlg.table.item(0, COLUMNS.index("lon_deg")).setText(repr(truth["lon"][0] + 1e-4))
    edited = np.array(dlg.live_values(), dtype=float)
    assert abs(edited[0, 2] - after[0, 2]) > 1.0


def test_one_bad_cell_keeps_the_enabled_count(plugin, truth, tmp_path):
    from pushbroom_qgis.gcp_dialog import COLUMNS

    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    dlg.table.item(2, COLUMNS.index("row")).setText("12..5")
    text = dlg.summaryLabel.text()
    assert text.startswith(f"{N} GCPs, {N} enabled.") and "record 3" in text and "row" in text


def test_decimal_comma_in_a_cell(plugin, truth, tmp_path):
    from pushbroom_qgis.gcp_dialog import COLUMNS

    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    dlg.table.item(0, COLUMNS.index("h")).setText("123,5")
    assert dlg.records()[0]["h"] == 123.5


def test_points_file_round_trip_and_georeferencer_convention(plugin, truth, tmp_path):
    plugin.set_scene(truth["scene"])
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    from qgis.PyQt.QtCore import Qt

    from pushbroom_qgis.gcp_dialog import COLUMNS

    dlg.table.item(1, COLUMNS.index("enabled")).setCheckState(Qt.Unchecked)
    path = tmp_path / "g.points"
    assert dlg.export_points(str(path))
    lines = path.read_text().splitlines()
    from qgis.core import QgsCoordinateReferenceSystem

    assert lines[0].startswith("#CRS: ")
    assert QgsCoordinateReferenceSystem.fromWkt(lines[0][6:]).authid() == "EPSG:4326"
    assert lines[1] == "mapX,mapY,pixelX,pixelY,enable,dX,dY,residual"
    first = [float(v) for v in lines[2].split(",")]
    assert first[0] == truth["lon"][0] and first[1] == truth["lat"][0]
    # pixel corner coordinates, y down negative: x = col + 0.5, y = -(row + 0.5)
    assert first[2] == truth["col"][0] + 0.5 and first[3] == -(truth["row"][0] + 0.5)
    assert lines[3].split(",")[4] == "0"
    live = dlg.live_values()
    assert first[5] == pytest.approx(live[0][0]) and first[7] == pytest.approx(live[0][2])
    dlg2 = gcp_dlg(plugin)
    assert dlg2.import_points(str(path))
    recs = dlg2._safe_records_partial()
    np.testing.assert_allclose([r["row"] for r in recs], truth["row"], atol=1e-9, rtol=0)
    np.testing.assert_allclose([r["col"] for r in recs], truth["col"], atol=1e-9, rtol=0)
    np.testing.assert_allclose([r["lon_deg"] for r in recs], truth["lon"], atol=1e-12, rtol=0)
    assert [r["enabled"] for r in recs][:3] == [True, False, True]
    assert all(r["h"] is None for r in recs)  # .points carry no heights


def test_points_file_written_by_qgis_in_a_projected_crs(plugin, truth, tmp_path, bar):
    from pyproj import Transformer
    from qgis.core import QgsCoordinateReferenceSystem

    epsg = utm_epsg(float(truth["lon"][0]), float(truth["lat"][0]))
    tr = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    x, y = tr.transform(truth["lon"][:3], truth["lat"][:3])
    # as QGIS 3.22's Georeferencer writes it (no #CRS line in older files)
    body = "mapX,mapY,pixelX,pixelY,enable,dX,dY,residual\n" + "".join(
        f"{x[k]!r},{y[k]!r},{truth['col'][k] + 0.5!r},{-(truth['row'][k] + 0.5)!r},1,0,0,0\n"
        for k in range(3)
    )
    path = tmp_path / "utm.points"
    path.write_text(body)
    dlg = gcp_dlg(plugin)
    assert not dlg.import_points(str(path))
    from qgis.core import Qgis

    assert "choose the CRS" in dlg.messages(Qgis.Critical)[-1]
    dlg.crsWidget.setCrs(QgsCoordinateReferenceSystem(f"EPSG:{epsg}"))
    assert dlg.import_points(str(path))
    recs = dlg._safe_records_partial()
    np.testing.assert_allclose([r["lon_deg"] for r in recs], truth["lon"][:3], atol=1e-8, rtol=0)
    np.testing.assert_allclose([r["lat_deg"] for r in recs], truth["lat"][:3], atol=1e-8, rtol=0)
    np.testing.assert_allclose([r["row"] for r in recs], truth["row"][:3], atol=1e-12, rtol=0)


def test_csv_xy_without_crs_names_the_crs_selector(plugin, truth, tmp_path):
    from pyproj import Transformer
    from qgis.core import Qgis, QgsCoordinateReferenceSystem

    epsg = utm_epsg(float(truth["lon"][0]), float(truth["lat"][0]))
    x, y = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True).transform(
        truth["lon"], truth["lat"]
    )
    path = tmp_path / "xy.csv"
    path.write_text(
        "id,row,col,x,y,h\n"
        + "".join(
            f"{truth['id'][k]},{truth['row'][k]!r},{truth['col'][k]!r},{x[k]!r},{y[k]!r},"
            f"{truth['h'][k]!r}\n"
            for k in range(N)
        )
    )
    dlg = gcp_dlg(plugin)
    assert not dlg.load_file(str(path))
    msg = dlg.messages(Qgis.Critical)[-1]
    assert "CRS of a file without one" in msg and "crs=" not in msg and "--" not in msg
    dlg.crsWidget.setCrs(QgsCoordinateReferenceSystem(f"EPSG:{epsg}"))
    assert dlg.load_file(str(path))
    lon = [r["lon_deg"] for r in dlg.records()]
    np.testing.assert_allclose(lon, truth["lon"], atol=1e-8, rtol=0)


def plane_dem(path, lon0, lat0, lon1, lat1):
    """A lon/lat GeoTIFF DEM h = 100 + 1000 (lon - lon0) + 2000 (lat - lat0), exact under
    bilinear interpolation."""
    from osgeo import gdal, osr

    nx, ny = 60, 50
    rx, ry = (lon1 - lon0) / nx, (lat1 - lat0) / ny
    xc = lon0 + (np.arange(nx) + 0.5) * rx
    yc = lat1 - (np.arange(ny) + 0.5) * ry
    z = 100.0 + 1000.0 * (xc[None, :] - lon0) + 2000.0 * (yc[:, None] - lat0)
    ds = gdal.GetDriverByName("GTiff").Create(str(path), nx, ny, 1, gdal.GDT_Float64)
    ds.SetGeoTransform((lon0, rx, 0, lat1, 0, -ry))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z)
    ds = None
    return lambda lon, lat: (
        100.0 + 1000.0 * (np.asarray(lon) - lon0) + 2000.0 * (np.asarray(lat) - lat0)
    )


def test_heights_from_a_dem_layer_when_missing(plugin, truth, tmp_path):
    from qgis.core import QgsProject, QgsRasterLayer

    lon, lat = truth["lon"], truth["lat"]
    truth_h = plane_dem(
        tmp_path / "dem.tif", lon.min() - 0.05, lat.min() - 0.05, lon.max() + 0.05, lat.max() + 0.05
    )
    dem = QgsRasterLayer(str(tmp_path / "dem.tif"), "dem")
    assert dem.isValid()
    QgsProject.instance().addMapLayer(dem)
    plugin.set_scene(truth["scene"])
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    path = tmp_path / "g.points"
    assert dlg.export_points(str(path))
    assert dlg.import_points(str(path))
    with pytest.raises(Exception, match="no height"):
        dlg.records()
    dlg.demCombo.setLayer(dem)
    assert dlg.fill_heights() == N
    got = [r["h"] for r in dlg.records()]
    np.testing.assert_allclose(got, truth_h(lon, lat), atol=1e-6, rtol=0)


@pytest.fixture
def canvas(qgis_iface):
    c = qgis_iface.mapCanvas()
    c.resize(800, 600)
    c.show()
    yield c
    c.hide()


def click(canvas, tool, map_x, map_y):
    """A left click through Qt's event path (QTest on the canvas viewport) at the canvas
    pixel of a map point; returns the map point of that pixel."""
    from qgis.core import QgsPointXY
    from qgis.PyQt.QtCore import QPoint, Qt
    from qgis.PyQt.QtTest import QTest

    assert canvas.mapTool() is tool
    px = canvas.getCoordinateTransform().transform(QgsPointXY(map_x, map_y))
    pos = QPoint(int(round(px.x())), int(round(px.y())))
    QTest.mouseClick(canvas.viewport(), Qt.LeftButton, Qt.NoModifier, pos)
    return canvas.getCoordinateTransform().toMapCoordinates(pos)


def test_pick_a_gcp_on_the_canvas(plugin, truth, tmp_path, canvas):
    from osgeo import gdal
    from pyproj import Transformer
    from qgis.core import QgsCoordinateReferenceSystem, QgsProject, QgsRasterLayer, QgsRectangle

    scene = truth["scene"]
    raw = tmp_path / "raw.tif"  # the scene's image, not georeferenced (pixel/line)
    gdal.GetDriverByName("GTiff").Create(str(raw), scene.n_cols, scene.n_rows, 1).FlushCache()
    layer = QgsRasterLayer(str(raw), "raw image")
    assert layer.isValid()
    QgsProject.instance().addMapLayer(layer)
    # the canvas in the layer's (pixel) space for the image click
    crs = layer.crs() if layer.crs().isValid() else QgsCoordinateReferenceSystem()
    canvas.setDestinationCrs(crs)
    canvas.setExtent(QgsRectangle(0, -scene.n_rows, scene.n_cols, 0))
    plugin.set_scene(scene)
    dlg = gcp_dlg(plugin)
    dlg.set_records([])
    dlg.imageLayerCombo.setLayer(layer)
    tool = dlg.start_picking()
    assert canvas.mapTool() is tool
    row0, col0 = 812.3, 455.8
    p = click(canvas, tool, col0 + 0.5, -(row0 + 0.5))
    want_row, want_col = -p.y() - 0.5, p.x() - 0.5  # the pixel the click landed on
    upp = canvas.mapUnitsPerPixel()  # the click lands on a whole canvas pixel
    assert abs(want_row - row0) <= upp and abs(want_col - col0) <= upp
    assert "now click the ground point" in dlg.pickStatus.text(), dlg.messages()
    # the ground point on a UTM canvas (any CRS): transformed to WGS 84
    epsg = utm_epsg(float(truth["lon"][0]), float(truth["lat"][0]))
    canvas.setDestinationCrs(QgsCoordinateReferenceSystem(f"EPSG:{epsg}"))
    tr = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    x0, y0 = tr.transform(float(truth["lon"][3]), float(truth["lat"][3]))
    canvas.setExtent(QgsRectangle(x0 - 2000, y0 - 1500, x0 + 2000, y0 + 1500))
    ground_tool = canvas.mapTool()
    assert ground_tool is not tool
    g = click(canvas, ground_tool, x0, y0)
    recs = dlg._safe_records_partial()
    assert len(recs) == 1 and recs[0]["id"] == "GCP1"
    assert recs[0]["row"] == pytest.approx(want_row, abs=1e-9)
    assert recs[0]["col"] == pytest.approx(want_col, abs=1e-9)
    lon, lat = Transformer.from_crs(f"EPSG:{epsg}", "EPSG:4326", always_xy=True).transform(
        g.x(), g.y()
    )
    assert recs[0]["lon_deg"] == pytest.approx(lon, abs=1e-9)
    assert recs[0]["lat_deg"] == pytest.approx(lat, abs=1e-9)
    assert recs[0]["h"] is None  # no DEM chosen
    assert canvas.mapTool() is not ground_tool  # picking ended


def test_pick_the_image_point_on_a_layer_warped_with_the_model(plugin, truth, tmp_path, canvas):
    from qgis.core import QgsCoordinateReferenceSystem, QgsProject, QgsRectangle
    from test_rpc_export import make_raster

    from pbsensor.gis.rpc_fit import reference_height

    scene = truth["scene"]
    plugin.set_scene(scene)
    raster = make_raster(tmp_path / "img.tif", scene.n_rows, scene.n_cols)
    plugin.export_rpc(height_range=(-100.0, 1500.0), raster=raster, add_layer=True)
    warped = QgsProject.instance().mapLayer(plugin.layers["rpc_raster"])
    from pushbroom_qgis.gcp_points import is_pixel_space

    assert warped is not None and not is_pixel_space(warped)
    h0 = reference_height(scene)
    lon0, lat0 = scene.model.localize(700.0, 400.0, h0)
    canvas.setDestinationCrs(QgsCoordinateReferenceSystem("EPSG:4326"))
    canvas.setExtent(QgsRectangle(lon0 - 0.01, lat0 - 0.008, lon0 + 0.01, lat0 + 0.008))
    dlg = gcp_dlg(plugin)
    dlg.set_records([])
    dlg.imageLayerCombo.setLayer(warped)
    tool = dlg.start_picking()
    p = click(canvas, tool, float(lon0), float(lat0))
    # the image point: where the current model sees the clicked ground point
    r_want, c_want = scene.model.project(p.x(), p.y(), h0)
    assert abs(r_want - 700.0) < 20 and abs(c_want - 400.0) < 20
    g = click(canvas, canvas.mapTool(), float(lon0) + 0.002, float(lat0))
    rec = dlg._safe_records_partial()[0]
    assert rec["row"] == pytest.approx(float(r_want), abs=1e-6)
    assert rec["col"] == pytest.approx(float(c_want), abs=1e-6)
    assert rec["lon_deg"] == pytest.approx(g.x(), abs=1e-12)


def test_gcp_table_built_by_clicking_refines_the_scene(plugin, truth, tmp_path, canvas):
    # the "done when": a GCP table built by clicks on the canvas (image point on
    # the raw image, ground point on a lon/lat canvas, heights from a DEM) refines the
    # scene, as the library does with the same points
    from osgeo import gdal
    from qgis.core import QgsCoordinateReferenceSystem, QgsProject, QgsRasterLayer, QgsRectangle

    import pbsensor

    scene = truth["scene"]
    raw = tmp_path / "raw.tif"
    gdal.GetDriverByName("GTiff").Create(str(raw), scene.n_cols, scene.n_rows, 1).FlushCache()
    image = QgsRasterLayer(str(raw), "raw image")
    QgsProject.instance().addMapLayer(image)
    lon, lat = truth["lon"], truth["lat"]
    dem_h = plane_dem(
        tmp_path / "dem.tif", lon.min() - 0.05, lat.min() - 0.05, lon.max() + 0.05, lat.max() + 0.05
    )
    dem = QgsRasterLayer(str(tmp_path / "dem.tif"), "dem")
    QgsProject.instance().addMapLayer(dem)
    plugin.set_scene(scene)
    dlg = gcp_dlg(plugin)
    dlg.set_records([])
    dlg.imageLayerCombo.setLayer(image)
    dlg.demCombo.setLayer(dem)
    # where the perturbed attitude (truth) sees the ground points at the DEM's heights
    truth_model = scene.model.replace(
        attitude=scene.model.attitude.corrected(roll=[20e-6, 4e-6], pitch=[-10e-6])
    )
    clicks = []
    for k in range(len(lon)):
        g_lon, g_lat = float(lon[k]), float(lat[k])
        h = float(dem_h(g_lon, g_lat))
        r, c = truth_model.project(g_lon, g_lat, h)
        if not (5 < r < scene.n_rows - 5 and 5 < c < scene.n_cols - 5):
            continue  # seen outside the image at the DEM's height
        canvas.setDestinationCrs(QgsCoordinateReferenceSystem())
        canvas.setExtent(QgsRectangle(c - 200, -(r + 150), c + 200, -(r - 150)))
        tool = dlg.start_picking()
        p = click(canvas, tool, float(c) + 0.5, -(float(r) + 0.5))
        canvas.setDestinationCrs(QgsCoordinateReferenceSystem("EPSG:4326"))
        canvas.setExtent(QgsRectangle(g_lon - 0.001, g_lat - 0.0008, g_lon + 0.001, g_lat + 0.0008))
        q = click(canvas, canvas.mapTool(), g_lon, g_lat)
        clicks.append((-p.y() - 0.5, p.x() - 0.5, q.x(), q.y()))
    recs = dlg.records()
    assert len(recs) == len(clicks) >= 8
    np.testing.assert_allclose([x["row"] for x in recs], [c[0] for c in clicks], atol=1e-9)
    np.testing.assert_allclose(
        [x["h"] for x in recs], dem_h([c[2] for c in clicks], [c[3] for c in clicks]), atol=1e-6
    )
    task = plugin.refine(method="pointwise", eta_urad=50.0, degree=2)
    from conftest import wait_for

    wait_for(lambda: not task.is_running(), 120)
    assert task.outcome == "ok", task.error_message
    g = pbsensor.GcpSet.from_arrays(
        [x["id"] for x in recs],
        [x["row"] for x in recs],
        [x["col"] for x in recs],
        [x["lon_deg"] for x in recs],
        [x["lat_deg"] for x in recs],
        [x["h"] for x in recs],
    )
    want = pbsensor.refine_attitude(scene, g, eta_urad=50.0, degree=2)
    np.testing.assert_allclose(
        plugin.scene.model.attitude.roll, want.scene.model.attitude.roll, atol=1e-12, rtol=0
    )
    # the clicks are within a canvas pixel (< 1.5 px) of the truth: the live residual
    # under the refined model is about that, far below the unrefined one
    live = np.array(dlg.live_values(), dtype=float)[:, 2]
    assert live.max() < 3.0


def test_vendor_rpc_refinement_in_the_refine_dialog(plugin, small_scene_doc, tmp_path, bar):
    from qgis.PyQt.QtWidgets import QDialogButtonBox

    import pbsensor
    from pbsensor.io.rpc_files import read_rpc, write_rpc
    from pbsensor.io.scene import scene_from_dict
    from pbsensor.refine.rpc_bias import refine_rpc

    scene = scene_from_dict(small_scene_doc)
    plugin.set_scene(scene)
    rpc, _ = pbsensor.fit_rpc(scene, height_range=(-100.0, 1000.0))
    vendor = tmp_path / "vendor_RPC.TXT"
    write_rpc(rpc, vendor)
    rows = np.array([100.0, 900.0, 1800.0, 400.0, 1500.0])
    cols = np.array([200.0, 1200.0, 600.0, 1400.0, 100.0])
    lon, lat = rpc.localize(rows, cols, 120.0)
    dlg = gcp_dlg(plugin)
    dlg.set_records([])
    for k in range(5):  # the vendor RPC is 3 rows down, 1.5 columns left of the truth
        dlg.add_gcp(rows[k] + 3.0, cols[k] - 1.5, lon[k], lat[k], 120.0)
    plugin.actions["refine"].trigger()
    rd = plugin.dialogs["refine"]
    rd.rpcCheck.setChecked(True)
    ok = rd.buttonBox.button(QDialogButtonBox.Ok)
    assert not ok.isEnabled() and "Choose the vendor RPC" in rd.methodMsg.text()
    rd.rpcFile.setFilePath(str(vendor))
    out = tmp_path / "refined_RPC.TXT"
    rd.rpcOut.setFilePath(str(out))
    assert ok.isEnabled() and not rd.methodCombo.isEnabled()
    ok.click()
    assert out.is_file(), critical(bar)
    new = read_rpc(out)
    want, _rep = refine_rpc(rpc, rows + 3.0, cols - 1.5, lon, lat, np.full(5, 120.0), "shift")
    r1, c1 = new.project(lon, lat, 120.0)
    r2, c2 = want.project(lon, lat, 120.0)
    np.testing.assert_allclose(r1, r2, atol=1e-9)
    np.testing.assert_allclose(c1, c2, atol=1e-9)
    np.testing.assert_allclose(r1, rows + 3.0, atol=1e-3)
