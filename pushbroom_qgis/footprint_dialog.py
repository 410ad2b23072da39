"""Footprint dialog: a constant height or a DEM layer, memory or GeoPackage output.

Returns plain values (:meth:`FootprintDialog.values`); the plugin computes the polygon
with ``pbsensor.footprint`` and adds the layer.
"""

from __future__ import annotations

from qgis.core import QgsMapLayerProxyModel
from qgis.gui import QgsFileWidget
from qgis.PyQt.QtWidgets import QDialogButtonBox

from .fields import NumberField
from .ui import MessagesMixin, load_form

FORM, BASE = load_form("footprint_dialog")


class FootprintDialog(MessagesMixin, BASE, FORM):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self.height = NumberField(self.heightEdit, self.heightMsg, "Height", -1000, 10_000,
                                  on_change=self._changed)
        self.height.set_value(0.0)
        self.demCombo.setFilters(QgsMapLayerProxyModel.RasterLayer)
        self.demCombo.setAllowEmptyLayer(True)
        self.gpkgFile.setStorageMode(QgsFileWidget.SaveFile)
        self.gpkgFile.setFilter("GeoPackage (*.gpkg)")
        for w in (self.heightRadio, self.demRadio, self.memoryRadio, self.gpkgRadio):
            w.toggled.connect(self._changed)
        self.gpkgFile.fileChanged.connect(self._changed)
        self.demCombo.layerChanged.connect(self._changed)
        self.buttonBox.accepted.connect(self.accept)
        self._changed()

    def set_scene_text(self, scene):
        self.sceneLabel.setText(f"Scene '{scene.name or 'unnamed'}': {scene.n_rows} rows × "
                                f"{scene.n_cols} columns.")
        if scene.guidance and not self.height.text():
            self.height.set_value(scene.guidance.get("h0", 0.0))

    def _problems(self):
        out = []
        if self.heightRadio.isChecked():
            err = self.height.error()
            if err:
                out.append(err)
        elif self.demCombo.currentLayer() is None:
            out.append("Choose a DEM layer")
        if self.gpkgRadio.isChecked() and not self.gpkgFile.filePath().strip():
            out.append("Choose the GeoPackage file")
        if not self.layerNameEdit.text().strip():
            out.append("Give the layer a name")
        return out

    def _changed(self, *_):
        self.heightEdit.setEnabled(self.heightRadio.isChecked())
        self.height.validate()
        self.demCombo.setEnabled(self.demRadio.isChecked())
        self.gpkgFile.setEnabled(self.gpkgRadio.isChecked())
        self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(not self._problems())

    def values(self) -> dict:
        """``dict(h, dem_layer_id, output_path, name, zoom, tol_px)``."""
        dem = self.demCombo.currentLayer() if self.demRadio.isChecked() else None
        path = self.gpkgFile.filePath().strip() if self.gpkgRadio.isChecked() else None
        if path and not path.lower().endswith(".gpkg"):
            path += ".gpkg"
        return {"h": None if dem is not None else self.height.value(),
                "dem_layer_id": dem.id() if dem is not None else None,
                "output_path": path or None,
                "name": self.layerNameEdit.text().strip(),
                "zoom": self.zoomCheck.isChecked(),
                "tol_px": 0.05}

    def accept(self):
        problems = self._problems()
        if problems:
            self.show_error(problems[0])
            return
        super().accept()
