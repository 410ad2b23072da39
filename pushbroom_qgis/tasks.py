"""Background refinement: ``pbsensor.refine_attitude`` in a QgsTask with progress and
cancel (the progress callback returns False once the user cancels)."""

from __future__ import annotations

import traceback

from qgis.core import Qgis, QgsMessageLog, QgsTask
from qgis.PyQt.QtCore import pyqtSignal

from . import core


class RefineTask(QgsTask):
    """Refine ``scene`` from ``gcps``; ``done(task)`` is emitted in the main thread.

    After completion ``outcome`` is ``"ok"`` (``refinement`` set), ``"cancelled"`` or
    ``"error"`` (``error_message`` set: one line for bad input, else the exception).
    """

    done = pyqtSignal(object)

    def __init__(self, scene, gcps, *, method="pointwise", eta_urad=50.0, degree=3,
                 refine_yaw=False):
        super().__init__("Pushbroom Sensor: refine attitude", QgsTask.CanCancel)
        self.scene, self.gcps = scene, gcps
        self.options = dict(method=method, eta_urad=float(eta_urad), degree=int(degree),
                            refine_yaw=bool(refine_yaw))
        self.refinement = None
        self.outcome = None
        self.error_message = None
        self._finished_once = False
        # a task cancelled before it starts never runs finished(): report it too
        self.taskTerminated.connect(self._terminated)

    def _progress(self, fraction):
        self.setProgress(100.0 * float(fraction))
        return not self.isCanceled()

    def run(self):  # worker thread
        from pbsensor.errors import PbsensorError
        if self.isCanceled():
            self.outcome = "cancelled"
            return False
        refine = core.api("refine_attitude")
        kwargs = dict(self.options)
        if not kwargs.pop("refine_yaw"):
            pass
        else:
            kwargs["refine_yaw"] = True
        try:
            self.refinement = refine(self.scene, self.gcps, progress=self._progress, **kwargs)
        except PbsensorError as exc:
            if self.isCanceled() or type(exc).__name__ == "Cancelled":
                self.outcome = "cancelled"
            else:
                self.outcome = "error"
                self.error_message = str(exc)
            return False
        except Exception as exc:  # noqa: BLE001 - reported in the main thread
            self.outcome = "error"
            self.error_message = f"{type(exc).__name__}: {exc}"
            QgsMessageLog.logMessage(traceback.format_exc(), "Pushbroom Sensor", Qgis.Critical)
            return False
        if self.isCanceled():
            self.outcome = "cancelled"
            self.refinement = None
            return False
        self.outcome = "ok"
        return True

    def _terminated(self):
        if not self._finished_once and self.outcome in (None, "cancelled"):
            self.outcome = "cancelled"
            self.refinement = None
            self._finished_once = True
            self.done.emit(self)

    def finished(self, result):  # main thread
        if self._finished_once:
            return
        if self.outcome is None:
            self.outcome = "cancelled" if self.isCanceled() else ("ok" if result else "error")
            if self.outcome == "error" and not self.error_message:
                self.error_message = "the refinement failed"
        self._finished_once = True
        self.done.emit(self)

    def is_running(self) -> bool:
        return not self._finished_once
