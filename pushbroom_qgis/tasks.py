"""Background refinement in a QgsTask with progress and cancel: ``pbsensor.refine_attitude``
(pointwise/global: the progress callback returns False once the user cancels, and pbsensor
stops at its next report) or ``pbsensor.refine.bundle.bundle_adjust`` (no progress callback: a
cancel during the adjustment discards its result)."""

from __future__ import annotations

import traceback

import numpy as np
from qgis.core import Qgis, QgsMessageLog, QgsTask
from qgis.PyQt.QtCore import pyqtSignal

from ._vendor.pbsensor import refine_attitude
from ._vendor.pbsensor.errors import Cancelled, PbsensorError
from ._vendor.pbsensor.refine.bundle import bundle_adjust
from ._vendor.pbsensor.refine.bundle import bundle_input as core_bundle_input


class RefineTask(QgsTask):
    """Refine ``scene`` from ``gcps``; ``done(task)`` is emitted in the main thread.

    After completion ``outcome`` is ``"ok"`` (``refinement`` set), ``"cancelled"`` or
    ``"error"`` (``error_message`` set: one line for bad input, else the exception).
    With ``method="bundle"`` the result is a :class:`BundleOutcome` (``refinement``
    holds it too: ``.scene``, ``.result``, ``.before_scene``).
    """

    done = pyqtSignal(object)

    def __init__(
        self, scene, gcps, *, method="pointwise", eta_urad=50.0, degree=3, refine_yaw=False
    ):
        super().__init__("Pushbroom Sensor: refine attitude", QgsTask.CanCancel)
        self.scene, self.gcps = scene, gcps
        self.options = dict(
            method=method, eta_urad=float(eta_urad), degree=int(degree), refine_yaw=bool(refine_yaw)
        )
        self.refinement = None
        self.progress_seen = []  # fractions reported by pbsensor (worker thread)
        self.outcome = None
        self.error_message = None
        self._finished_once = False
        # a task cancelled before it starts never runs finished(): report it too
        self.taskTerminated.connect(self._terminated)

    def _progress(self, fraction):
        self.progress_seen.append(float(fraction))
        self.setProgress(100.0 * float(fraction))
        return not self.isCanceled()

    def run(self):  # worker thread
        if self.isCanceled():
            self.outcome = "cancelled"
            return False
        kwargs = dict(self.options)
        if not kwargs.pop("refine_yaw"):
            pass
        else:
            kwargs["refine_yaw"] = True
        try:
            if kwargs["method"] == "bundle":
                self.refinement = run_bundle(self.scene, self.gcps, progress=self._progress)
            else:
                self.refinement = refine_attitude(
                    self.scene, self.gcps, progress=self._progress, **kwargs
                )
        except PbsensorError as exc:
            if self.isCanceled() or isinstance(exc, Cancelled):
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


class BundleOutcome:
    """A bundle adjustment of a scene: ``scene`` (adjusted), ``result``
    (``pbsensor.refine.bundle.BundleResult``), ``before_scene`` (the scene adjusted: a
    state-vector platform is replaced by its Modified UCL Kepler platform first),
    ``note`` and the per-GCP image residuals before/after (px)."""

    method = "bundle"

    def __init__(
        self, scene, result, before_scene, note, ids, res_before_px, res_after_px, enabled_ids
    ):
        self.scene, self.result, self.before_scene, self.note = scene, result, before_scene, note
        self.ids = list(ids)
        self.res_before_px, self.res_after_px = res_before_px, res_after_px
        self.enabled_ids = set(enabled_ids)


def bundle_input(scene):
    """``(model, note)``: the model the bundle adjustment starts from (the same as
    ``pbsensor bundle``)."""
    return core_bundle_input(scene.model)


def run_bundle(scene, gcps, progress=None):
    """``pbsensor.refine.bundle.bundle_adjust`` on the enabled GCPs (what the CLI does)."""

    def tick(f):
        if progress is not None and progress(f) is False:
            raise Cancelled("bundle adjustment cancelled")

    tick(0.0)
    model, note = bundle_input(scene)
    m = np.asarray(gcps.enabled, bool)
    row, col, lon, lat, h = (
        np.asarray(a, float)[m] for a in (gcps.row, gcps.col, gcps.lon_deg, gcps.lat_deg, gcps.h)
    )
    ids = np.asarray(gcps.id).astype(str)
    res = bundle_adjust(
        model,
        row,
        col,
        lon,
        lat,
        h,
        ids=ids[m],
        path=gcps.path,
        progress=None if progress is None else (lambda f: progress(0.05 + 0.85 * f)),
    )
    tick(0.9)
    # image residuals (px) of every GCP before (start model) and after (adjusted model)
    all_ = [np.asarray(a, float) for a in (gcps.lon_deg, gcps.lat_deg, gcps.h)]

    def residual(mod):
        pr, pc = mod.project(*all_)
        return np.hypot(np.asarray(pr) - gcps.row, np.asarray(pc) - gcps.col)

    before = residual(model)
    after = residual(res.model)
    new_scene = scene.with_model(res.model)
    tick(1.0)
    return BundleOutcome(new_scene, res, scene.with_model(model), note, ids, before, after, ids[m])


class FunctionTask(QgsTask):
    """``fn(*args, **kwargs)`` in a worker thread (numpy work only: every QGIS layer it
    needs is read before, in the main thread); ``done(task)`` in the main thread with
    ``outcome`` "ok" (``result``), "error" (``error_message``: pbsensor's one line) or
    "cancelled".  pbsensor's footprint and RPC fit have no progress callback: the
    progress goes 0 → 100 and Cancel discards the result when it arrives."""

    done = pyqtSignal(object)

    def __init__(self, description, fn, *args, **kwargs):
        super().__init__(description, QgsTask.CanCancel)
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self.result = None
        self.outcome = None
        self.error_message = None
        self._finished_once = False
        self.taskTerminated.connect(self._terminated)

    def run(self):  # worker thread
        if self.isCanceled():
            self.outcome = "cancelled"
            return False
        self.setProgress(1.0)
        try:
            result = self.fn(*self.args, **self.kwargs)
        except PbsensorError as exc:
            self.outcome, self.error_message = "error", str(exc)
            return False
        except Exception as exc:  # noqa: BLE001 - reported in the main thread
            self.outcome, self.error_message = "error", f"{type(exc).__name__}: {exc}"
            QgsMessageLog.logMessage(traceback.format_exc(), "Pushbroom Sensor", Qgis.Critical)
            return False
        if self.isCanceled():
            self.outcome = "cancelled"
            return False
        self.result, self.outcome = result, "ok"
        self.setProgress(100.0)
        return True

    def _terminated(self):
        if not self._finished_once:
            if self.outcome is None:
                self.outcome = "cancelled"
            self._finished_once = True
            self.done.emit(self)

    def finished(self, result):  # main thread
        if self._finished_once:
            return
        if self.outcome is None:
            self.outcome = "cancelled" if self.isCanceled() else ("ok" if result else "error")
        self._finished_once = True
        self.done.emit(self)

    def is_running(self) -> bool:
        return not self._finished_once
