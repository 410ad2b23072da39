"""Footprint dialog: a constant height (default: the scene's reference height, its
guidance h0) or a DEM layer, the border tolerance (px), memory or GeoPackage output.

Returns plain values (:meth:`FootprintDialog.values`); the plugin computes the polygon
with ``pbsensor.footprint`` and adds the layer.
"""

from __future__ import annotations

from qgis.core import QgsMapLayerProxyModel
from qgis.gui import QgsFileWidget
from qgis.PyQt.QtWidgets import QDialogButtonBox

from .fields import NumberField
from .ui import CheckedAcceptMixin, MessagesMixin, guarded_slot, load_form

FORM, BASE = load_form("footprint_dialog")


class FootprintDialog(CheckedAcceptMixin, MessagesMixin, BASE, FORM):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self._scene_h0 = None
        self._dem_problem = None
        self._ready = False
        self.height = NumberField(
            self.heightEdit, self.heightMsg, "Height", -1000, 10_000, on_change=self._changed
        )
        self.tol = NumberField(
            self.tolEdit, self.tolMsg, "Tolerance", 0.001, 10.0, on_change=self._changed
        )
        from . import persist

        self.height.set_value(0.0)
        self.tol.set_value(persist.setting("footprint_tol_px", 0.05, float))
        self.demCombo.setFilters(QgsMapLayerProxyModel.RasterLayer)
        self.demCombo.setAllowEmptyLayer(True)
        self.gpkgFile.setStorageMode(QgsFileWidget.SaveFile)
        self.gpkgFile.setFilter("GeoPackage (*.gpkg)")
        for w in (self.heightRadio, self.demRadio, self.memoryRadio, self.gpkgRadio):
            w.toggled.connect(self._changed)
        self.gpkgFile.fileChanged.connect(self._changed)
        self.demCombo.layerChanged.connect(self._changed)
        self.buttonBox.accepted.connect(self.accept)
        self.demMsg.setVisible(False)
        self._ready = True
        self._changed()

    def set_scene_text(self, scene):
        """Show the scene; the height field follows the scene's reference height (its
        guidance h0, else 0) unless the user typed another height."""
        self.sceneLabel.setText(
            f"Scene '{scene.name or 'unnamed'}': {scene.n_rows} rows × {scene.n_cols} columns."
        )
        h0 = float((scene.guidance or {}).get("h0", 0.0))
        untouched = (
            not self.height.text()
            or self._scene_h0 is None
            or (self.height.error() is None and self.height.value() == self._scene_h0)
        )
        if untouched:
            self.height.set_value(h0)
        self._scene_h0 = h0

    def set_dem_problem(self, problem):
        """Disable the DEM option with the reason (a missing module and its install hint),
        or enable it (``problem`` None)."""
        self._dem_problem = problem
        if problem:
            self.demRadio.setEnabled(False)
            self.demCombo.setEnabled(False)
            self.heightRadio.setChecked(True)
            self.demMsg.setText(f"A DEM footprint {problem}")
            self.demMsg.setStyleSheet("color: #a05a00;")
        else:
            self.demRadio.setEnabled(True)
            self.demMsg.setText("")
        self.demMsg.setVisible(bool(problem))
        self._changed()

    def _problems(self):
        out = []
        err = self.tol.error()
        if err:
            out.append(err)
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

    @guarded_slot
    def _changed(self, *_):
        if not self._ready:
            return
        self.heightEdit.setEnabled(self.heightRadio.isChecked())
        self.height.validate()
        self.demCombo.setEnabled(self.demRadio.isChecked() and not self._dem_problem)
        self.gpkgFile.setEnabled(self.gpkgRadio.isChecked())
        self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(not self._problems())

    def remember(self):
        """The border tolerance for next time (QgsSettings pbsensor/footprint_tol_px); the
        height follows each scene."""
        from . import persist

        persist.set_setting("footprint_tol_px", float(self.tol.value()))

    def values(self) -> dict:
        """``dict(h, dem_layer_id, output_path, name, zoom, tol_px)``."""
        dem = self.demCombo.currentLayer() if self.demRadio.isChecked() else None
        path = self.gpkgFile.filePath().strip() if self.gpkgRadio.isChecked() else None
        if path and not path.lower().endswith(".gpkg"):
            path += ".gpkg"
        return {
            "h": None if dem is not None else self.height.value(),
            "dem_layer_id": dem.id() if dem is not None else None,
            "output_path": path or None,
            "name": self.layerNameEdit.text().strip(),
            "zoom": self.zoomCheck.isChecked(),
            "tol_px": self.tol.value(),
        }
