"""pushbroom_qgis.dem_layer: a QGIS raster layer read as pbsensor's DEM grid equals GDAL's
own read of the file (values, nodata mask, geotransform, CRS), whole or in a window; the
scene window holds every point the DEM footprint samples; qgis.core only."""

import ast
import copy

import numpy as np
import pytest
from conftest import critical
from qgis.core import QgsProject, QgsRasterLayer, QgsRasterRange, QgsVectorLayer

#: (GDAL type name, numpy dtype, nodata or None)
DTYPES = [
    ("Int16", np.int16, -32768),
    ("UInt16", np.uint16, 0),
    ("Int32", np.int32, -99999),
    ("Float32", np.float32, -9999.0),
    ("Float32", np.float32, float("nan")),
    ("Float64", np.float64, None),
    ("Byte", np.uint8, 255),
]


@pytest.fixture
def dem_layer(installed):
    from pushbroom_qgis import dem_layer

    return dem_layer


@pytest.fixture
def small(plugin, small_scene_doc):
    from pbsensor.io.scene import scene_from_dict

    plugin.set_scene(scene_from_dict(small_scene_doc))
    return plugin


def write_geotiff(path, gt, values, *, epsg=4326, gdal_type="Float32", nodata=None):
    from osgeo import gdal, osr

    ny, nx = values.shape
    ds = gdal.GetDriverByName("GTiff").Create(
        str(path), nx, ny, 1, gdal.GetDataTypeByName(gdal_type)
    )
    ds.SetGeoTransform(gt)
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(epsg)
    ds.SetProjection(srs.ExportToWkt())
    band = ds.GetRasterBand(1)
    if nodata is not None:
        band.SetNoDataValue(nodata)
    band.WriteArray(values)
    ds = None
    return path


def gdal_read(path, window=None):
    """GDAL's own read: band 1 as float with GDAL's nodata mask as NaN, and the
    geotransform and WKT of the window."""
    from osgeo import gdal

    ds = gdal.Open(str(path))
    band = ds.GetRasterBand(1)
    args = () if window is None else tuple(int(v) for v in window)
    z = band.ReadAsArray(*args).astype(float)
    mask = band.GetMaskBand().ReadAsArray(*args)
    z[mask == 0] = np.nan
    gt = list(ds.GetGeoTransform())
    if window is not None:
        c0, r0 = window[:2]
        gt[0] += c0 * gt[1] + r0 * gt[2]
        gt[3] += c0 * gt[4] + r0 * gt[5]
    return z, tuple(gt), ds.GetProjection()


def _values(rng, dtype, shape, nodata):
    if np.dtype(dtype).kind == "f":
        z = rng.uniform(-400.0, 8800.0, shape).astype(dtype)
    else:
        info = np.iinfo(dtype)
        z = rng.integers(max(info.min, -400), min(info.max, 8800), shape, endpoint=True)
        z = z.astype(dtype)
    if nodata is not None:
        z[rng.random(shape) < 0.1] = nodata
    return z


def _same_crs(wkt_a, wkt_b):
    from pyproj import CRS

    return CRS.from_wkt(wkt_a) == CRS.from_wkt(wkt_b)


@pytest.mark.parametrize("gdal_type, dtype, nodata", DTYPES, ids=lambda v: str(v))
@pytest.mark.parametrize("epsg", [4326, 32631])
def test_whole_layer_is_gdals_read(dem_layer, tmp_path, gdal_type, dtype, nodata, epsg):
    rng = np.random.default_rng(len(gdal_type) + epsg)
    z = _values(rng, dtype, (37, 53), nodata)
    gt = (2.1, 0.00025, 0.0, 48.9, 0.0, -0.0002) if epsg == 4326 else (4.5e5, 30, 0, 5.4e6, 0, -30)
    path = write_geotiff(tmp_path / "dem.tif", gt, z, epsg=epsg, gdal_type=gdal_type, nodata=nodata)
    layer = QgsRasterLayer(str(path), "dem")
    assert layer.isValid()
    grid = dem_layer.read_dem_layer(layer)
    want, want_gt, wkt = gdal_read(path)
    assert grid.values.dtype == float and grid.values.shape == want.shape
    np.testing.assert_array_equal(grid.values, want)  # NaN where GDAL's mask is 0
    if nodata is not None:
        assert np.isnan(grid.values).any()
    np.testing.assert_allclose(grid.geotransform, want_gt, rtol=1e-12, atol=0)
    assert _same_crs(grid.crs_wkt, wkt)
    assert grid.label == str(path) and grid.window == (0, 0, 53, 37)


@pytest.mark.parametrize("gdal_type, dtype, nodata", DTYPES[:1] + DTYPES[4:5], ids=str)
def test_windows_are_gdals_windowed_read(dem_layer, tmp_path, gdal_type, dtype, nodata):
    rng = np.random.default_rng(3)
    z = _values(rng, dtype, (120, 150), nodata)
    gt = (4.5e5, 30.0, 0.0, 5.4e6, 0.0, -30.0)
    path = write_geotiff(
        tmp_path / "dem.tif", gt, z, epsg=32631, gdal_type=gdal_type, nodata=nodata
    )
    layer = QgsRasterLayer(str(path), "dem")
    for window in [(0, 0, 1, 1), (17, 5, 40, 31), (149, 119, 1, 1), (0, 60, 150, 60)]:
        grid = dem_layer.read_dem_layer(layer, window)
        want, want_gt, _wkt = gdal_read(path, window)
        np.testing.assert_array_equal(grid.values, want)
        np.testing.assert_allclose(grid.geotransform, want_gt, rtol=1e-12, atol=0)
        assert grid.window == window
    from pbsensor.errors import InputError

    for bad in [(140, 0, 11, 5), (-1, 0, 5, 5), (0, 0, 0, 3)]:
        with pytest.raises(InputError, match="window"):
            dem_layer.read_dem_layer(layer, bad)


def test_layer_nodata_settings(dem_layer, tmp_path):
    # the layer's own nodata ranges are holes; a layer set to ignore the source's nodata
    # value reads it as a height (what QGIS draws)
    z = np.arange(100, dtype=np.float32).reshape(10, 10)
    z[0, 0] = -9999.0
    path = write_geotiff(tmp_path / "dem.tif", (0, 1, 0, 10, 0, -1), z, nodata=-9999.0)
    layer = QgsRasterLayer(str(path), "dem")
    prov = layer.dataProvider()
    prov.setUserNoDataValue(1, [QgsRasterRange(20.0, 29.0)])  # both bounds included
    got = dem_layer.read_dem_layer(layer).values
    want = z.astype(float)
    want[0, 0] = np.nan
    want[2, :] = np.nan
    np.testing.assert_array_equal(got, want)
    prov.setUserNoDataValue(1, [QgsRasterRange(20.0, 29.0, QgsRasterRange.Exclusive)])
    want[2, 0] = 20.0
    want[2, 9] = 29.0
    np.testing.assert_array_equal(dem_layer.read_dem_layer(layer).values, want)
    prov.setUserNoDataValue(1, [])
    prov.setUseSourceNoDataValue(1, False)
    np.testing.assert_array_equal(dem_layer.read_dem_layer(layer).values, z.astype(float))


def test_not_a_dem(dem_layer, tmp_path):
    from pbsensor.errors import InputError

    vec = QgsVectorLayer("Point?crs=EPSG:4326", "points", "memory")
    with pytest.raises(InputError, match="'points' is not a valid raster layer"):
        dem_layer.read_dem_layer(vec)
    with pytest.raises(InputError, match="not a valid raster layer"):
        dem_layer.dem_layer_sampler(QgsRasterLayer(str(tmp_path / "missing.tif"), "gone"))


def _big_dem(tmp_path, scene, epsg=4326):
    """A 1.5° x 1.5° DEM (600 x 600 px) around a scene 1.3 km wide, in ``epsg``."""
    import pbsensor

    lon, lat = pbsensor.footprint(scene, h=0.0).centroid.coords[0]
    n = 600
    x = lon - 0.75 + (np.arange(n) + 0.5) * 1.5 / n
    y = lat + 0.75 - (np.arange(n) + 0.5) * 1.5 / n
    # 100 .. 900 m, hills 2 km apart
    z = (
        500.0
        + 400.0 * np.sin(2 * np.pi * x / 0.02)[None, :] * np.cos(2 * np.pi * y / 0.03)[:, None]
    )
    z[:20, :20] = -9999.0
    gt = (lon - 0.75, 1.5 / n, 0.0, lat + 0.75, 0.0, -1.5 / n)
    if epsg != 4326:
        from osgeo import gdal

        src = write_geotiff(tmp_path / "geo.tif", gt, z.astype(np.float32), nodata=-9999.0)
        path = tmp_path / f"dem_{epsg}.tif"
        gdal.Warp(str(path), str(src), dstSRS=f"EPSG:{epsg}", resampleAlg="bilinear")
        return path
    return write_geotiff(tmp_path / "dem.tif", gt, z.astype(np.float32), nodata=-9999.0)


@pytest.mark.parametrize("epsg", [4326, 32604])
def test_scene_window_holds_what_the_footprint_samples(small, dem_layer, tmp_path, epsg):
    """The scene reads a small window of a large DEM, and its footprint is the library's
    footprint of the whole file (rasterio)."""
    import pbsensor
    from pbsensor.gis.dem import grid_sampler

    scene = small.scene
    path = _big_dem(tmp_path, scene, epsg)
    layer = QgsRasterLayer(str(path), "big")
    window = dem_layer.scene_window(layer, scene)
    assert window is not None
    c0, r0, w, h = window
    assert w * h < 0.02 * layer.width() * layer.height()  # not the whole band
    grid = dem_layer.read_dem_layer(layer, window)
    whole = dem_layer.read_dem_layer(layer)
    np.testing.assert_array_equal(grid.values, whole.values[r0 : r0 + h, c0 : c0 + w])
    # every ground point of the footprint (at any height between the DEM's extremes)
    # falls inside the window, with the bilinear neighbours
    hmin, hmax = np.nanmin(whole.values), np.nanmax(whole.values)
    rows, cols = np.meshgrid(np.linspace(-0.5, 1999.5, 9), np.linspace(-0.5, 1499.5, 7))
    for hh in (hmin, hmax):
        lon, lat = scene.model.localize(rows.ravel(), cols.ravel(), hh)
        _h, inside = grid_sampler(grid.values, grid.geotransform, grid.crs_wkt)(lon, lat)
        assert inside.all()
    # the plugin's footprint (window) is the library's (whole file)
    sampler = dem_layer.dem_layer_sampler(layer, scene)
    assert sampler.__name__ == str(path)
    got = pbsensor.footprint(scene, dem=sampler)
    want = pbsensor.footprint(scene, dem=str(path))
    a, b = np.asarray(got.exterior.coords), np.asarray(want.exterior.coords)
    assert a.shape == b.shape and np.abs(a - b).max() <= 1e-9
    assert not got.equals_exact(pbsensor.footprint(scene, h=0.0), 1e-6)  # the DEM counts


def test_scene_window_falls_back_to_the_whole_layer(small, dem_layer, tmp_path, small_scene_doc):
    import pbsensor
    from pbsensor.geodesy.lon import wrap_lon_deg
    from pbsensor.io.scene import scene_from_dict

    scene = small.scene
    path = _big_dem(tmp_path, scene)
    layer = QgsRasterLayer(str(path), "big")
    # a scene across the antimeridian: no lon/lat window
    lon_c, _lat = scene.model.localize(1000.0, 750.0, 0.0)
    doc = copy.deepcopy(small_scene_doc)
    doc["orbit"]["node_lon_deg"] += float(wrap_lon_deg(180.0 - lon_c))
    far = scene_from_dict(doc)
    assert pbsensor.footprint(far, h=0.0).geom_type == "MultiPolygon"  # split at 180°
    assert dem_layer.scene_window(layer, far) is None
    # a DEM that does not reach the scene: read whole, the footprint says it (as before)
    z = np.full((10, 10), 100.0, np.float32)
    off = write_geotiff(tmp_path / "off.tif", (10.0, 0.1, 0, 10.0, 0, -0.1), z)
    off_layer = QgsRasterLayer(str(off), "off")
    assert dem_layer.scene_window(off_layer, scene) is None
    QgsProject.instance().addMapLayer(off_layer)
    assert small.add_footprint(dem_layer_id=off_layer.id()) is None
    assert "DEM does not cover the scene" in critical(small.iface.messageBar())[-1]


def test_dem_layer_module_uses_qgis_core_only(installed, plugins_dir):
    path = plugins_dir / "pushbroom_qgis" / "dem_layer.py"
    mods = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            mods.add("." * node.level + (node.module or ""))
    qt = {m for m in mods if m.startswith(("qgis", "PyQt", ".")) and "_vendor" not in m}
    assert qt == {"qgis.core"}, qt
