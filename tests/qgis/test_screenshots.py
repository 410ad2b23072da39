"""Screenshots for the README: each dialog (QWidget.grab, offscreen) and a map with the
footprint, the RPC-warped image and the GCP residuals (QgsMapRendererParallelJob)."""

from conftest import process_events, wait_for
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsMapRendererParallelJob,
    QgsMapSettings,
    QgsProject,
)
from qgis.PyQt.QtCore import QSize
from qgis.PyQt.QtGui import QColor, QImage
from qgis.PyQt.QtWidgets import QDialogButtonBox
from test_gcp_refine import write_csv
from test_rpc_export import make_raster


def _check_png(path, min_colors=20):
    img = QImage(str(path))
    assert not img.isNull() and img.width() > 200 and img.height() > 150
    sample = {img.pixel(x, y) for x in range(0, img.width(), 7) for y in range(0, img.height(), 7)}
    assert len(sample) >= min_colors, path  # not a blank image


def _grab(dlg, path):
    dlg.resize(dlg.sizeHint().expandedTo(dlg.size()))
    process_events()
    assert dlg.grab().save(str(path))
    _check_png(path)


def test_dialog_and_map_screenshots(plugin, truth, docs_dir):
    import shutil
    import tempfile
    from pathlib import Path

    import pbsensor
    # fixed paths (they show in the dialogs): the screenshots are reproducible
    tmp_path = Path(tempfile.gettempdir()) / "pushbroom_demo"
    shutil.rmtree(tmp_path, ignore_errors=True)
    tmp_path.mkdir()

    # Scene… with the demo scene
    plugin.actions["scene"].trigger()
    sdlg = plugin.dialogs["scene"]
    process_events(300)
    sdlg._update_summary()
    _grab(sdlg, docs_dir / "qgis_scene_dialog.png")
    sdlg.reject()

    scene = truth["scene"]
    plugin.set_scene(scene)
    # Export RPC… (into the image, added warped)
    raster = make_raster(tmp_path / "scene.tif", scene.n_rows, scene.n_cols)
    plugin.actions["rpc"].trigger()
    rdlg = plugin.dialogs["rpc"]
    rdlg.rasterFile.setFilePath(raster)
    _grab(rdlg, docs_dir / "qgis_rpc_dialog.png")
    rdlg.buttonBox.button(QDialogButtonBox.Ok).click()
    # Footprint
    plugin.actions["footprint"].trigger()
    fdlg = plugin.dialogs["footprint"]
    _grab(fdlg, docs_dir / "qgis_footprint_dialog.png")
    fdlg.buttonBox.button(QDialogButtonBox.Ok).click()
    # GCPs with an outlier, refinement
    t = dict(truth)
    t["lon"] = truth["lon"].copy()
    t["lon"][5] += 0.002
    plugin.actions["gcps"].trigger()
    gdlg = plugin.dialogs["gcps"]
    assert gdlg.load_file(write_csv(tmp_path / "g.csv", t))
    gdlg.bar.clearWidgets()
    plugin.actions["refine"].trigger()
    fdlg2 = plugin.dialogs["refine"]
    _grab(fdlg2, docs_dir / "qgis_refine_dialog.png")
    fdlg2.buttonBox.button(QDialogButtonBox.Ok).click()
    wait_for(lambda: plugin.task is None)
    gdlg.bar.clearWidgets()
    gdlg.resize(1250, 740)
    _grab(gdlg, docs_dir / "qgis_gcp_table.png")
    gcps = gdlg.add_layer()

    # the map
    proj = QgsProject.instance()
    fp = proj.mapLayer(plugin.layers["footprint"])
    layers = [proj.mapLayer(plugin.layers["residuals"]), gcps, fp,
              proj.mapLayer(plugin.layers["rpc_raster"])]
    assert all(lyr is not None and lyr.isValid() for lyr in layers)
    ms = QgsMapSettings()
    ms.setLayers(layers)
    ms.setDestinationCrs(QgsCoordinateReferenceSystem("EPSG:4326"))
    ext = fp.extent()
    ext.scale(1.25)
    ms.setOutputSize(QSize(900, 700))
    ms.setExtent(ext)
    ms.setBackgroundColor(QColor(255, 255, 255))
    job = QgsMapRendererParallelJob(ms)
    job.start()
    job.waitForFinished()
    img = job.renderedImage()
    path = docs_dir / "qgis_map_footprint_gcps.png"
    assert img.save(str(path))
    _check_png(path, min_colors=4)
    # the rejected GCP is drawn red somewhere on the map
    reds = sum(1 for x in range(0, img.width(), 2) for y in range(0, img.height(), 2)
               if QColor(img.pixel(x, y)).red() > 180 and QColor(img.pixel(x, y)).green() < 60)
    assert reds > 5
    assert pbsensor.footprint(scene).intersects(pbsensor.footprint(plugin.scene))
