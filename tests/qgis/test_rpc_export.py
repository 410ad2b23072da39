"""Export RPC…: written into a raster or as _RPC.TXT, read back by GDAL, whose own RPC
transformer then agrees with the physical model; the raster is added warped."""

import numpy as np
import pytest
from conftest import critical, settle
from qgis.core import Qgis, QgsProject
from qgis.PyQt.QtWidgets import QDialogButtonBox


@pytest.fixture
def small(plugin, small_scene_doc):
    from pbsensor.io.scene import scene_from_dict

    plugin.set_scene(scene_from_dict(small_scene_doc))
    return plugin


def make_raster(path, n_rows, n_cols):
    from osgeo import gdal

    ds = gdal.GetDriverByName("GTiff").Create(str(path), n_cols, n_rows, 1, gdal.GDT_Byte)
    ds.GetRasterBand(1).WriteArray(
        (np.add.outer(np.arange(n_rows) // 50, np.arange(n_cols) // 50) % 2 * 200 + 30).astype(
            np.uint8
        )
    )
    ds = None
    return str(path)


def gdal_agrees(raster, model, h=150.0):
    """GDAL's RPC transformer (ground -> pixel) against the model's projection."""
    from osgeo import gdal

    ds = gdal.Open(raster)
    md = ds.GetMetadata("RPC")
    assert md and "LINE_NUM_COEFF" in md
    tr = gdal.Transformer(ds, None, ["METHOD=RPC", f"RPC_HEIGHT={h}"])
    rows, cols = np.meshgrid(
        np.linspace(0, ds.RasterYSize - 1, 7), np.linspace(0, ds.RasterXSize - 1, 7), indexing="ij"
    )
    lon, lat = model.localize(rows.ravel(), cols.ravel(), h)
    pts = np.column_stack([lon, lat, np.zeros_like(lon)])
    out, ok = tr.TransformPoints(1, pts)  # ground -> image (0 height: RPC_HEIGHT applies)
    out = np.asarray(out)
    assert all(ok)
    err = np.hypot(out[:, 0] - (cols.ravel() + 0.5), out[:, 1] - (rows.ravel() + 0.5))
    return float(err.max())


def _export(plugin, setup):
    plugin.actions["rpc"].trigger()
    dlg = plugin.dialogs["rpc"]
    setup(dlg)
    ok = dlg.buttonBox.button(QDialogButtonBox.Ok)
    assert ok.isEnabled(), dlg._problems()
    ok.click()
    settle()
    return dlg


def test_into_raster_read_by_gdal_and_added_warped(small, tmp_path, bar):
    raster = make_raster(tmp_path / "img.tif", small.scene.n_rows, small.scene.n_cols)

    def setup(dlg):
        dlg.rasterFile.setFilePath(raster)
        dlg.hMinEdit.setText("-100")
        dlg.hMaxEdit.setText("2000")
        dlg.addLayerCheck.setChecked(True)

    _export(small, setup)
    assert critical(bar) == []
    assert gdal_agrees(raster, small.scene.model) < 1e-3
    import pbsensor

    assert pbsensor.io.rpc_files.read_rpc(raster).height_off is not None
    layer = QgsProject.instance().mapLayer(small.layers["rpc_raster"])
    assert layer.isValid() and layer.crs().authid() == "EPSG:4326"
    fp = pbsensor.footprint(small.scene, h=0.0)
    ext = layer.extent()
    minx, miny, maxx, maxy = fp.bounds
    for a, b in (
        (ext.xMinimum(), minx),
        (ext.xMaximum(), maxx),
        (ext.yMinimum(), miny),
        (ext.yMaximum(), maxy),
    ):
        assert abs(a - b) < 0.01  # the warped raster covers the footprint


def test_rpc_txt_sidecar(small, tmp_path):
    raster = make_raster(tmp_path / "scene.tif", small.scene.n_rows, small.scene.n_cols)

    def setup(dlg):
        dlg.rasterFile.setFilePath(raster)
        dlg.txtRadio.setChecked(True)
        assert dlg.txtFile.filePath().endswith("scene_RPC.TXT")  # named for GDAL
        dlg.addLayerCheck.setChecked(False)

    _export(small, setup)
    assert (tmp_path / "scene_RPC.TXT").exists()
    assert gdal_agrees(raster, small.scene.model) < 1e-3


def test_bad_inputs_are_messages(small, tmp_path, bar):
    wrong = make_raster(tmp_path / "wrong.tif", 100, 100)

    def setup(dlg):
        dlg.rasterFile.setFilePath(wrong)
        dlg.addLayerCheck.setChecked(False)

    dlg = _export(small, setup)
    msgs = critical(bar)
    assert len(msgs) == 1 and "wrong.tif" in msgs[0] and "refusing" in msgs[0]
    from osgeo import gdal

    assert not gdal.Open(wrong).GetMetadata("RPC")  # nothing half-written
    small.actions["rpc"].trigger()
    assert dlg.isVisible() and dlg.rasterFile.filePath() == wrong  # reopened as it was
    dlg.hMaxEdit.setText("-600")
    assert "above the lowest" in dlg.hMaxMsg.text()
    assert not dlg.buttonBox.button(QDialogButtonBox.Ok).isEnabled()
    dlg.accept()  # forced: the message goes to the dialog bar
    settle()
    assert dlg.isVisible() and dlg.messages(Qgis.Critical)
