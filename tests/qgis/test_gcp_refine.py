"""GCP table (project layer in another CRS, Shapefile, GeoPackage in UTM, CSV), the
refinement task (same model as pbsensor/the CLI, residuals, rejection, undo, cancel)."""

import csv
import subprocess

import numpy as np
import pytest
from conftest import ROOT, critical, wait_for
from qgis.core import (
    Qgis,
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsField,
    QgsGeometry,
    QgsPointXY,
    QgsProject,
    QgsVectorLayer,
)
from qgis.PyQt.QtCore import QVariant
from qgis.PyQt.QtWidgets import QDialogButtonBox

N = 14


def write_csv(path, t, *, extra=None):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["id", "row", "col", "lon", "lat", "h"])
        for k in range(N):
            w.writerow([t["id"][k], repr(t["row"][k]), repr(t["col"][k]), repr(t["lon"][k]),
                        repr(t["lat"][k]), repr(t["h"][k])])
        for rec in extra or []:
            w.writerow(rec)
    return str(path)


def utm_epsg(lon, lat):
    return (32600 if lat >= 0 else 32700) + int((lon + 180) // 6) + 1


def write_ogr(path, t, driver, epsg):
    from osgeo import ogr, osr
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(epsg)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    wgs = osr.SpatialReference()
    wgs.ImportFromEPSG(4326)
    wgs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    ct = osr.CoordinateTransformation(wgs, srs)
    ds = ogr.GetDriverByName(driver).CreateDataSource(str(path))
    lyr = ds.CreateLayer("gcps", srs, ogr.wkbPoint)
    for name, typ in (("id", ogr.OFTString), ("row", ogr.OFTReal), ("col", ogr.OFTReal),
                      ("h", ogr.OFTReal)):
        lyr.CreateField(ogr.FieldDefn(name, typ))
    for k in range(N):
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetField("id", t["id"][k])
        f.SetField("row", float(t["row"][k]))
        f.SetField("col", float(t["col"][k]))
        f.SetField("h", float(t["h"][k]))
        x, y, _ = ct.TransformPoint(float(t["lon"][k]), float(t["lat"][k]))
        g = ogr.Geometry(ogr.wkbPoint)
        g.AddPoint_2D(x, y)
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    return str(path)


def check_table(dlg, t, tol_deg=1e-9):
    recs = dlg.records()
    assert [r["id"] for r in recs] == t["id"]
    np.testing.assert_array_equal([r["row"] for r in recs], t["row"])
    np.testing.assert_array_equal([r["col"] for r in recs], t["col"])
    np.testing.assert_array_equal([r["h"] for r in recs], t["h"])
    np.testing.assert_allclose([r["lon_deg"] for r in recs], t["lon"], atol=tol_deg, rtol=0)
    np.testing.assert_allclose([r["lat_deg"] for r in recs], t["lat"], atol=tol_deg, rtol=0)
    assert all(r["enabled"] for r in recs)


def gcp_dlg(plugin):
    plugin.actions["gcps"].trigger()
    dlg = plugin.dialogs["gcps"]
    assert dlg.isVisible()
    return dlg


def test_csv(plugin, truth, tmp_path):
    dlg = gcp_dlg(plugin)
    dlg.gcpFile.setFilePath(write_csv(tmp_path / "g.csv", truth))
    dlg.loadFileButton.click()
    check_table(dlg, truth, 0.0)
    assert f"{N} GCPs, {N} enabled." in dlg.summaryLabel.text()


def test_shapefile(plugin, truth, tmp_path):
    dlg = gcp_dlg(plugin)
    dlg.gcpFile.setFilePath(write_ogr(tmp_path / "g.shp", truth, "ESRI Shapefile", 4326))
    dlg.loadFileButton.click()
    check_table(dlg, truth, 1e-12)


def test_geopackage_in_utm(plugin, truth, tmp_path):
    epsg = utm_epsg(truth["lon"].mean(), truth["lat"].mean())
    dlg = gcp_dlg(plugin)
    dlg.gcpFile.setFilePath(write_ogr(tmp_path / "g.gpkg", truth, "GPKG", epsg))
    dlg.loadFileButton.click()
    check_table(dlg, truth, 1e-9)


def test_project_layer_in_web_mercator_with_field_combos(plugin, truth):
    crs = QgsCoordinateReferenceSystem("EPSG:3857")
    layer = QgsVectorLayer("Point?crs=EPSG:3857", "my gcps", "memory")
    pr = layer.dataProvider()
    pr.addAttributes([QgsField("gcp_name", QVariant.String), QgsField("img_line", QVariant.Double),
                      QgsField("img_sample", QVariant.Double), QgsField("alt", QVariant.Double)])
    layer.updateFields()
    tr = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"), crs,
                                QgsProject.instance())
    feats = []
    for k in range(N):
        f = QgsFeature(layer.fields())
        p = tr.transform(QgsPointXY(truth["lon"][k], truth["lat"][k]))
        f.setGeometry(QgsGeometry.fromPointXY(p))
        f.setAttributes([truth["id"][k], float(truth["row"][k]), float(truth["col"][k]),
                         float(truth["h"][k])])
        feats.append(f)
    pr.addFeatures(feats)
    QgsProject.instance().addMapLayer(layer)
    dlg = gcp_dlg(plugin)
    dlg.layerCombo.setLayer(layer)
    for combo, name in ((dlg.idField, "gcp_name"), (dlg.rowField, "img_line"),
                        (dlg.colField, "img_sample"), (dlg.hField, "alt")):
        combo.setField(name)
    dlg.loadLayerButton.click()
    check_table(dlg, truth, 1e-9)


def test_bad_gcp_file_and_cells_are_messages(plugin, truth, tmp_path, bar):
    dlg = gcp_dlg(plugin)
    path = write_csv(tmp_path / "bad.csv", truth, extra=[["X1", "10", "oops", "30", "40", "0"]])
    dlg.gcpFile.setFilePath(path)
    dlg.loadFileButton.click()
    msg = dlg.messages(Qgis.Critical)
    assert len(msg) == 1 and path in msg[0] and f"record {N + 1}" in msg[0] and "'col'" in msg[0]
    assert dlg.table.rowCount() == 0
    # a bad cell typed into the table: refining says where
    dlg.gcpFile.setFilePath(write_csv(tmp_path / "g.csv", truth))
    dlg.loadFileButton.click()
    dlg.table.item(2, 1).setText("twelve")
    plugin.set_scene(truth["scene"])
    plugin.actions["refine"].trigger()
    assert "refine" not in plugin.dialogs
    assert any("GCP table, record 3 (id P02), field 'row'" in m for m in critical(bar))
    # a GCP outside the image: pbsensor's GcpError in the message bar, scene unchanged
    dlg.table.item(2, 1).setText("99999")
    before = plugin.scene
    task = plugin.refine(method="pointwise", eta_urad=50, degree=3)
    wait_for(lambda: plugin.task is None)
    assert plugin.scene is before and task.outcome == "error"
    assert any("outside the image" in m for m in critical(bar))


def _refine_via_dialog(plugin, method="pointwise", eta="50", degree="3"):
    plugin.actions["refine"].trigger()
    rdlg = plugin.dialogs["refine"]
    i = rdlg.methodCombo.findData(method)
    assert i >= 0
    rdlg.methodCombo.setCurrentIndex(i)
    rdlg.etaEdit.setText(eta)
    rdlg.degreeEdit.setText(degree)
    rdlg.buttonBox.button(QDialogButtonBox.Ok).click()
    assert plugin.task is not None
    wait_for(lambda: plugin.task is None)


@pytest.mark.parametrize("method", ["pointwise", "global"])
def test_refine_gives_the_library_and_cli_model(plugin, truth, tmp_path, method, bar):
    import pbsensor
    from pbsensor.scene import scene_to_dict
    gfile = write_csv(tmp_path / "g.csv", truth)
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(gfile)
    scene = truth["scene"]
    plugin.set_scene(scene)
    _refine_via_dialog(plugin, method)
    assert plugin.previous_scenes == [scene]
    ref = pbsensor.refine_attitude(scene, pbsensor.gcps.read_gcps(gfile), eta_urad=50.0,
                                   degree=3, method=method)
    assert plugin.scene.model.attitude == ref.scene.model.attitude
    assert scene_to_dict(plugin.scene) == scene_to_dict(ref.scene)
    # before/after RMSE in the message and per-GCP residuals in the table
    assert plugin.last_summary and "→" in plugin.last_summary
    recs = dlg.records()
    rep = ref.report
    np.testing.assert_array_equal([r["res_before_px"] for r in recs],
                                  rep.image_residual_before_px)
    np.testing.assert_array_equal([r["res_after_px"] for r in recs],
                                  rep.image_residual_after_px)
    assert rep.rmse_image_after_px < 0.01 * rep.rmse_image_before_px
    assert all(r["status"] == "used" for r in recs)
    # the CLI (pbsensor refine) writes the same scene
    cli = ROOT / ".venv-qgis" / "bin" / "pbsensor"
    scene_file = tmp_path / "scene.json"
    pbsensor.save_scene(scene, scene_file)
    out = tmp_path / "refined.json"
    res = subprocess.run([str(cli), "refine", "--scene", str(scene_file), "--gcp", gfile,
                          "--method", method, "--eta-urad", "50", "--degree", "3",
                          "-o", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert pbsensor.load_scene(out).model.attitude == plugin.scene.model.attitude
    assert scene_to_dict(pbsensor.load_scene(out)) == scene_to_dict(plugin.scene)
    # undo restores the previous scene
    plugin.actions["undo"].trigger()
    assert plugin.scene is scene and plugin.previous_scenes == []
    assert all(r["res_after_px"] is None for r in dlg.records())
    assert critical(bar) == []


def test_outlier_is_rejected_and_marked(plugin, truth, tmp_path):
    t = dict(truth)
    t["lon"] = truth["lon"].copy()
    t["lon"][5] += 0.002  # ~150 m off
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", t))
    plugin.set_scene(truth["scene"])
    _refine_via_dialog(plugin)
    recs = dlg.records()
    assert recs[5]["status"].startswith("rejected") and recs[5]["rejected"]
    assert all(r["status"] == "used" for k, r in enumerate(recs) if k != 5)
    layer = dlg.add_layer()
    f = {x["id"]: x for x in layer.getFeatures()}
    assert f["P05"]["rejected"] == 1 and f["P00"]["rejected"] == 0
    rules = layer.renderer().rootRule().children()
    assert rules[0].label() == "rejected"
    # feature P05 is drawn by the 'rejected' rule
    from qgis.core import QgsRenderContext
    ctx = QgsRenderContext()
    layer.renderer().startRender(ctx, layer.fields())
    syms = layer.renderer().symbolsForFeature(f["P05"], ctx)
    layer.renderer().stopRender(ctx)
    assert syms and syms[0].symbolLayer(0).shape() == rules[0].symbol().symbolLayer(0).shape()


def test_disabled_gcps_are_not_used(plugin, truth, tmp_path):
    from qgis.PyQt.QtCore import Qt
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    dlg.table.item(0, 6).setCheckState(Qt.Unchecked)
    plugin.set_scene(truth["scene"])
    _refine_via_dialog(plugin)
    recs = dlg.records()
    assert recs[0]["status"] == "disabled" and not recs[0]["enabled"]


def test_export_csv_and_geopackage(plugin, truth, tmp_path):
    import pbsensor
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    plugin.set_scene(truth["scene"])
    _refine_via_dialog(plugin)
    out = tmp_path / "out.csv"
    assert dlg.export_csv(str(out))
    back = pbsensor.gcps.read_gcps(out)
    assert back.id.tolist() == truth["id"]
    np.testing.assert_array_equal(back.lon_deg, truth["lon"])
    rows = list(csv.DictReader(open(out)))
    assert float(rows[0]["res_after_px"]) < 1e-3 and rows[0]["status"] == "used"
    gp = tmp_path / "out.gpkg"
    assert dlg.export_gpkg(str(gp))
    back = pbsensor.gcps.read_gcps(gp)  # pbsensor reads what the plugin wrote
    np.testing.assert_array_equal(back.row, truth["row"])
    np.testing.assert_allclose(back.lat_deg, truth["lat"], atol=1e-12, rtol=0)
    lyr = QgsVectorLayer(f"{gp}|layername=gcps", "g", "ogr")
    assert lyr.isValid() and lyr.featureCount() == N
    assert "res_after_px" in lyr.fields().names()


def test_cancel_refinement(plugin, truth, tmp_path, bar):
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    scene = truth["scene"]
    plugin.set_scene(scene)
    task = plugin.refine(method="pointwise", eta_urad=50, degree=3)
    # the Cancel button of the progress message
    from qgis.PyQt.QtWidgets import QPushButton
    item = task.progress_item
    [b for b in item.findChildren(QPushButton) if b.text() == "Cancel"][0].click()
    wait_for(lambda: plugin.task is None)
    assert task.outcome == "cancelled"
    assert plugin.scene is scene and plugin.previous_scenes == []
    assert any("cancelled" in m for m in bar.get_messages(Qgis.Warning))
    assert critical(bar) == []
    # a task cancelled before it starts does nothing either
    from qgis.core import QgsApplication

    from pushbroom_qgis.tasks import RefineTask
    t2 = RefineTask(scene, dlg.gcp_set())
    t2.cancel()
    QgsApplication.taskManager().addTask(t2)
    wait_for(lambda: t2.outcome is not None)
    assert t2.outcome == "cancelled" and t2.refinement is None
