"""GCP table…: load ground control points from a project point layer (any CRS, fields
chosen in combo boxes), or from a CSV / Shapefile / GeoPackage file (read by
``pbsensor.io.gcps.read_gcps``); edit them; after a refinement see each GCP's residuals
before/after and the rejected ones; export to CSV or GeoPackage; add them as a layer
styled by residual.
"""

from __future__ import annotations

import csv
import io
import math

from qgis.core import Qgis, QgsMapLayerProxyModel, QgsProject
from qgis.gui import QgsFileWidget
from qgis.PyQt.QtCore import Qt
from qgis.PyQt.QtWidgets import QFileDialog, QHeaderView, QTableWidgetItem

from ._vendor.pbsensor.errors import GcpError, PbsensorError
from ._vendor.pbsensor.io.atomic import write_atomic
from ._vendor.pbsensor.io.gcps import GcpSet, read_gcps
from .ui import MessagesMixin, guarded_slot, load_form

FORM, BASE = load_form("gcp_dialog")

COLUMNS = (
    "id",
    "row",
    "col",
    "lon_deg",
    "lat_deg",
    "h",
    "enabled",
    "res_before_px",
    "res_after_px",
    "status",
)
HEADERS = (
    "id",
    "row",
    "col",
    "lon (°)",
    "lat (°)",
    "h (m)",
    "enabled",
    "residual before (px)",
    "residual after (px)",
    "status",
)
EDITABLE = 7  # the first 7 columns are editable
FILE_FILTER = (
    "GCP files (*.csv *.txt *.shp *.gpkg *.geojson *.json);;CSV (*.csv *.txt);;"
    "Shapefile (*.shp);;GeoPackage (*.gpkg);;GeoJSON (*.geojson *.json)"
)


def _fmt(v, nd=None):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if nd is not None:
        return f"{v:.{nd}f}"
    return repr(float(v)) if isinstance(v, float) else str(v)


class GcpDialog(MessagesMixin, BASE, FORM):
    def __init__(self, plugin=None, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self.plugin = plugin
        self.table.setColumnCount(len(COLUMNS))
        self.table.setHorizontalHeaderLabels(HEADERS)
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        self.layerCombo.setFilters(QgsMapLayerProxyModel.PointLayer)
        self.layerCombo.layerChanged.connect(lambda lyr: self._layer_changed(lyr))
        self.hField.setAllowEmptyFieldName(True)
        self.idField.setAllowEmptyFieldName(True)
        self.gcpFile.setStorageMode(QgsFileWidget.GetFile)
        self.gcpFile.setFilter(FILE_FILTER)
        self.loadLayerButton.clicked.connect(lambda: self.load_layer())
        self.loadFileButton.clicked.connect(lambda: self.load_file())
        self.addRowButton.clicked.connect(lambda: self.add_row())
        self.removeRowButton.clicked.connect(lambda: self.remove_selected())
        self.exportCsvButton.clicked.connect(lambda: self.export_csv())
        self.exportGpkgButton.clicked.connect(lambda: self.export_gpkg())
        self.addLayerButton.clicked.connect(lambda: self.add_layer())
        self.buttonBox.rejected.connect(self.hide)
        self.table.itemChanged.connect(lambda item: self._edited(item))
        self._residuals = False
        self._report_rmse = None  # the RMSE figures of the last refinement's report
        self._layer_changed(self.layerCombo.currentLayer())
        self._update_summary()

    # -- loading ---------------------------------------------------------------------
    @guarded_slot
    def _layer_changed(self, layer):
        for combo in (self.idField, self.rowField, self.colField, self.hField):
            combo.setLayer(layer)
        if layer is None:
            return
        names = {n.lower(): n for n in layer.fields().names()}
        for combo, keys in (
            (self.idField, ("id", "name", "gcp")),
            (self.rowField, ("row", "line")),
            (self.colField, ("col", "column", "sample")),
            (self.hField, ("h", "height", "h_m", "z", "elev")),
        ):
            for k in keys:
                if k in names:
                    combo.setField(names[k])
                    break
            else:
                combo.setField("")

    @guarded_slot
    def load_layer(
        self, layer=None, *, id_field=None, row_field=None, col_field=None, h_field=None
    ) -> bool:
        """Load the GCPs of a project point layer (defaults: the combo boxes)."""
        from .layers import read_point_layer

        layer = layer or self.layerCombo.currentLayer()
        if layer is None:
            self.show_error("Choose a point layer of the project.")
            return False
        try:

            def pick(given, combo):
                return given if given is not None else combo.currentField()

            cols = read_point_layer(
                layer,
                pick(id_field, self.idField),
                pick(row_field, self.rowField),
                pick(col_field, self.colField),
                pick(h_field, self.hField),
            )
            gcps = GcpSet.from_arrays(
                cols["id"],
                cols["row"],
                cols["col"],
                cols["lon_deg"],
                cols["lat_deg"],
                cols["h"],
                path=layer.name(),
            )
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        self.set_gcps(gcps)
        self.show_info(
            f"{len(gcps)} GCPs loaded from layer '{layer.name()}' "
            f"({layer.crs().authid() or 'custom CRS'} → WGS 84)."
        )
        return True

    @guarded_slot
    def load_file(self, path=None) -> bool:
        """Load a CSV / Shapefile / GeoPackage / GeoJSON GCP file with pbsensor."""
        path = path or self.gcpFile.filePath().strip()
        if not path:
            self.show_error("Choose a GCP file (CSV, Shapefile, GeoPackage or GeoJSON).")
            return False
        try:
            gcps = read_gcps(path)
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        self.set_gcps(gcps)
        self.show_info(f"{len(gcps)} GCPs loaded from {path}.")
        return True

    # -- table <-> values ------------------------------------------------------------
    def set_gcps(self, gcps):
        """Fill the table from a ``pbsensor.io.gcps.GcpSet`` (residuals cleared)."""
        recs = [
            {
                "id": str(gcps.id[k]),
                "row": float(gcps.row[k]),
                "col": float(gcps.col[k]),
                "lon_deg": float(gcps.lon_deg[k]),
                "lat_deg": float(gcps.lat_deg[k]),
                "h": float(gcps.h[k]),
                "enabled": bool(gcps.enabled[k]),
            }
            for k in range(len(gcps))
        ]
        self.set_records(recs)

    def set_records(self, records):
        self.table.blockSignals(True)
        try:
            self.table.setRowCount(0)
            self.table.setRowCount(len(records))
            for r, rec in enumerate(records):
                for c, key in enumerate(COLUMNS):
                    if key == "enabled":
                        it = QTableWidgetItem()
                        it.setFlags(Qt.ItemIsUserCheckable | Qt.ItemIsEnabled | Qt.ItemIsSelectable)
                        it.setCheckState(Qt.Checked if rec.get("enabled", True) else Qt.Unchecked)
                    else:
                        nd = 4 if key.startswith("res_") else None
                        it = QTableWidgetItem(
                            _fmt(rec.get(key), nd) if key != "status" else str(rec.get(key) or "")
                        )
                        if c >= EDITABLE:
                            it.setFlags(Qt.ItemIsEnabled | Qt.ItemIsSelectable)
                            it.setData(Qt.UserRole, rec.get(key))  # the exact value
                            if key == "status" and str(rec.get(key) or "").startswith("rejected"):
                                it.setForeground(Qt.red)
                                it.setToolTip(str(rec.get(key)))
                    self.table.setItem(r, c, it)
        finally:
            self.table.blockSignals(False)
        self._residuals = any(rec.get("res_before_px") is not None for rec in records)
        self._update_summary()

    def _cell(self, r, key):
        it = self.table.item(r, COLUMNS.index(key))
        return "" if it is None else it.text().strip()

    def records(self) -> list:
        """Rows of the table as dicts (numbers parsed; raises GcpError on a bad cell)."""
        out = []
        for r in range(self.table.rowCount()):
            rec = {"id": self._cell(r, "id")}
            if not rec["id"]:
                raise GcpError("empty id", path="GCP table", record=r + 1, field="id")
            for key in ("row", "col", "lon_deg", "lat_deg", "h"):
                t = self._cell(r, key)
                try:
                    v = float(t)
                except ValueError:
                    raise GcpError(
                        f"expected a number, got {t!r}",
                        path="GCP table",
                        record=f"{r + 1} (id {rec['id']})",
                        field=key,
                    ) from None
                if not math.isfinite(v):
                    raise GcpError(
                        "expected a finite number",
                        path="GCP table",
                        record=f"{r + 1} (id {rec['id']})",
                        field=key,
                    )
                rec[key] = v
            it = self.table.item(r, COLUMNS.index("enabled"))
            rec["enabled"] = it is None or it.checkState() == Qt.Checked
            for key in ("res_before_px", "res_after_px"):
                it = self.table.item(r, COLUMNS.index(key))
                v = None if it is None else it.data(Qt.UserRole)
                rec[key] = None if v is None else float(v)
            st = self._cell(r, "status")
            rec["status"] = st
            rec["rejected"] = st.startswith("rejected") if st else None
            out.append(rec)
        return out

    def gcp_set(self, *, enabled_only=False):
        """The table as a ``GcpSet`` (None, with a message, when empty or invalid)."""
        try:
            recs = self.records()
            if enabled_only:
                recs = [r for r in recs if r["enabled"]]
            if not recs:
                raise _no_gcps()
            g = GcpSet.from_arrays(
                [r["id"] for r in recs],
                [r["row"] for r in recs],
                [r["col"] for r in recs],
                [r["lon_deg"] for r in recs],
                [r["lat_deg"] for r in recs],
                [r["h"] for r in recs],
                path="GCP table",
                enabled=[r["enabled"] for r in recs],
            )
        except PbsensorError as exc:
            self.show_error(exc)
            if self.plugin is not None:
                self.plugin.error(str(exc))
            return None
        return g

    @guarded_slot
    def add_row(self):
        recs = self._safe_records()
        n = len(recs) + 1
        ids = {r["id"] for r in recs}
        while f"GCP{n}" in ids:
            n += 1
        self.table.insertRow(self.table.rowCount())
        r = self.table.rowCount() - 1
        self.table.blockSignals(True)
        for c, key in enumerate(COLUMNS):
            if key == "enabled":
                it = QTableWidgetItem()
                it.setFlags(Qt.ItemIsUserCheckable | Qt.ItemIsEnabled | Qt.ItemIsSelectable)
                it.setCheckState(Qt.Checked)
            else:
                it = QTableWidgetItem(f"GCP{n}" if key == "id" else "")
                if c >= EDITABLE:
                    it.setFlags(Qt.ItemIsEnabled | Qt.ItemIsSelectable)
            self.table.setItem(r, c, it)
        self.table.blockSignals(False)
        self._update_summary()

    @guarded_slot
    def remove_selected(self):
        rows = sorted({i.row() for i in self.table.selectedItems()}, reverse=True)
        for r in rows:
            self.table.removeRow(r)
        self._update_summary()

    def _safe_records(self):
        try:
            return self.records()
        except Exception:  # noqa: BLE001 - only for the summary line
            return []

    @guarded_slot
    def _edited(self, item):
        if item.column() < EDITABLE and self._residuals:
            self.clear_residuals()
        self._update_summary()

    def _update_summary(self):
        n = self.table.rowCount()
        recs = self._safe_records()
        en = sum(1 for r in recs if r["enabled"])
        text = f"{n} GCPs, {en} enabled."
        if self._residuals and self._report_rmse is not None:
            text += " " + self._report_rmse["text"]
        self.summaryLabel.setText(text)

    # -- residuals -------------------------------------------------------------------
    def show_refinement(self, refinement, gcps):
        """Show the per-GCP residuals of a pbsensor refinement."""
        from .results import per_gcp, rmse_figures

        recs = self._safe_records()
        by_id = per_gcp(refinement, gcps)
        for rec in recs:
            res = by_id.get(rec["id"])
            if res is not None:
                rec.update(res)
        self._report_rmse = rmse_figures(refinement)
        self.set_records(recs)

    def report_rmse(self):
        """The RMSE figures of the refinement shown (``results.rmse_figures``), or None."""
        return self._report_rmse if self._residuals else None

    def clear_residuals(self):
        self._report_rmse = None
        recs = self._safe_records()
        for rec in recs:
            rec["res_before_px"] = rec["res_after_px"] = None
            rec["status"] = ""
            rec["rejected"] = None
        self.set_records(recs)

    # -- export / layer ------------------------------------------------------------------
    @guarded_slot
    def export_csv(self, path=None) -> bool:
        if path is None:
            path, _ = QFileDialog.getSaveFileName(self, "Export GCPs", "", "CSV (*.csv)")
            if not path:
                return False
        try:
            recs = self.records()
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
                "id",
                "row",
                "col",
                "lon",
                "lat",
                "h",
                "enabled",
                "res_before_px",
                "res_after_px",
                "status",
            ]
        )
        for r in recs:
            w.writerow(
                [
                    r["id"],
                    repr(r["row"]),
                    repr(r["col"]),
                    repr(r["lon_deg"]),
                    repr(r["lat_deg"]),
                    repr(r["h"]),
                    int(r["enabled"]),
                    _fmt(r["res_before_px"]),
                    _fmt(r["res_after_px"]),
                    r["status"],
                ]
            )
        try:
            write_atomic(path, buf.getvalue())
        except OSError as exc:
            self.show_error(f"{path}: cannot write: {exc.strerror or exc}")
            return False
        self.show_info(f"{len(recs)} GCPs written to {path}.")
        return True

    def _layer_records(self):
        recs = self.records()
        for r in recs:
            r["rejected"] = bool(r.get("rejected")) if r.get("status") else None
        return recs

    @guarded_slot
    def export_gpkg(self, path=None) -> bool:
        from .layers import gcp_layer, write_gcp_gpkg

        if path is None:
            path, _ = QFileDialog.getSaveFileName(self, "Export GCPs", "", "GeoPackage (*.gpkg)")
            if not path:
                return False
        try:
            write_gcp_gpkg(gcp_layer(self._layer_records()), path)
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        self.show_info(f"GCPs written to {path}.")
        return True

    @guarded_slot
    def add_layer(self, name="GCPs"):
        """Add the GCPs as a point layer styled by residual (and residual vectors)."""
        from .layers import gcp_layer

        try:
            recs = self._layer_records()
        except PbsensorError as exc:
            self.show_error(exc)
            return None
        if not recs:
            self.show_error("The GCP table is empty.")
            return None
        layer = gcp_layer(recs, name=name)
        QgsProject.instance().addMapLayer(layer)
        if self.plugin is not None:
            self.plugin.layers["gcps"] = layer.id()
            vec = self.plugin.residual_vectors_layer(recs)
            if vec is not None:
                QgsProject.instance().addMapLayer(vec)
                self.plugin.layers["residuals"] = vec.id()
        self.bar.pushMessage(
            "Pushbroom Sensor", f"Layer '{name}' added.", level=Qgis.Success, duration=5
        )
        return layer


def _no_gcps():
    return GcpError("no (enabled) GCP in the table", path="GCP table")
