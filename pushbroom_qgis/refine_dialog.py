"""Refine attitude dialog: method, attitude bound η (µrad), correction degree; says how
to install qpsolvers/OSQP when they are missing.  Returns plain values."""

from __future__ import annotations

from qgis.PyQt.QtWidgets import QDialogButtonBox

from . import core
from .fields import NumberField
from .ui import MessagesMixin, load_form

FORM, BASE = load_form("refine_dialog")

METHOD_TEXT = {"pointwise": "Pointwise + bounded polynomial fit (IPOL Algorithm 3)",
               "global": "Global: minimise the ray–GCP energy (IPOL eq. 21)",
               "bundle": "Bundle adjustment"}


class RefineDialog(MessagesMixin, BASE, FORM):
    def __init__(self, n_gcps=0, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        for m in core.methods():
            self.methodCombo.addItem(METHOD_TEXT.get(m, m), m)
        self.eta = NumberField(self.etaEdit, self.etaMsg, "η", 0, 100_000, lo_open=True,
                               on_change=self._changed)
        self.degree = NumberField(self.degreeEdit, self.degreeMsg, "Degree", 0, 6, integer=True,
                                  on_change=self._changed)
        self.eta.set_value(50.0)
        self.degree.set_value(3)
        self.methodCombo.currentIndexChanged.connect(self._changed)
        self.gcpCountLabel.setText(f"{n_gcps} enabled GCPs from the GCP table; the refined "
                                   "scene replaces the current one (Undo restores it).")
        ok, msg = core.qp_status()
        self.depsLabel.setText(msg)
        if not ok:
            self.depsLabel.setStyleSheet("color: #a05a00;")
        self.buttonBox.button(QDialogButtonBox.Ok).setText("Run")
        self.buttonBox.accepted.connect(self.accept)
        self._changed()

    def _changed(self, *_):
        m = self.methodCombo.currentData()
        ok, _msg = core.qp_status()
        self.methodMsg.setText("" if ok or m == "pointwise" else
                               "uses the scipy fallback QP for its start")
        errs = [e for e in (self.eta.error(), self.degree.error()) if e]
        self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(not errs and m is not None)

    def values(self) -> dict:
        """``dict(method, eta_urad, degree)``."""
        return {"method": self.methodCombo.currentData(), "eta_urad": self.eta.value(),
                "degree": self.degree.value()}

    def accept(self):
        errs = [e for e in (self.eta.error(), self.degree.error()) if e]
        if errs:
            self.show_error(errs[0])
            return
        super().accept()
