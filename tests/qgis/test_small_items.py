"""The smaller items of issue 14, one test each: unique GeoPackage tables, the reason
Export RPC's OK is disabled, messages without CLI syntax or files the zip lacks, nodata
holes in a DEM, the hint for GCPs far from the scene, the antimeridian zoom, decimal
commas, μ/J2 ranges, the spherical-Earth note, demo_gcps.csv in QGIS's CSV loader, Help."""

import json
import zipfile

import numpy as np
import pytest
from conftest import ROOT, critical, wait_for


def test_second_footprint_in_a_geopackage_is_a_new_table(plugin, truth, tmp_path):
    from qgis.core import QgsVectorLayer

    from pushbroom_qgis.layers import gpkg_layer_names

    plugin.set_scene(truth["scene"])
    path = str(tmp_path / "fp.gpkg")
    a = plugin.add_footprint(h=0.0, output_path=path, zoom=False)
    b = plugin.add_footprint(h=2000.0, output_path=path, zoom=False)
    assert sorted(gpkg_layer_names(path)) == ["footprint", "footprint_2"]
    la = QgsVectorLayer(f"{path}|layername=footprint", "a", "ogr")
    lb = QgsVectorLayer(f"{path}|layername=footprint_2", "b", "ogr")
    assert next(la.getFeatures())["height_m"] == 0.0
    assert next(lb.getFeatures())["height_m"] == 2000.0
    assert a.source() != b.source()


def test_export_rpc_says_why_ok_is_disabled(plugin, truth):
    from qgis.PyQt.QtWidgets import QDialogButtonBox

    from pushbroom_qgis.rpc_dialog import RpcDialog

    d = RpcDialog()
    d.set_scene(truth["scene"])
    d.rasterRadio.setChecked(True)
    ok = d.buttonBox.button(QDialogButtonBox.Ok)
    assert not ok.isEnabled()
    assert d.okReason.text() == "Choose the raster to write the RPC into."
    assert ok.toolTip() == d.okReason.text() and not d.okReason.isHidden()
    d.hMaxEdit.setText("-900")
    assert "Highest height: must be above the lowest height" in d.okReason.text()
    d.hMaxEdit.setText("9000")
    d.txtRadio.setChecked(True)
    d.txtFile.setFilePath("/tmp/x_RPC.TXT")
    d.addLayerCheck.setChecked(False)
    assert ok.isEnabled(), d.okReason.text()
    assert d.okReason.text() == "" and d.okReason.isHidden()


def test_plugin_messages_name_no_cli_flag_or_repository_file(plugin, small_scene_doc):
    from pbsensor.io.scene import scene_from_dict
    from pushbroom_qgis import core

    why = core.bundle_platform_problem(scene_from_dict(small_scene_doc))
    assert why and "examples/" not in why and ".json" not in why and "--" not in why


def test_dem_with_nodata_holes_says_holes(plugin, truth, tmp_path, bar):
    from osgeo import gdal, osr
    from qgis.core import QgsProject, QgsRasterLayer

    import pbsensor

    scene = truth["scene"]
    minx, miny, maxx, maxy = pbsensor.footprint(scene, h=0.0).buffer(0.05).bounds
    nx, ny = 80, 70
    z = np.full((ny, nx), 300.0)
    z[30:40, :] = -9999.0  # a band of nodata across the whole scene: under its border
    path = str(tmp_path / "holes.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, nx, ny, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((minx, (maxx - minx) / nx, 0, maxy, 0, -(maxy - miny) / ny))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).SetNoDataValue(-9999.0)
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    dem = QgsRasterLayer(path, "holes")
    QgsProject.instance().addMapLayer(dem)
    plugin.set_scene(scene)
    assert plugin.add_footprint(dem_layer_id=dem.id(), zoom=False) is None
    msgs = critical(bar)
    assert len(msgs) == 1 and "nodata holes under the scene" in msgs[0], msgs
    assert "Fill nodata" in msgs[0]


def test_gcps_far_from_the_scene_get_a_hint(plugin, truth, tmp_path, bar):
    from test_gcp_refine import write_csv

    far = dict(truth)
    far["lon"] = truth["lon"] + 0.2  # about 22 km east of where the scene sees them
    plugin.set_scene(truth["scene"])
    dlg = plugin.gcp_dialog()
    assert dlg.load_file(write_csv(tmp_path / "far.csv", far))
    task = plugin.refine(method="pointwise", eta_urad=50.0, degree=3)
    wait_for(lambda: not task.is_running(), 120)
    msgs = critical(bar)
    assert msgs and "above the bound" in msgs[-1], msgs
    assert "from where the scene sees them" in msgs[-1] and "km" in msgs[-1]
    assert "check their CRS" in msgs[-1]


def test_antimeridian_footprint_zooms_to_the_scene(plugin, small_scene_doc, qgis_iface):
    from qgis.core import QgsCoordinateReferenceSystem

    from pbsensor.io.scene import scene_from_dict

    doc = json.loads(json.dumps(small_scene_doc))
    scene = scene_from_dict(doc)
    lon_c, _ = scene.model.localize(1000.0, 750.0, 0.0)
    doc["orbit"]["node_lon_deg"] = 30.0 + (180.0 - float(lon_c))
    scene = scene_from_dict(doc)
    canvas = qgis_iface.mapCanvas()
    canvas.resize(800, 600)
    canvas.setDestinationCrs(QgsCoordinateReferenceSystem("EPSG:4326"))
    plugin.set_scene(scene)
    layer = plugin.add_footprint(zoom=True)
    assert layer.extent().width() > 359.0  # the two parts touch -180 and +180
    ext = canvas.extent()
    assert ext.width() < 5.0, ext.toString()
    assert abs(abs(ext.center().x()) - 180.0) < 2.0


@pytest.mark.parametrize(
    "text, value",
    [("2,5", 2.5), (" 12,25 ", 12.25), ("3.5", 3.5), ("1,000.5", None), ("1,2,3", None)],
)
def test_decimal_comma(text, value):
    from pushbroom_qgis.fields import parse_number

    if value is None:
        with pytest.raises(ValueError):
            parse_number(text)
    else:
        assert parse_number(text) == value


def test_scene_dialog_takes_the_moons_mu_and_a_large_j2(plugin):
    from pushbroom_qgis.scene_dialog import SceneDialog

    d = SceneDialog()
    d.fields["mu"].edit.setText("4.9028e12")  # the Moon (below the old 1e13 floor)
    d.fields["j2"].edit.setText("0,2")  # decimal comma, above the old 0.1 ceiling
    assert d.fields["mu"].error() is None and d.fields["mu"].value() == 4.9028e12
    assert d.fields["j2"].error() is None and d.fields["j2"].value() == 0.2
    d.fields["mu"].edit.setText("0")
    assert d.fields["mu"].error() is not None


def test_spherical_earth_footprint_says_so(plugin, truth, bar):
    from qgis.core import Qgis

    from pushbroom_qgis.layers import earth_note

    assert type(truth["scene"].model.earth).__name__ == "SphericalEarth"
    plugin.set_scene(truth["scene"])
    layer = plugin.add_footprint(zoom=False)
    note = earth_note(truth["scene"])
    assert "spherical coordinates" in note and "EPSG:4326" in note
    assert layer.abstract() == note and "(spherical Earth)" in layer.title()
    assert any(note in m for m in bar.get_messages(Qgis.Success))


def test_wgs84_scene_has_no_spherical_note():
    import pbsensor
    from pbsensor import WGS84Earth
    from pushbroom_qgis.layers import earth_note

    s = pbsensor.load_scene("demo")
    s = s.with_model(s.model.replace(earth=WGS84Earth()))
    assert earth_note(s) is None


def test_demo_gcps_csv_loads_in_qgis_delimited_text(plugin):
    from qgis.core import QgsVectorLayer

    path = ROOT / "tests" / "data" / "gcps" / "demo_gcps.csv"
    uri = f"file://{path}?delimiter=,&xField=lon&yField=lat&crs=EPSG:4326"
    layer = QgsVectorLayer(uri, "demo gcps", "delimitedtext")
    assert layer.isValid()
    feats = list(layer.getFeatures())
    assert len(feats) == 8 and feats[0]["id"] == "G1"
    assert all(not f.geometry().isNull() for f in feats)


def test_help_entry_and_page(installed, plugin_zip, menus):
    names = zipfile.ZipFile(plugin_zip).namelist()
    assert "pushbroom_qgis/help/index.html" in names
    assert [a.text() for n, a in menus.raster_menu][-1] == "Help"
    import os

    url = installed.open_help()
    assert os.path.isfile(url.toLocalFile())
    with open(url.toLocalFile(), encoding="utf-8") as fh:
        text = fh.read()
    for anchor in ("scene", "footprint", "gcps", "refine", "rpc", "processing", "deps"):
        assert f'id="{anchor}"' in text


def test_footprint_and_rpc_fit_run_in_background_tasks(plugin, truth, tmp_path, bar):
    from qgis.core import QgsProject, QgsWkbTypes

    from pushbroom_qgis.tasks import FunctionTask

    plugin.set_scene(truth["scene"])
    task = plugin.add_footprint(h=100.0, zoom=False, background=True)
    assert isinstance(task, FunctionTask)
    wait_for(lambda: not task.is_running(), 120)
    assert task.outcome == "ok"
    layer = QgsProject.instance().mapLayer(plugin.layers["footprint"])
    sync = plugin.add_footprint(h=100.0, zoom=False)
    assert layer.geometryType() == QgsWkbTypes.PolygonGeometry
    assert next(layer.getFeatures()).geometry().equals(next(sync.getFeatures()).geometry())
    out = tmp_path / "s_RPC.TXT"
    t2 = plugin.export_rpc(height_range=(-100.0, 1000.0), rpc_txt=str(out), background=True)
    wait_for(lambda: not t2.is_running(), 120)
    assert t2.outcome == "ok" and out.is_file()
    # cancelled before it ran: nothing written, one warning
    out2 = tmp_path / "c_RPC.TXT"
    t3 = plugin.export_rpc(height_range=(-100.0, 1000.0), rpc_txt=str(out2), background=True)
    t3.cancel()
    wait_for(lambda: not t3.is_running(), 120)
    assert t3.outcome == "cancelled" and not out2.exists()
    from qgis.core import Qgis

    assert any("RPC fit cancelled" in m for m in bar.get_messages(Qgis.Warning))
