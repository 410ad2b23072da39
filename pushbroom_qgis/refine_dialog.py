"""Refine attitude dialog: method (pointwise / global / bundle adjustment), attitude bound
η (µrad), correction degree; methods this Python or this scene cannot run are shown
disabled with the reason (a missing module and its install hint, or a platform the
bundle adjustment cannot adjust); says how to install qpsolvers/OSQP when they are
missing.  Returns plain values."""

from __future__ import annotations

from qgis.PyQt.QtCore import Qt
from qgis.PyQt.QtWidgets import QDialogButtonBox

from . import core
from .fields import NumberField
from .ui import MessagesMixin, guarded_slot, load_form

FORM, BASE = load_form("refine_dialog")

METHOD_TEXT = {
    "pointwise": "Pointwise + bounded polynomial fit (IPOL Algorithm 3)",
    "global": "Global: minimise the ray–GCP energy (IPOL eq. 21)",
    "bundle": "Bundle adjustment of platform and attitude (Rodrigues & Machado 2019)",
}


def method_problems(scene) -> dict:
    """method -> why it cannot run here (None when it can)."""
    out = {}
    for m in core.methods():
        why = core.method_problem(m)
        if why:
            why = f"{m} {why}"
        elif m == "bundle" and scene is not None:
            p = core.bundle_platform_problem(scene)
            why = f"not for this scene: {p}" if p else None
        out[m] = why
    return out


class RefineDialog(MessagesMixin, BASE, FORM):
    def __init__(self, n_gcps=0, scene=None, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self.problems = method_problems(scene)
        model = self.methodCombo.model()
        for m, why in self.problems.items():
            self.methodCombo.addItem(METHOD_TEXT.get(m, m) + (" — unavailable" if why else ""), m)
            i = self.methodCombo.count() - 1
            if why:
                item = model.item(i)
                item.setFlags(item.flags() & ~(Qt.ItemIsEnabled | Qt.ItemIsSelectable))
                item.setToolTip(why)
        self.eta = NumberField(
            self.etaEdit, self.etaMsg, "η", 0, 100_000, lo_open=True, on_change=self._changed
        )
        self.degree = NumberField(
            self.degreeEdit, self.degreeMsg, "Degree", 0, 6, integer=True, on_change=self._changed
        )
        from . import persist

        # the last choices (QgsSettings pbsensor/refine_*), else the defaults
        self.eta.set_value(persist.setting("refine_eta_urad", 50.0, float))
        self.degree.set_value(persist.setting("refine_degree", 3, int))
        last = persist.setting("refine_method", "pointwise", str)
        i = self.methodCombo.findData(last)
        if i >= 0 and not self.problems.get(last):
            self.methodCombo.setCurrentIndex(i)
        self.methodCombo.currentIndexChanged.connect(self._changed)
        self.gcpCountLabel.setText(
            f"{n_gcps} enabled GCPs from the GCP table; the refined "
            "scene replaces the current one (Undo restores it)."
        )
        ok, msg = core.qp_status()
        self.depsLabel.setText(msg)
        if not ok:
            self.depsLabel.setStyleSheet("color: #a05a00;")
        self.buttonBox.button(QDialogButtonBox.Ok).setText("Run")
        self.buttonBox.accepted.connect(self.accept)
        self._add_vendor_rpc()
        self._changed()

    def _add_vendor_rpc(self):
        """The vendor-RPC refinement: Grodecki & Dial's bias correction of an RPC (a
        raster with RPC metadata or an RPC file) from the same GCPs, instead of the
        scene's attitude."""
        from qgis.gui import QgsFileWidget
        from qgis.PyQt.QtWidgets import QCheckBox, QComboBox, QGridLayout, QGroupBox, QLabel

        box = QGroupBox(self.tr("Vendor RPC (instead of the scene's attitude)"), self)
        box.setObjectName("vendorRpcGroup")
        grid = QGridLayout(box)
        self.rpcCheck = QCheckBox(self.tr("Refine a vendor RPC with these GCPs"), box)
        self.rpcFile = QgsFileWidget(box)
        self.rpcFile.setStorageMode(QgsFileWidget.GetFile)
        self.rpcFile.setFilter(
            self.tr(
                "RPC or raster (*_RPC.TXT *.TXT *.txt *.RPB *.rpb *.XML *.xml *.tif *.TIF);;"
                "All files (*)"
            )
        )
        self.rpcModel = QComboBox(box)
        self.rpcModel.addItem(self.tr("shift (2 parameters, ≥ 1 GCP)"), "shift")
        self.rpcModel.addItem(self.tr("affine (6 parameters, ≥ 3 GCPs)"), "affine")
        self.rpcOut = QgsFileWidget(box)
        self.rpcOut.setStorageMode(QgsFileWidget.SaveFile)
        self.rpcOut.setFilter(self.tr("RPC text (*_RPC.TXT *.TXT *.txt)"))
        grid.addWidget(self.rpcCheck, 0, 0, 1, 2)
        for k, (label, w) in enumerate(
            [
                (self.tr("Vendor RPC"), self.rpcFile),
                (self.tr("Correction"), self.rpcModel),
                (self.tr("Refined RPC file"), self.rpcOut),
            ],
            start=1,
        ):
            grid.addWidget(QLabel(label, box), k, 0)
            grid.addWidget(w, k, 1)
        self.mainLayout.insertWidget(self.mainLayout.indexOf(self.depsLabel), box)
        self.rpcCheck.toggled.connect(self._changed)
        self.rpcFile.fileChanged.connect(self._changed)
        self.rpcOut.fileChanged.connect(self._changed)

    def vendor_rpc(self) -> bool:
        return hasattr(self, "rpcCheck") and self.rpcCheck.isChecked()

    def _rpc_problems(self):
        out = []
        if not self.rpcFile.filePath().strip():
            out.append(self.tr("Choose the vendor RPC (a raster with RPC metadata or an RPC file)"))
        if not self.rpcOut.filePath().strip():
            out.append(self.tr("Choose the refined RPC file"))
        return out

    def available(self) -> list:
        """The methods that can run (enabled in the combo box)."""
        return [m for m, why in self.problems.items() if not why]

    def set_method(self, method) -> bool:
        """Choose ``method`` (False if it is unavailable)."""
        i = self.methodCombo.findData(method)
        if i < 0 or self.problems.get(method):
            return False
        self.methodCombo.setCurrentIndex(i)
        return True

    @guarded_slot
    def _changed(self, *_):
        if self.vendor_rpc():
            for w in (self.methodCombo, self.etaEdit, self.degreeEdit):
                w.setEnabled(False)
            problems = self._rpc_problems()
            self.methodMsg.setText("; ".join(problems))
            self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(not problems)
            return
        self.methodCombo.setEnabled(True)
        m = self.methodCombo.currentData()
        why = self.problems.get(m)
        ok, _msg = core.qp_status()
        bundle = m == "bundle"
        for w in (self.etaEdit, self.degreeEdit):
            w.setEnabled(not bundle)
        if why:
            text = why
        elif bundle:
            text = (
                "adjusts the platform and the attitude (Table 7 unknowns) with the a-priori "
                "sigmas of the scene file; η and the degree do not apply. Shows σ̂0², the "
                "χ² test and the image RMSE."
            )
        elif not ok and m == "global":
            text = "uses the built-in QP solver for its start"
        else:
            text = ""
        self.methodMsg.setText(text)
        errs = [] if bundle else [e for e in (self.eta.error(), self.degree.error()) if e]
        self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(
            not errs and m is not None and not why
        )

    def values(self) -> dict:
        """``dict(method, eta_urad, degree)``; for a vendor RPC
        ``dict(vendor_rpc, rpc_model, output)``."""
        if self.vendor_rpc():
            return {
                "vendor_rpc": self.rpcFile.filePath().strip(),
                "rpc_model": self.rpcModel.currentData(),
                "output": self.rpcOut.filePath().strip(),
            }
        return {
            "method": self.methodCombo.currentData(),
            "eta_urad": self.eta.value(),
            "degree": self.degree.value(),
        }

    @guarded_slot
    def accept(self):
        if self.vendor_rpc():
            problems = self._rpc_problems()
            if problems:
                self.show_error(problems[0])
                return
            super().accept()
            return
        m = self.methodCombo.currentData()
        if self.problems.get(m):
            self.show_error(self.problems[m])
            return
        errs = [] if m == "bundle" else [e for e in (self.eta.error(), self.degree.error()) if e]
        if errs:
            self.show_error(errs[0])
            return
        from . import persist

        v = self.values()
        persist.set_setting("refine_method", v["method"])
        if m != "bundle":
            persist.set_setting("refine_eta_urad", float(v["eta_urad"]))
            persist.set_setting("refine_degree", int(v["degree"]))
        super().accept()
