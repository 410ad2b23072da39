"""Persistence: the scene and the GCP table are saved in the QGIS project and restored
when it is opened; a new project clears them; the last choices of the Refine dialog and
the GCP file CRS are QgsSettings; Undo removes the layers of the undone result."""

import numpy as np
from conftest import wait_for
from test_gcp_refine import gcp_dlg, write_csv


def test_scene_and_gcps_saved_in_the_project_and_restored(plugin, truth, tmp_path):
    from qgis.core import QgsProject

    from pbsensor.io.scene import scene_to_dict
    from pushbroom_qgis.gcp_dialog import COLUMNS

    plugin.set_scene(truth["scene"])
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    from qgis.PyQt.QtCore import Qt

    dlg.table.item(4, COLUMNS.index("enabled")).setCheckState(Qt.Unchecked)
    before = dlg.records()
    path = str(tmp_path / "p.qgz")
    project = QgsProject.instance()
    assert project.write(path)
    # a new project: nothing of the old one is kept
    project.clear()
    assert plugin.scene is None and not plugin.previous_scenes
    assert dlg.table.rowCount() == 0
    assert not plugin.actions["undo"].isEnabled()
    # opening the project restores both, exactly
    assert project.read(path)
    assert plugin.scene is not None
    assert scene_to_dict(plugin.scene) == scene_to_dict(truth["scene"])
    after = plugin.gcp_dialog().records()
    assert [r["id"] for r in after] == [r["id"] for r in before]
    for key in ("row", "col", "lon_deg", "lat_deg", "h"):
        np.testing.assert_array_equal([r[key] for r in after], [r[key] for r in before])
    assert [r["enabled"] for r in after] == [r["enabled"] for r in before]
    assert not after[4]["enabled"]


def test_project_without_pbsensor_entries_leaves_no_scene(plugin, tmp_path):
    from qgis.core import QgsProject

    import pbsensor

    plugin.set_scene(pbsensor.load_scene("demo"))
    project = QgsProject.instance()
    project.clear()
    path = str(tmp_path / "empty.qgz")
    assert project.write(path)
    plugin.set_scene(pbsensor.load_scene("demo"))
    assert project.read(path)
    assert plugin.scene is None


def test_refine_dialog_remembers_the_last_choices(plugin, truth, tmp_path):
    from pushbroom_qgis.refine_dialog import RefineDialog

    plugin.set_scene(truth["scene"])
    d1 = RefineDialog(14, scene=truth["scene"])
    assert d1.set_method("global")
    d1.etaEdit.setText("20")
    d1.degreeEdit.setText("2")
    d1.accept()
    d2 = RefineDialog(14, scene=truth["scene"])
    assert d2.values() == {"method": "global", "eta_urad": 20.0, "degree": 2}
    d2.set_method("pointwise")
    d2.etaEdit.setText("50")
    d2.degreeEdit.setText("3")
    d2.accept()
    assert RefineDialog(14, scene=truth["scene"]).values()["method"] == "pointwise"


def test_gcp_file_crs_is_remembered(plugin):
    from qgis.core import QgsCoordinateReferenceSystem

    from pushbroom_qgis.gcp_dialog import GcpDialog

    d = GcpDialog(plugin)
    d.crsWidget.setCrs(QgsCoordinateReferenceSystem("EPSG:32631"))
    assert d.file_crs().authid() == "EPSG:32631"
    assert GcpDialog(plugin).crsWidget.crs().authid() == "EPSG:32631"
    d.crsWidget.setCrs(QgsCoordinateReferenceSystem())
    assert d.file_crs() is None
    assert not GcpDialog(plugin).crsWidget.crs().isValid()


def test_undo_removes_the_result_layers(plugin, truth, tmp_path):
    from qgis.core import QgsProject

    plugin.set_scene(truth["scene"])
    dlg = gcp_dlg(plugin)
    assert dlg.load_file(write_csv(tmp_path / "g.csv", truth))
    task = plugin.refine(method="pointwise", eta_urad=50.0, degree=3)
    wait_for(lambda: not task.is_running(), 120)
    layer = dlg.add_layer()
    ids = [plugin.layers["gcps"], plugin.layers["residuals"]]
    assert layer is not None and all(QgsProject.instance().mapLayer(i) for i in ids)
    plugin.undo_refinement()
    assert all(QgsProject.instance().mapLayer(i) is None for i in ids)
    assert "gcps" not in plugin.layers and "residuals" not in plugin.layers


def test_footprint_tolerance_and_rpc_heights_are_remembered(plugin, truth):
    from pushbroom_qgis.footprint_dialog import FootprintDialog
    from pushbroom_qgis.rpc_dialog import RpcDialog

    f = FootprintDialog()
    f.tolEdit.setText("0.2")
    f.accept()
    assert FootprintDialog().tol.value() == 0.2
    r = RpcDialog()
    r.set_scene(truth["scene"])
    r.hMinEdit.setText("-50")
    r.hMaxEdit.setText("2500")
    r.txtRadio.setChecked(True)
    r.addLayerCheck.setChecked(False)
    r.txtFile.setFilePath("/tmp/x_RPC.TXT")
    r.accept()
    assert RpcDialog().values()["height_range"] == (-50.0, 2500.0)
