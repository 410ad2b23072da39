"""Footprint: the layer's geometry is exactly pbsensor.footprint (height, DEM, GeoPackage)."""

import numpy as np
import pytest
from conftest import critical, process_events
from qgis.core import QgsProject, QgsRasterLayer, QgsVectorLayer
from qgis.PyQt.QtWidgets import QDialogButtonBox


@pytest.fixture
def small(plugin, small_scene_doc):
    from pbsensor.scene import scene_from_dict
    plugin.set_scene(scene_from_dict(small_scene_doc))
    return plugin


def _geom(layer):
    import shapely
    feats = list(layer.getFeatures())
    assert len(feats) == 1
    return shapely.from_wkb(bytes(feats[0].geometry().asWkb()))


def _run(plugin, setup):
    plugin.actions["footprint"].trigger()
    dlg = plugin.dialogs["footprint"]
    setup(dlg)
    ok = dlg.buttonBox.button(QDialogButtonBox.Ok)
    assert ok.isEnabled(), dlg.messages()
    ok.click()
    process_events()
    return QgsProject.instance().mapLayer(plugin.layers["footprint"])


def test_memory_layer_at_height_equals_pbsensor(small, qgis_iface):
    import pbsensor

    def setup(dlg):
        dlg.heightEdit.setText("350")
        dlg.layerNameEdit.setText("fp350")
    layer = _run(small, setup)
    assert layer.providerType() == "memory" and layer.name() == "fp350"
    assert layer.crs().authid() == "EPSG:4326"
    ref = pbsensor.footprint(small.scene, h=350.0)
    g = _geom(layer)
    assert g.equals_exact(ref, 0.0)
    f = next(layer.getFeatures())
    assert f["rows"] == 2000 and f["cols"] == 1500 and f["height_m"] == 350.0
    # zoomed: the canvas shows the whole footprint
    ext = qgis_iface.mapCanvas().extent()
    minx, miny, maxx, maxy = ref.bounds
    assert ext.xMinimum() <= minx and ext.xMaximum() >= maxx
    assert ext.yMinimum() <= miny and ext.yMaximum() >= maxy


def test_geopackage_output(small, tmp_path):
    import pbsensor

    out = tmp_path / "fp.gpkg"

    def setup(dlg):
        dlg.gpkgRadio.setChecked(True)
        dlg.gpkgFile.setFilePath(str(out))
    layer = _run(small, setup)
    assert out.exists() and layer.providerType() == "ogr"
    again = QgsVectorLayer(f"{out}|layername=footprint", "x", "ogr")
    assert again.isValid() and again.featureCount() == 1
    assert _geom(again).equals_exact(pbsensor.footprint(small.scene, h=0.0), 0.0)


def test_dem_layer(small, tmp_path):
    from osgeo import gdal, osr

    import pbsensor
    # a DEM around the scene: 300 m + a slope
    ref = pbsensor.footprint(small.scene, h=0.0)
    minx, miny, maxx, maxy = ref.buffer(0.05).bounds
    nx, ny = 120, 100
    path = str(tmp_path / "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, nx, ny, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((minx, (maxx - minx) / nx, 0, maxy, 0, -(maxy - miny) / ny))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds.SetProjection(srs.ExportToWkt())
    z = 300.0 + 40.0 * np.arange(nx)[None, :] / nx + np.zeros((ny, 1))
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    dem = QgsRasterLayer(path, "dem")
    assert dem.isValid()
    QgsProject.instance().addMapLayer(dem)

    def setup(dlg):
        dlg.demRadio.setChecked(True)
        dlg.demCombo.setLayer(dem)
    layer = _run(small, setup)
    g = _geom(layer)
    assert g.equals_exact(pbsensor.footprint(small.scene, dem=path), 0.0)
    assert not g.equals_exact(ref, 1e-7)  # the DEM moved the border
    assert next(layer.getFeatures())["dem"] == path


def test_footprint_without_scene_is_a_message(plugin, bar):
    plugin.actions["footprint"].trigger()
    assert "footprint" not in plugin.dialogs
    from qgis.core import Qgis
    assert any("No scene yet" in m for m in bar.get_messages(Qgis.Warning))
    assert critical(bar) == []


def test_bad_outputs_are_message_bar_errors(small, tmp_path, bar, no_traceback_dialog):
    before = len(QgsProject.instance().mapLayers())
    # a GeoPackage in a folder that does not exist: QGIS's writer fails, one message
    bad = tmp_path / "no" / "such" / "dir" / "fp.gpkg"

    def setup(dlg):
        dlg.gpkgRadio.setChecked(True)
        dlg.gpkgFile.setFilePath(str(bad))
    small.actions["footprint"].trigger()
    dlg = small.dialogs["footprint"]
    setup(dlg)
    dlg.buttonBox.button(QDialogButtonBox.Ok).click()
    process_events()
    msgs = critical(bar)
    assert len(msgs) == 1 and str(bad) in msgs[0] and "cannot write the GeoPackage" in msgs[0]
    assert not bad.exists() and len(QgsProject.instance().mapLayers()) == before
    # a DEM layer removed from the project meanwhile
    assert small.add_footprint(dem_layer_id="gone") is None
    assert "no longer in the project" in critical(bar)[-1]
    assert no_traceback_dialog == []


def test_tolerance_field_is_used(plugin):
    import pbsensor
    plugin.set_scene(pbsensor.load_scene("demo"))  # 30000 columns: curved edges

    def setup(dlg):
        assert dlg.tolEdit.text() == "0.05"
        dlg.tolEdit.setText("0.001")
        dlg.heightEdit.setText("100")
    layer = _run(plugin, setup)
    fine = pbsensor.footprint(plugin.scene, h=100.0, tol_px=0.001)
    default = pbsensor.footprint(plugin.scene, h=100.0, tol_px=0.05)
    assert _geom(layer).equals_exact(fine, 0.0)
    assert len(default.exterior.coords) < len(fine.exterior.coords)  # the field matters
    # a bad tolerance is an inline message and blocks OK
    dlg = plugin.dialogs["footprint"]
    dlg.tolEdit.setText("0")
    assert "out of range" in dlg.tolMsg.text()
    assert not dlg.buttonBox.button(QDialogButtonBox.Ok).isEnabled()


def test_default_height_is_the_scene_reference_height(plugin, small_scene_doc):
    import copy

    import pbsensor
    from pbsensor.scene import scene_from_dict
    doc = copy.deepcopy(small_scene_doc)
    doc["attitude"]["guidance"]["h0"] = 850.0
    scene = scene_from_dict(doc)
    plugin.set_scene(scene)
    layer = _run(plugin, lambda dlg: None)
    assert plugin.dialogs["footprint"].heightEdit.text() == "850.0"
    assert _geom(layer).equals_exact(pbsensor.footprint(scene), 0.0)  # pbsensor's default
    assert _geom(layer).equals_exact(pbsensor.footprint(scene, h=850.0), 0.0)
    assert next(layer.getFeatures())["height_m"] == 850.0
    # a typed height is kept when the scene changes; an untouched one follows the scene
    dlg = plugin.dialogs["footprint"]
    dlg.heightEdit.setText("10")
    plugin.set_scene(scene_from_dict(small_scene_doc))
    plugin.actions["footprint"].trigger()
    assert dlg.heightEdit.text() == "10"
    dlg.heightEdit.setText("0")  # back to this scene's h0: follows the next scene
    plugin.set_scene(scene)
    plugin.actions["footprint"].trigger()
    assert dlg.heightEdit.text() == "850.0"
