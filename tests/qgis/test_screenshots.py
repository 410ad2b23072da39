"""Screenshots for the README: each dialog (QWidget.grab, offscreen) and a map with the
footprint, the RPC-warped image and the GCP residuals (QgsMapRendererParallelJob)."""

from conftest import process_events, settle, wait_for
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


def _near(c, rgb, tol=40):
    return all(abs(a - b) <= tol for a, b in zip((c.red(), c.green(), c.blue()), rgb))


def _draw_legend(img, layers):
    """Draw the QGIS legend of ``layers`` (QgsLegendRenderer) in the top-right corner of
    the rendered map; returns its size in pixels."""
    from qgis.core import (
        QgsLayerTree,
        QgsLayerTreeModel,
        QgsLegendRenderer,
        QgsLegendSettings,
        QgsRenderContext,
    )
    from qgis.PyQt.QtCore import QRectF
    from qgis.PyQt.QtGui import QPainter

    root = QgsLayerTree()
    for lyr in layers:
        root.addLayer(lyr)
    model = QgsLayerTreeModel(root)
    settings = QgsLegendSettings()
    settings.setTitle("Legend")
    renderer = QgsLegendRenderer(model, settings)
    painter = QPainter(img)
    painter.setRenderHint(QPainter.Antialiasing)
    px_per_mm = img.logicalDpiX() / 25.4
    # QGIS 3.22 draws the legend in millimetres: scale the painter, context factor 1
    ctx = QgsRenderContext.fromQPainter(painter)
    ctx.setScaleFactor(1.0)
    size_mm = renderer.minimumSize(ctx)
    w, h = size_mm.width() * px_per_mm, size_mm.height() * px_per_mm
    x0 = img.width() - w - 24  # top-right corner
    painter.fillRect(QRectF(x0 - 6, 6, w + 12, h + 12), QColor(255, 255, 255, 235))
    painter.setPen(QColor(120, 120, 120))
    painter.drawRect(QRectF(x0 - 6, 6, w + 12, h + 12))
    painter.translate(x0, 12)
    painter.scale(px_per_mm, px_per_mm)
    renderer.drawLegend(ctx)
    painter.end()
    return w, h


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
    # a scene with parts the dialog shows read-only (WGS 84, Kepler platform, orbit_attitude)
    from conftest import ROOT

    assert sdlg.load_file(str(ROOT / "examples" / "cbers2b_hrc" / "scene_kepler.json"))
    sdlg.bar.clearWidgets()
    sdlg._update_summary()
    assert len(sdlg.read_only_notes()) == 3
    _grab(sdlg, docs_dir / "qgis_scene_dialog_kepler.png")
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
    settle()
    # Footprint
    plugin.actions["footprint"].trigger()
    fdlg = plugin.dialogs["footprint"]
    _grab(fdlg, docs_dir / "qgis_footprint_dialog.png")
    fdlg.buttonBox.button(QDialogButtonBox.Ok).click()
    settle()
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
    # wide enough for every column (the status column last)
    tab = gdlg.table
    tab.resizeColumnsToContents()
    need = (
        tab.horizontalHeader().length()
        + tab.verticalHeader().width()
        + 2 * tab.frameWidth()
        + tab.verticalScrollBar().sizeHint().width()
    )
    extra = gdlg.width() - tab.viewport().width()
    gdlg.resize(max(1250, need + extra + 40), 740)
    process_events()
    last = tab.columnCount() - 1
    assert tab.columnViewportPosition(last) + tab.columnWidth(last) <= tab.viewport().width()
    _grab(gdlg, docs_dir / "qgis_gcp_table.png")
    gcps = gdlg.add_layer()

    # the map
    proj = QgsProject.instance()
    fp = proj.mapLayer(plugin.layers["footprint"])
    layers = [
        proj.mapLayer(plugin.layers["residuals"]),
        gcps,
        fp,
        proj.mapLayer(plugin.layers["rpc_raster"]),
    ]
    assert all(lyr is not None and lyr.isValid() for lyr in layers)
    ms = QgsMapSettings()
    ms.setLayers(layers)
    ms.setDestinationCrs(QgsCoordinateReferenceSystem("EPSG:4326"))
    ext = fp.extent()
    ext.scale(1.25)
    ms.setOutputSize(QSize(1250, 700))  # room on the right for the legend
    ms.setExtent(ext)
    ms.setBackgroundColor(QColor(255, 255, 255))
    job = QgsMapRendererParallelJob(ms)
    job.start()
    job.waitForFinished()
    img = job.renderedImage()
    legend_size = _draw_legend(img, layers[:3])
    assert legend_size[0] > 40 and legend_size[1] > 80
    path = docs_dir / "qgis_map_footprint_gcps.png"
    assert img.save(str(path))
    _check_png(path, min_colors=4)
    # the rejected GCP is drawn red somewhere on the map
    reds = sum(
        1
        for x in range(0, img.width(), 2)
        for y in range(0, img.height(), 2)
        if QColor(img.pixel(x, y)).red() > 180 and QColor(img.pixel(x, y)).green() < 60
    )
    assert reds > 5
    # before/after residual vectors are drawn (orange dashes, purple lines)
    vec = proj.mapLayer(plugin.layers["residuals"])
    assert {f["kind"] for f in vec.getFeatures()} == {"before", "after"}
    oranges = sum(
        1
        for x in range(0, img.width(), 2)
        for y in range(0, img.height(), 2)
        if _near(QColor(img.pixel(x, y)), (245, 121, 0))
    )
    assert oranges > 20
    assert pbsensor.footprint(scene).intersects(pbsensor.footprint(plugin.scene))
