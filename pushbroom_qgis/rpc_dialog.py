"""Export RPC dialog: height range of the fit, target (a raster's GDAL metadata or an
``_RPC.TXT`` sidecar), add the raster to the project warped with its RPC.

Returns plain values (:meth:`RpcDialog.values`); the plugin fits with
``pbsensor.fit_rpc`` and writes with ``pbsensor.io.rpc_files``.
"""

from __future__ import annotations

import os

from qgis.gui import QgsFileWidget
from qgis.PyQt.QtWidgets import QDialogButtonBox

from .fields import NumberField
from .ui import CheckedAcceptMixin, MessagesMixin, guarded_slot, load_form

FORM, BASE = load_form("rpc_dialog")

RASTER_FILTER = "Rasters (*.tif *.tiff *.TIF *.jp2 *.img *.vrt *.ntf);;All files (*)"


def rpc_txt_for(raster: str) -> str:
    """The ``_RPC.TXT`` sidecar name GDAL looks for beside ``raster``."""
    stem, _ext = os.path.splitext(raster)
    return stem + "_RPC.TXT"


class RpcDialog(CheckedAcceptMixin, MessagesMixin, BASE, FORM):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self.hmin = NumberField(
            self.hMinEdit, self.hMinMsg, "Lowest height", -1000, 10_000, on_change=self._changed
        )
        self.hmax = NumberField(
            self.hMaxEdit, self.hMaxMsg, "Highest height", -1000, 10_000, on_change=self._changed
        )
        self.hmax.extra_check = self._check_order
        from . import persist

        self.hmin.set_value(persist.setting("rpc_height_min_m", -500.0, float))
        self.hmax.set_value(persist.setting("rpc_height_max_m", 9000.0, float))
        self.rasterFile.setStorageMode(QgsFileWidget.GetFile)
        self.rasterFile.setFilter(RASTER_FILTER)
        self.txtFile.setStorageMode(QgsFileWidget.SaveFile)
        self.txtFile.setFilter("RPC text (*_RPC.TXT *.TXT *.txt)")
        self.rasterFile.fileChanged.connect(self._raster_changed)
        self.txtFile.fileChanged.connect(self._changed)
        self.rasterRadio.toggled.connect(self._changed)
        self.txtRadio.toggled.connect(self._changed)
        self.addLayerCheck.toggled.connect(self._changed)
        self.buttonBox.accepted.connect(self.accept)
        from qgis.PyQt.QtWidgets import QLabel

        self.okReason = QLabel("", self)  # why OK is disabled, next to it
        self.okReason.setObjectName("okReason")
        self.okReason.setWordWrap(True)
        self.okReason.setStyleSheet("color: #a05a00;")
        self.mainLayout.insertWidget(self.mainLayout.indexOf(self.buttonBox), self.okReason)
        self._changed()

    def set_scene(self, scene):
        self.sceneLabel.setText(
            f"Fit a terrain-independent RPC00B to scene "
            f"'{scene.name or 'unnamed'}' "
            f"({scene.n_rows} × {scene.n_cols} px). "
            "Choose the raster of this scene to write into it, or an "
            "_RPC.TXT file (named after the raster so GDAL finds it)."
        )

    def _check_order(self, hmax):
        if self.hmin.error() is None and self.hmin.text() and hmax <= self.hmin.value():
            return "Highest height: must be above the lowest height"
        return None

    @guarded_slot
    def _raster_changed(self, path):
        if path and not self.txtFile.filePath():
            self.txtFile.setFilePath(rpc_txt_for(path))
        self._changed()

    def _problems(self):
        out = [e for e in (self.hmin.error(), self.hmax.error()) if e]
        raster = self.rasterFile.filePath().strip()
        if self.rasterRadio.isChecked():
            if not raster:
                out.append("Choose the raster to write the RPC into")
            elif not os.path.isfile(raster):
                out.append(f"{raster}: no such raster")
        else:
            if not self.txtFile.filePath().strip():
                out.append("Choose the _RPC.TXT file")
            if self.addLayerCheck.isChecked() and not raster:
                out.append("Choose the raster (to add it to the project)")
        return out

    @guarded_slot
    def _changed(self, *_):
        self.hmin.validate()
        self.hmax.validate()
        self.txtFile.setEnabled(self.txtRadio.isChecked())
        problems = self._problems()
        ok = self.buttonBox.button(QDialogButtonBox.Ok)
        ok.setEnabled(not problems)
        reason = "; ".join(problems) + "." if problems else ""
        ok.setToolTip(reason)
        if hasattr(self, "okReason"):
            self.okReason.setText(reason)
            self.okReason.setVisible(bool(problems))

    def remember(self):
        """The height range for next time (QgsSettings pbsensor/rpc_height_*_m)."""
        from . import persist

        persist.set_setting("rpc_height_min_m", float(self.hmin.value()))
        persist.set_setting("rpc_height_max_m", float(self.hmax.value()))

    def values(self) -> dict:
        """``dict(height_range, raster, rpc_txt, add_layer)``."""
        raster = self.rasterFile.filePath().strip() or None
        return {
            "height_range": (self.hmin.value(), self.hmax.value()),
            "raster": raster,
            "rpc_txt": self.txtFile.filePath().strip() if self.txtRadio.isChecked() else None,
            "add_layer": self.addLayerCheck.isChecked(),
        }
