"""Footprint: the layer's geometry is exactly pbsensor.footprint (height, DEM, GeoPackage)."""

import numpy as np
import pytest
from conftest import critical, settle
from qgis.core import QgsProject, QgsRasterLayer, QgsVectorLayer
from qgis.PyQt.QtWidgets import QDialogButtonBox


@pytest.fixture
def small(plugin, small_scene_doc):
    from pbsensor.io.scene import scene_from_dict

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
    settle()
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


def _write_dem(path, bounds, nx, ny, values, epsg, nodata=None):
    """A Float32 GeoTIFF written with GDAL (north up, ``bounds`` in the CRS's x, y)."""
    from osgeo import gdal, osr

    minx, miny, maxx, maxy = bounds
    ds = gdal.GetDriverByName("GTiff").Create(str(path), nx, ny, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((minx, (maxx - minx) / nx, 0, maxy, 0, -(maxy - miny) / ny))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(epsg)
    ds.SetProjection(srs.ExportToWkt())
    band = ds.GetRasterBand(1)
    if nodata is not None:
        band.SetNoDataValue(nodata)
    band.WriteArray(values.astype(np.float32))
    ds = None


def _same_footprint(g, want):
    """Exactly the library's polygon, or (grids that differ in the last bit of the
    geotransform) the same vertices to 1e-9 degree."""
    if g.equals_exact(want, 0.0):
        return True
    a, b = np.asarray(g.exterior.coords), np.asarray(want.exterior.coords)
    return a.shape == b.shape and np.abs(a - b).max() <= 1e-9


def _dem_footprint(plugin, path):
    dem = QgsRasterLayer(str(path), "dem")
    assert dem.isValid()
    QgsProject.instance().addMapLayer(dem)

    def setup(dlg):
        dlg.demRadio.setChecked(True)
        dlg.demCombo.setLayer(dem)

    return _run(plugin, setup)


def test_dem_layer(small, tmp_path):
    import pbsensor

    # a DEM around the scene: 300 m + a slope, with nodata pixels away from the scene
    ref = pbsensor.footprint(small.scene, h=0.0)
    nx, ny = 120, 100
    z = 300.0 + 40.0 * np.arange(nx)[None, :] / nx + np.zeros((ny, 1))
    z[:3, :5] = -9999.0
    path = tmp_path / "dem.tif"
    _write_dem(path, ref.buffer(0.05).bounds, nx, ny, z, 4326, nodata=-9999.0)
    layer = _dem_footprint(small, path)
    g = _geom(layer)
    want = pbsensor.footprint(small.scene, dem=str(path))  # rasterio reads the file
    assert _same_footprint(g, want)
    assert not g.equals_exact(ref, 1e-7)  # the DEM moved the border
    assert next(layer.getFeatures())["dem"] == str(path)


def test_dem_layer_nodata_is_no_height(small, tmp_path, bar):
    """Nodata pixels are holes (not -9999 m heights): a DEM that is nodata over the
    scene is a one-line error naming the file, as in the library."""
    import pbsensor

    ref = pbsensor.footprint(small.scene, h=0.0)
    z = np.full((50, 60), 420.0)
    z[5:-5, 5:-5] = -9999.0
    path = tmp_path / "holes.tif"
    _write_dem(path, ref.buffer(0.05).bounds, 60, 50, z, 4326, nodata=-9999.0)
    dem = QgsRasterLayer(str(path), "holes")
    QgsProject.instance().addMapLayer(dem)
    with pytest.raises(pbsensor.InputError, match="DEM does not cover the scene"):
        pbsensor.footprint(small.scene, dem=str(path))
    assert small.add_footprint(dem_layer_id=dem.id()) is None
    msgs = critical(bar)
    assert len(msgs) == 1 and "DEM does not cover the scene" in msgs[0], msgs
    assert str(path) in msgs[0]


def test_dem_layer_in_a_projected_crs(small, tmp_path):
    """A UTM (EPSG:32604) DEM: the plugin's sampler transforms lon/lat with pyproj, as
    the library does for the file."""
    from pyproj import Transformer

    import pbsensor

    ref = pbsensor.footprint(small.scene, h=0.0)
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32604", always_xy=True)
    w, s, e, n = ref.buffer(0.05).bounds
    xs, ys = to_utm.transform([w, e, w, e], [s, s, n, n])
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    nx, ny = 90, 110
    cx = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    cy = y1 - (np.arange(ny) + 0.5) * (y1 - y0) / ny
    z = 150.0 + 0.004 * (cx[None, :] - x0) + 0.002 * (cy[:, None] - y0)
    path = tmp_path / "dem_utm.tif"
    _write_dem(path, (x0, y0, x1, y1), nx, ny, z, 32604)
    layer = _dem_footprint(small, path)
    assert QgsProject.instance().mapLayersByName("dem")[0].crs().authid() == "EPSG:32604"
    g = _geom(layer)
    want = pbsensor.footprint(small.scene, dem=str(path))
    assert _same_footprint(g, want)
    assert not g.equals_exact(ref, 1e-7)
    from pbsensor.gis.footprint import footprint_feature

    lo, hi = footprint_feature(small.scene, dem=str(path))["properties"]["dem_height_range_m"]
    assert 150.0 < lo < hi  # heights of the sloped DEM, not a constant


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
    settle()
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
        dlg.tolEdit.setText("0.006")  # 7 decimals can draw it (0.004 px: they cannot)
        dlg.heightEdit.setText("100")

    layer = _run(plugin, setup)
    fine = pbsensor.footprint(plugin.scene, h=100.0, tol_px=0.006)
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
    from pbsensor.io.scene import scene_from_dict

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
