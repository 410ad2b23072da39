"""The Pushbroom Sensor plugin: menu, toolbar, state (current scene, GCP table) and the
glue between the dialogs, QGIS layers and pbsensor.

Every user action runs through :func:`guarded`: an error caused by bad input
(``pbsensor.PbsensorError``) or an unexpected failure becomes one message-bar line
(details in the log panel), never a Python traceback dialog.

Dependencies: at load the plugin checks the modules pbsensor's actions need
(:data:`core.ACTION_MODULES`: shapely for footprints, with or without a DEM (the DEM
layer is read through its QGIS data provider, no rasterio), scipy for the global
refinement and the bundle adjustment), says once what is missing with an
install hint for this platform, and checks again before each action.  pbsensor (the
copy vendored in the plugin, so always the version the plugin was built with) and numpy
are imported when an action runs, not when QGIS starts.  The maths lives in pbsensor
(e.g. ``pbsensor.gis.residuals`` for the residual vectors), the DEM layer reading in
:mod:`.dem_layer`; this module is UI glue.

Undo: every change of the current scene (a refinement, a bundle adjustment, an edit in
Scene…) pushes the previous scene on an undo stack; accepting Scene… unchanged keeps the
scene and the stack.
"""

from __future__ import annotations

import os
import traceback

from qgis.core import Qgis, QgsApplication, QgsMessageLog, QgsProject
from qgis.PyQt.QtGui import QIcon
from qgis.PyQt.QtWidgets import QAction, QPushButton

from . import core
from .ui import guard, icon_path, install_translator, tr, tr_noop

MENU = "&Pushbroom Sensor"
TITLE = "Pushbroom Sensor"
LOG_TAG = "Pushbroom Sensor"


def log(message, level=Qgis.Info):
    QgsMessageLog.logMessage(str(message), LOG_TAG, level)


#: plugin actions: any exception becomes a message-bar error in QGIS's main window (no
#: traceback dialog); the same guard as the dialogs' (``ui.guard``)
guarded = guard("error")


def forget_plugin_modules(package=__package__):
    """Remove every module of the plugin (its vendored core included) from
    ``sys.modules``.  QGIS's reloader removes only the modules its import hook saw being
    imported; a module loaded another way (importlib) would survive an upgrade and mix
    old and new classes.  So the next load of the plugin imports all of its new code."""
    import sys

    for name in [n for n in sys.modules if n == package or n.startswith(package + ".")]:
        del sys.modules[name]


class PushbroomPlugin:
    """QGIS plugin object (created by :func:`pushbroom_qgis.classFactory`)."""

    ACTIONS = (
        # key, text, theme icon, tooltip
        (
            "scene",
            tr_noop("Scene…"),
            "icon.png",
            tr_noop("Define the scene: sensor preset, orbit, attitude"),
        ),
        (
            "footprint",
            tr_noop("Footprint"),
            "/mActionAddPolygon.svg",
            tr_noop("Add the footprint of the current scene as a polygon layer"),
        ),
        (
            "gcps",
            tr_noop("GCP table…"),
            "/mActionOpenTable.svg",
            tr_noop("Ground control points: load, edit, residuals, export"),
        ),
        (
            "refine",
            tr_noop("Refine attitude"),
            "/mActionReload.svg",
            tr_noop("Refine the attitude of the current scene from the enabled GCPs"),
        ),
        (
            "undo",
            tr_noop("Undo scene change"),
            "/mActionUndo.svg",
            tr_noop("Restore the scene as it was before the last refinement or Scene… edit"),
        ),
        (
            "rpc",
            tr_noop("Export RPC…"),
            "/mActionFileSave.svg",
            tr_noop(
                "Fit an RPC to the current scene and write it into a raster or an _RPC.TXT file"
            ),
        ),
        (
            "ortho",
            tr_noop("Orthorectify…"),
            "/mActionAddRasterLayer.svg",
            tr_noop("Orthorectify the raw image of the current scene (Processing dialog)"),
        ),
        ("help", tr_noop("Help"), "/mActionHelpContents.svg", tr_noop("The plugin's help page")),
    )

    def __init__(self, iface):
        self.iface = iface
        self.scene = None  # current pbsensor.Scene
        self.previous_scenes = []  # undo stack of scenes replaced by a refinement
        self.refinement = None  # last pbsensor Refinement
        self.actions = {}
        self.toolbar = None
        self.dialogs = {}
        self.ortho_dialog = None  # Processing's orthorectify dialog (deletes itself)
        self.task = None
        self.layers = {}  # kind -> layer id of the last layer added
        self.last_summary = None
        self.result_item = None  # the message bar item with the Undo button
        self.before_refinement = None  # scene the current refinement started from
        self.dependency_message = None
        self.provider = None  # the Processing provider (initProcessing)
        self._restoring = False  # True while the state is read back from a project
        self.background_tasks = set()  # footprint / RPC fit tasks running
        self.translator = None  # the QTranslator of i18n/pushbroom_qgis_<locale>.qm

    # -- QGIS plugin interface --------------------------------------------------------
    def initProcessing(self):  # noqa: N802
        """Register the Processing provider ``pbsensor`` (QGIS calls this also without a
        GUI, e.g. in ``qgis_process``)."""
        if self.provider is not None:
            return
        from .processing_provider import PbsensorProvider

        self.provider = PbsensorProvider()
        QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        if self.translator is None:
            self.translator = install_translator()
        self.initProcessing()
        self.toolbar = self.iface.addToolBar(tr(TITLE))
        self.toolbar.setObjectName("PushbroomSensorToolbar")
        slots = {
            "scene": self.open_scene_dialog,
            "footprint": self.open_footprint_dialog,
            "gcps": self.open_gcp_dialog,
            "refine": self.open_refine_dialog,
            "undo": self.undo_refinement,
            "rpc": self.open_rpc_dialog,
            "ortho": self.open_ortho_dialog,
            "help": self.open_help,
        }
        parent = self.iface.mainWindow()
        for key, text, icon, tip in self.ACTIONS:
            ic = (
                QgsApplication.getThemeIcon(icon)
                if icon.startswith("/")
                else QIcon(icon_path(icon))
            )
            action = QAction(ic, tr(text), parent)
            action.setObjectName(f"pushbroom_{key}")
            action.setToolTip(tr(tip))
            action.setStatusTip(tr(tip))
            action.triggered.connect(slots[key])
            self.iface.addPluginToRasterMenu(MENU, action)
            if key not in ("undo", "help"):
                self.toolbar.addAction(action)
            self.actions[key] = action
        self.update_actions()
        self.check_dependencies()
        project = QgsProject.instance()
        project.readProject.connect(self._project_read)
        project.cleared.connect(self._project_cleared)
        self._project_signals = True

    def check_dependencies(self):
        """Say once (message bar + log) which actions miss a module, with the hint."""
        problems = core.unusable_modules(
            sorted({m for mods in core.ACTION_MODULES.values() for m in mods})
        )
        if not problems:
            self.dependency_message = None
            return None
        uses = {"shapely": "Footprint", "scipy": "global refinement and bundle adjustment"}
        what = "; ".join(f"{m} {p}: {uses.get(m, m)} unavailable" for m, p in problems.items())
        text = f"{what}. " + core.install_hint(list(problems))
        self.dependency_message = text
        self.warning(text)
        return text

    def unload(self):
        for t in list(getattr(self, "background_tasks", ())):
            try:
                t.cancel()
            except RuntimeError:
                pass
        if getattr(self, "_project_signals", False):
            project = QgsProject.instance()
            for sig, slot in (
                (project.readProject, self._project_read),
                (project.cleared, self._project_cleared),
            ):
                try:
                    sig.disconnect(slot)
                except (TypeError, RuntimeError):
                    pass
            self._project_signals = False
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
        if self.task is not None:
            try:
                self.task.cancel()
            except RuntimeError:
                pass
        for dlg in self.dialogs.values():
            dlg.close()
            dlg.deleteLater()
        self.dialogs.clear()
        self.close_ortho_dialog()
        for action in self.actions.values():
            self.iface.removePluginRasterMenu(MENU, action)
            self.iface.removeToolBarIcon(action)
            action.deleteLater()
        self.actions.clear()
        if self.toolbar is not None:
            self.toolbar.deleteLater()
            self.toolbar = None
        if self.translator is not None:
            from qgis.PyQt.QtCore import QCoreApplication

            QCoreApplication.removeTranslator(self.translator)
            self.translator = None
        forget_plugin_modules()

    # -- project persistence ----------------------------------------------------------
    def _project_cleared(self):
        """A new (or closed) project: no scene, no undo stack, an empty GCP table."""
        self._restoring = True
        try:
            self._drop_result_message()
            self.previous_scenes.clear()
            self.refinement = None
            self.before_refinement = None
            self.scene = None
            self.layers.clear()
            if "gcps" in self.dialogs:
                self.dialogs["gcps"].set_records([])
            self.update_actions()
        finally:
            self._restoring = False

    @guarded
    def _project_read(self, *_):
        """A project was opened: restore the scene and the GCP table it holds."""
        from . import persist

        self._restoring = True
        try:
            scene = persist.load_scene()
            self.previous_scenes.clear()
            self.refinement = None
            self.before_refinement = None
            self.set_scene(scene)
            records = persist.load_gcps()
            if records:
                self.gcp_dialog().set_records(records)
        finally:
            self._restoring = False
        if scene is not None:
            self.info(
                f"Scene '{scene.name or 'unnamed'}' and {len(records)} GCPs restored "
                "from the project.",
                Qgis.Info,
                5,
            )

    # -- messages -----------------------------------------------------------------
    def error(self, text):
        log(text, Qgis.Critical)
        self.iface.messageBar().pushMessage(TITLE, str(text), level=Qgis.Critical, duration=0)

    def warning(self, text):
        log(text, Qgis.Warning)
        self.iface.messageBar().pushMessage(TITLE, str(text), level=Qgis.Warning, duration=0)

    def info(self, text, level=Qgis.Success, duration=10):
        log(text, Qgis.Info)
        self.iface.messageBar().pushMessage(TITLE, str(text), level=level, duration=duration)

    # -- state ----------------------------------------------------------------------
    def update_actions(self):
        """Enable every action (Undo: while there is a scene change to undo); a missing
        Python module does not disable an action: its tooltip says what to install."""
        tips = {k: tr(t) for k, _x, _i, t in self.ACTIONS}
        problems = self.module_problems()
        for key, action in self.actions.items():
            action.setEnabled(key != "undo" or bool(self.previous_scenes))
            reason = problems.get(key)
            action.setToolTip(tips[key] if reason is None else f"{tips[key]} — {reason}")

    def module_problems(self) -> dict:
        """action key -> what it needs that this Python lacks (with the hint)."""
        out = {}
        fp = core.action_problem("footprint")
        if fp:
            out["footprint"] = f"Footprint {fp}"
        return out

    def set_scene(self, scene, *, keep_previous=False):
        """Make ``scene`` current (``keep_previous``: push the old one on the undo stack)."""
        if keep_previous and self.scene is not None:
            self.previous_scenes.append(self.scene)
        if scene is not self.scene:
            self._drop_result_message()
        self.scene = scene
        self.update_actions()
        if not self._restoring:
            from . import persist

            persist.save_scene(scene)
        if "gcps" in self.dialogs:  # the live dX, dY, residual follow the current model
            self.dialogs["gcps"].update_live()

    def require_scene(self):
        if self.scene is None:
            self.warning(
                tr("No scene yet: open Raster ▸ Pushbroom Sensor ▸ Scene… and define one first.")
            )
            return False
        return True

    def _show(self, key, factory):
        dlg = self.dialogs.get(key)
        if dlg is None:
            dlg = factory()
            self.dialogs[key] = dlg
        dlg.show()
        dlg.raise_()
        dlg.activateWindow()
        return dlg

    # -- Scene… ---------------------------------------------------------------------
    @guarded
    def open_scene_dialog(self, *_):
        from .scene_dialog import SceneDialog

        old = self.dialogs.pop("scene", None)
        if old is not None:
            old.close()
            old.deleteLater()
        dlg = SceneDialog(self.scene, parent=self.iface.mainWindow())
        dlg.accepted.connect(lambda: self._scene_accepted(dlg))
        return self._show("scene", lambda: dlg)

    @guarded
    def _scene_accepted(self, dlg):
        scene = dlg.scene()
        if scene is None:
            return
        if scene is self.scene:
            self.info(tr("Scene unchanged."), Qgis.Info, 5)
            return
        self.set_scene(scene, keep_previous=True)
        self.before_refinement = None
        undo = " (Undo scene change restores the previous one)" if self.previous_scenes else ""
        self.info(
            f"Scene '{scene.name or 'unnamed'}': {scene.n_rows} × {scene.n_cols} px, "
            f"{scene.duration_s:g} s{undo}."
        )

    # -- Footprint -------------------------------------------------------------------
    @guarded
    def open_footprint_dialog(self, *_):
        if not self.require_scene():
            return None
        problem = core.action_problem("footprint")
        if problem:
            self.error(f"Footprint {problem}")
            return None
        from .footprint_dialog import FootprintDialog

        def make():
            dlg = FootprintDialog(parent=self.iface.mainWindow())
            dlg.accepted.connect(lambda: self._footprint_accepted(dlg))
            return dlg

        dlg = self._show("footprint", make)
        dlg.set_dem_problem(core.action_problem("footprint_dem"))
        dlg.set_scene_text(self.scene)
        return dlg

    @guarded
    def _footprint_accepted(self, dlg):
        return self.add_footprint(**dlg.values(), background=True)

    @guarded
    def add_footprint(
        self,
        *,
        h=None,
        dem_layer_id=None,
        output_path=None,
        name="Footprint",
        zoom=True,
        tol_px=0.05,
        background=False,
    ):
        """Add the current scene's footprint as a polygon layer; returns the layer (with
        ``background``: the QgsTask computing it, which adds the layer when done)."""
        if not self.require_scene():
            return None
        from .layers import footprint_layer, zoom_to_layer

        problem = core.action_problem("footprint_dem" if dem_layer_id else "footprint")
        if problem:
            self.error(("A DEM footprint " if dem_layer_id else "Footprint ") + problem)
            return None
        from . import ops

        dem = sampler = None
        if dem_layer_id:
            from .dem_layer import dem_layer_sampler

            layer = QgsProject.instance().mapLayer(dem_layer_id)
            if layer is None:
                self.error(tr("The DEM layer is no longer in the project."))
                return None
            sampler = dem_layer_sampler(layer, self.scene)  # main thread: QGIS provider
            dem = sampler.__name__
        scene = self.scene

        def finish(geom):
            layer = footprint_layer(geom, scene, name=name, h=h, dem=dem, output_path=output_path)
            QgsProject.instance().addMapLayer(layer)
            self.layers["footprint"] = layer.id()
            if zoom:
                zoom_to_layer(self.iface.mapCanvas(), layer)
            from .layers import earth_note

            note = earth_note(scene)
            self.info(f"Footprint layer '{layer.name()}' added." + (f" {note}" if note else ""))
            return layer

        def compute():
            return ops.footprint_geometry(scene, h=h, dem=sampler, tol_px=tol_px)[0]

        if background:
            return self._background("Footprint", compute, finish)
        return finish(compute())

    def _background(self, what, compute, finish):
        """Run ``compute()`` in a QgsTask (message bar: progress and Cancel), then
        ``finish(result)`` in the main thread; returns the task."""
        from .tasks import FunctionTask

        task = FunctionTask(f"Pushbroom Sensor: {what}", compute)
        bar = self.iface.messageBar()
        item = self._progress_item(task, f"{what}…")

        def done(t):
            try:
                bar.popWidget(item)
            except RuntimeError:
                pass
            self.background_tasks.discard(t)
            if t.outcome == "cancelled":
                self.warning(f"{what} cancelled: nothing was written or added.")
            elif t.outcome == "error":
                self.error(f"{what}: {t.error_message}")
            else:
                try:
                    t.finished_value = finish(t.result)
                except Exception as exc:  # noqa: BLE001 - the UI boundary, one line
                    log(traceback.format_exc(), Qgis.Critical)
                    self.error(str(exc) if "Error" in type(exc).__name__ else repr(exc))

        task.done.connect(done)
        self.background_tasks.add(task)
        QgsApplication.taskManager().addTask(task)
        return task

    # -- GCP table… -------------------------------------------------------------------
    def gcp_dialog(self):
        from .gcp_dialog import GcpDialog

        if "gcps" not in self.dialogs:
            self.dialogs["gcps"] = GcpDialog(self, parent=self.iface.mainWindow())
        return self.dialogs["gcps"]

    @guarded
    def open_gcp_dialog(self, *_):
        dlg = self.gcp_dialog()
        dlg.show()
        dlg.raise_()
        return dlg

    # -- Refine attitude -----------------------------------------------------------------
    @guarded
    def open_refine_dialog(self, *_):
        if not self.require_scene():
            return None
        gcps = self.gcp_dialog().gcp_set(enabled_only=True)
        if gcps is None:
            return None
        from .refine_dialog import RefineDialog

        old = self.dialogs.pop("refine", None)
        if old is not None:
            old.close()
            old.deleteLater()
        dlg = RefineDialog(len(gcps), scene=self.scene, parent=self.iface.mainWindow())
        dlg.accepted.connect(lambda: self._refine_accepted(dlg))
        return self._show("refine", lambda: dlg)

    @guarded
    def _refine_accepted(self, dlg):
        values = dlg.values()
        if "vendor_rpc" in values:
            return self.refine_vendor_rpc(**values)
        return self.refine(**values)

    @guarded
    def refine_vendor_rpc(self, *, vendor_rpc, rpc_model="shift", output):
        """Grodecki & Dial's bias correction of a vendor RPC (a raster with RPC metadata
        or an RPC file) from the enabled GCPs of the table; writes the refitted RPC as an
        _RPC.TXT file; returns the pbsensor RefineReport."""
        from ._vendor.pbsensor.io.atomic import check_writable
        from ._vendor.pbsensor.io.rpc_files import read_rpc, write_rpc
        from ._vendor.pbsensor.refine.rpc_bias import refine_rpc

        gcps = self.gcp_dialog().gcp_set(enabled_only=True)
        if gcps is None:
            return None
        check_writable(output)
        rpc = read_rpc(vendor_rpc)
        new, report = refine_rpc(
            rpc,
            gcps.row,
            gcps.col,
            gcps.lon_deg,
            gcps.lat_deg,
            gcps.h,
            rpc_model,
            ids=list(gcps.id),
            path=gcps.path,
        )
        write_rpc(new, output, fmt="txt")
        log(str(report))
        d = report.to_dict()
        self.info(
            f"Vendor RPC refined ({rpc_model}, {len(gcps)} GCPs): RMS {d['rms_before_px']:.3g} "
            f"→ {d['rms_after_refit_px']:.3g} px; written to {output}."
        )
        return report

    @guarded
    def refine(self, *, method="pointwise", eta_urad=50.0, degree=3, wait=False):
        """Start the refinement task on the enabled GCPs of the table; returns the task."""
        if not self.require_scene():
            return None
        if self.task is not None and self.task.is_running():
            self.warning(tr("A refinement is already running."))
            return None
        gcps = self.gcp_dialog().gcp_set(enabled_only=False)
        if gcps is None:
            return None
        if not gcps.enabled.any():
            self.error(tr("No enabled GCP in the table."))
            return None
        from .tasks import RefineTask

        problem = core.method_problem(method)
        if problem:
            self.error(f"The {method} refinement {problem}")
            return None
        if method == "bundle":
            why = core.bundle_platform_problem(self.scene)
            if why:
                self.error(f"Bundle adjustment not possible: {why}.")
                return None
        ok, qp_msg = core.qp_status()
        if not ok and method == "global":
            self.warning(qp_msg)
        elif not ok and method == "pointwise":
            log(qp_msg, Qgis.Warning)
        task = RefineTask(self.scene, gcps, method=method, eta_urad=eta_urad, degree=degree)
        task.done.connect(self._refine_done)
        self.task = task
        self._progress_message(task)
        QgsApplication.taskManager().addTask(task)
        return task

    def _progress_message(self, task):
        what = (
            "Bundle adjustment…" if task.options["method"] == "bundle" else "Refining the attitude…"
        )
        task.progress_item = self._progress_item(task, what)

    def _progress_item(self, task, text):
        """A message-bar item saying ``text`` with the task's progress and a Cancel
        button, pushed to the bar; returns it (for ``popWidget``)."""
        from qgis.PyQt.QtWidgets import QProgressBar

        bar = self.iface.messageBar()
        item = bar.createMessage(TITLE, text)
        progress = QProgressBar(item)
        progress.setRange(0, 100)
        cancel = QPushButton("Cancel", item)
        cancel.clicked.connect(task.cancel)
        item.layout().addWidget(progress)
        item.layout().addWidget(cancel)

        def show_progress(v):
            try:
                progress.setValue(int(v))
            except RuntimeError:  # the message was closed
                pass

        task.progressChanged.connect(show_progress)
        bar.pushWidget(item, Qgis.Info)
        return item

    def _refine_done(self, task):
        item = getattr(task, "progress_item", None)
        if item is not None:
            try:
                self.iface.messageBar().popWidget(item)
            except RuntimeError:
                pass
        try:
            self._apply_refinement(task)
        except Exception as exc:  # noqa: BLE001 - the UI boundary
            log(traceback.format_exc(), Qgis.Critical)
            self.error(f"{type(exc).__name__}: {exc}")
        finally:
            self.task = None
            self.update_actions()

    def _apply_refinement(self, task):
        if task.outcome == "cancelled":
            self.warning(tr("Refinement cancelled: the scene is unchanged."))
            return
        if task.outcome == "error":
            msg = task.error_message
            if "above the bound" in (msg or ""):
                from .results import bound_hint

                msg += bound_hint(task.scene, task.gcps)
            self.error(msg)
            return
        if task.scene is not self.scene:  # the scene changed while the task ran
            self.warning(tr("Refinement discarded: the scene was changed while it ran."))
            return
        ref = task.refinement
        self.refinement = ref
        self.set_scene(ref.scene, keep_previous=True)
        self.before_refinement = getattr(ref, "before_scene", None) or task.scene
        from .results import summary_text, warnings_of

        self.gcp_dialog().show_refinement(ref, task.gcps)
        for w in warnings_of(ref):
            self.warning(w)
        self._result_message(summary_text(ref))

    def _result_message(self, text):
        bar = self.iface.messageBar()
        item = bar.createMessage(TITLE, text)
        undo = QPushButton("Undo", item)
        undo.setObjectName("pushbroom_result_undo")
        scene = self.scene
        # undoes this result only while it is still the current scene
        undo.clicked.connect(lambda: self._undo_result(scene))
        item.layout().addWidget(undo)
        bar.pushWidget(item, Qgis.Success, 0)
        self.result_item = item
        self.last_summary = text
        log(text)

    def result_undo_button(self):
        """The Undo button of the last result message while it is shown, else None."""
        item = self.result_item
        if item is None:
            return None
        try:
            buttons = [
                b
                for b in item.findChildren(QPushButton)
                if b.objectName() == "pushbroom_result_undo"
            ]
        except RuntimeError:  # deleted by the message bar
            return None
        return buttons[0] if buttons else None

    def _drop_result_message(self):
        item, self.result_item = self.result_item, None
        if item is None:
            return
        try:
            self.iface.messageBar().popWidget(item)
        except RuntimeError:
            pass

    @guarded
    def _undo_result(self, scene):
        if self.scene is not scene:
            self._drop_result_message()
            self.warning("That result is no longer the current scene: nothing undone.")
            return
        self.undo_refinement()

    def residual_vectors_layer(self, records, *, max_fraction=0.15):
        """Lines from each GCP to where the model localizes its image point at the GCP
        height: for the current scene, and for the scene before the last refinement
        (before/after).  Residuals in local East/North metres (pbsensor's Earth model:
        ``pbsensor.gis.residuals``), exaggerated by a power of ten so the longest
        residual of a GCP that was not rejected spans at most ``max_fraction`` of the
        GCP spread (the factor is in the layer name and the legend); None without a
        scene."""
        if self.scene is None or not records:
            return None
        import numpy as np

        from ._vendor.pbsensor.gis.residuals import (
            exaggeration_factor,
            ground_residuals_m,
            offset_lonlat,
        )
        from .layers import residual_vector_layer

        row, col, h, lon0, lat0 = (
            np.array([r[k] for r in records], float)
            for k in ("row", "col", "h", "lon_deg", "lat_deg")
        )
        earth = self.scene.model.earth
        models = [("current", self.scene.model, "res_after_px")]
        if self.before_refinement is not None and self.refinement is not None:
            models = [
                ("before", self.before_refinement.model, "res_before_px"),
                ("after", self.scene.model, "res_after_px"),
            ]
        res = [
            (kind, key, *ground_residuals_m(m, row, col, lon0, lat0, h)[:2])
            for kind, m, key in models
        ]
        # the scale follows the GCPs kept by the refinement (a rejected outlier would
        # shrink every other vector to nothing; its own vector is drawn longer)
        kept = np.array([not r.get("rejected") for r in records])
        if not kept.any():
            kept[:] = True
        lengths = np.concatenate([np.hypot(de, dn)[kept] for _k, _key, de, dn in res])
        k = exaggeration_factor(earth, lon0, lat0, h, lengths, max_fraction=max_fraction)
        segs = []
        for kind, key, de, dn in res:
            ok = np.isfinite(de) & np.isfinite(dn)
            lon1, lat1 = offset_lonlat(
                earth, lon0, lat0, np.where(ok, k * de, 0.0), np.where(ok, k * dn, 0.0), h
            )
            segs += [
                (
                    records[i]["id"],
                    kind,
                    lon0[i],
                    lat0[i],
                    lon1[i],
                    lat1[i],
                    de[i],
                    dn[i],
                    records[i].get(key),
                )
                for i in np.flatnonzero(ok)
            ]
        return residual_vector_layer(segs, name=f"GCP residuals (×{k:g})", scale=k)

    @guarded
    def undo_refinement(self, *_):
        """Restore the scene before the last refinement or Scene… edit."""
        if not self.previous_scenes:
            self.warning(tr("Nothing to undo."))
            return
        self._drop_result_message()
        self.set_scene(self.previous_scenes.pop())
        self.refinement = None
        self.before_refinement = None
        if "gcps" in self.dialogs:
            self.dialogs["gcps"].clear_residuals()
        # the GCP and residual layers showed the undone result: remove them
        for kind in ("gcps", "residuals"):
            lid = self.layers.pop(kind, None)
            if lid and QgsProject.instance().mapLayer(lid) is not None:
                QgsProject.instance().removeMapLayer(lid)
        self.info(tr("Undone: the previous scene is current again."), Qgis.Info)

    # -- Help ---------------------------------------------------------------------------
    def help_path(self):
        import os

        return os.path.join(os.path.dirname(__file__), "help", "index.html")

    @guarded
    def open_help(self, *_):
        """Open the help page shipped in the plugin (help/index.html) in the browser."""
        from qgis.PyQt.QtCore import QUrl
        from qgis.PyQt.QtGui import QDesktopServices

        url = QUrl.fromLocalFile(self.help_path())
        if not QDesktopServices.openUrl(url):
            self.warning(f"Cannot open a browser: the help page is {self.help_path()}")
        return url

    # -- Export RPC… ------------------------------------------------------------------
    @guarded
    @guarded
    def open_ortho_dialog(self, *_):
        """The Processing dialog of ``pbsensor:orthorectify`` (non-modal, as the Toolbox
        opens it), with the current scene (saved as a JSON in Processing's temporary
        folder) and the active raster layer when it has the scene's size."""
        import processing  # reason: QGIS's Processing plugin, loaded with the GUI
        from qgis.core import QgsProcessingUtils, QgsRasterLayer

        from ._vendor.pbsensor import save_scene

        params = {}
        if self.scene is not None:
            path = os.path.join(QgsProcessingUtils.tempFolder(), "pbsensor_scene.json")
            save_scene(self.scene, path)
            params["SCENE"] = path
            layer = self.iface.activeLayer()
            if isinstance(layer, QgsRasterLayer) and (layer.height(), layer.width()) == (
                self.scene.n_rows,
                self.scene.n_cols,
            ):
                params["INPUT"] = layer
        self.close_ortho_dialog()
        dlg = processing.createAlgorithmDialog("pbsensor:orthorectify", params)
        if dlg is None:
            self.error(tr("The Processing algorithm pbsensor:orthorectify is not available."))
            return None
        # Processing's dialog deletes itself when closed: kept apart from self.dialogs
        self.ortho_dialog = dlg
        dlg.show()
        return dlg

    def close_ortho_dialog(self):
        dlg, self.ortho_dialog = getattr(self, "ortho_dialog", None), None
        if dlg is not None:
            try:
                dlg.close()
            except RuntimeError:  # already deleted (closed by the user)
                pass

    def open_rpc_dialog(self, *_):
        if not self.require_scene():
            return None
        from .rpc_dialog import RpcDialog

        def make():
            dlg = RpcDialog(parent=self.iface.mainWindow())
            dlg.accepted.connect(lambda: self._rpc_accepted(dlg))
            return dlg

        dlg = self._show("rpc", make)
        dlg.set_scene(self.scene)
        return dlg

    @guarded
    def _rpc_accepted(self, dlg):
        return self.export_rpc(**dlg.values(), background=True)

    @guarded
    def export_rpc(
        self,
        *,
        height_range=(-500.0, 9000.0),
        raster=None,
        rpc_txt=None,
        add_layer=False,
        background=False,
    ):
        """Fit an RPC to the current scene and write it; returns the written path (with
        ``background``: the QgsTask of the fit, which writes when done)."""
        if not self.require_scene():
            return None
        from ._vendor.pbsensor import fit_rpc
        from ._vendor.pbsensor.io import rpc_files as rpc_io
        from .layers import add_rpc_raster

        scene = self.scene
        if rpc_txt:
            from ._vendor.pbsensor.io.atomic import check_writable

            check_writable(rpc_txt)  # before the fit, not after it
        else:
            rpc_io.check_rpc_target(raster, n_rows=scene.n_rows, n_cols=scene.n_cols)

        def finish(result):
            rpc, report = result
            if rpc_txt:
                rpc_io.write_rpc(rpc, rpc_txt, fmt="txt")
                written = rpc_txt
            else:
                rpc_io.write_rpc_into_raster(rpc, raster)
                written = raster
            log(str(report))
            self.info(
                f"RPC written to {written} (fit: ground→image max {report.g2i_max_px:.2g} px, "
                f"image→ground max {report.i2g_max_px:.2g} px)."
            )
            if add_layer:
                if not raster:
                    self.warning("Choose the raster the _RPC.TXT belongs to, to add it to the map.")
                else:
                    from ._vendor.pbsensor.gis.rpc_fit import reference_height

                    layer = add_rpc_raster(raster, h=reference_height(scene))
                    self.layers["rpc_raster"] = layer.id()
            return written

        def compute():
            return fit_rpc(scene, height_range=tuple(height_range))

        if background:
            return self._background("RPC fit", compute, finish)
        return finish(compute())
