"""GCP table…: load ground control points from a project point layer (any CRS, fields
chosen in combo boxes), from a CSV / Shapefile / GeoPackage file (read by
``pbsensor.io.gcps.read_gcps``, in the CRS chosen for files without one) or a QGIS
Georeferencer ``.points`` file; pick them on the map canvas as in the Georeferencer (the
image point on the raw image layer, in pixel coordinates, then the ground point on any
layer, any CRS); edit them; see live dX, dY and residual (px) under the current scene's
model, and after a refinement each GCP's residuals before/after and the rejected ones;
fill missing heights from a DEM layer; export to CSV, GeoPackage or ``.points``; add them
as a layer styled by residual.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
from qgis.core import Qgis, QgsCoordinateReferenceSystem, QgsMapLayerProxyModel, QgsProject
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
    "dx_px",
    "dy_px",
    "live_px",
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
    "dX (px)",
    "dY (px)",
    "residual (px)",
)
EDITABLE = 7  # the first 7 columns are editable
LIVE = ("dx_px", "dy_px", "live_px")  # computed with the current scene's model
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
        self._picking = None  # (tool, previous tool) while a GCP is picked
        self._picked_image = None  # (row, col) of the GCP being picked
        self._add_georeferencer_tools()
        self._layer_changed(self.layerCombo.currentLayer())
        self._update_summary()

    def _add_georeferencer_tools(self):
        """The widgets of the Georeferencer-like workflow (below the source group)."""
        from qgis.core import QgsMapLayerProxyModel as Proxy
        from qgis.gui import QgsMapLayerComboBox, QgsProjectionSelectionWidget
        from qgis.PyQt.QtWidgets import QGridLayout, QGroupBox, QLabel, QPushButton

        box = QGroupBox(self.tr("Pick on the map, heights, CRS, .points"), self)
        box.setObjectName("pickGroup")
        grid = QGridLayout(box)
        self.crsWidget = QgsProjectionSelectionWidget(box)
        self.crsWidget.setObjectName("crsWidget")
        self.crsWidget.setOptionVisible(QgsProjectionSelectionWidget.CrsNotSet, True)
        self.crsWidget.setNotSetText(self.tr("from the file"))
        from . import persist

        last = persist.setting("gcp_file_crs", "", str)
        self.crsWidget.setCrs(
            QgsCoordinateReferenceSystem(last) if last else QgsCoordinateReferenceSystem()
        )
        self.imageLayerCombo = QgsMapLayerComboBox(box)
        self.imageLayerCombo.setObjectName("imageLayerCombo")
        self.imageLayerCombo.setFilters(Proxy.RasterLayer)
        self.imageLayerCombo.setAllowEmptyLayer(True)
        self.demCombo = QgsMapLayerComboBox(box)
        self.demCombo.setObjectName("demCombo")
        self.demCombo.setFilters(Proxy.RasterLayer)
        self.demCombo.setAllowEmptyLayer(True)
        self.demCombo.setLayer(None)
        self.pickButton = QPushButton(self.tr("Pick GCP on the map"), box)
        self.pickButton.setObjectName("pickButton")
        self.pickButton.setToolTip(
            self.tr(
                "Click the image point on the raw image layer (pixel coordinates), then the "
                "ground point on any layer; the GCP is added to the table"
            )
        )
        self.fillHeightsButton = QPushButton(self.tr("Fill missing heights from DEM"), box)
        self.importPointsButton = QPushButton(self.tr("Import .points…"), box)
        self.exportPointsButton = QPushButton(self.tr("Export .points…"), box)
        self.pickStatus = QLabel("", box)
        self.pickStatus.setObjectName("pickStatus")
        self.pickStatus.setWordWrap(True)
        rows = [
            (self.tr("CRS of a file without one"), self.crsWidget),
            (self.tr("Raw image layer"), self.imageLayerCombo),
            (self.tr("DEM for heights"), self.demCombo),
        ]
        for k, (label, widget) in enumerate(rows):
            grid.addWidget(QLabel(label, box), k, 0)
            grid.addWidget(widget, k, 1, 1, 3)
        grid.addWidget(self.pickButton, 3, 0)
        grid.addWidget(self.fillHeightsButton, 3, 1)
        grid.addWidget(self.importPointsButton, 3, 2)
        grid.addWidget(self.exportPointsButton, 3, 3)
        grid.addWidget(self.pickStatus, 4, 0, 1, 4)
        self.mainLayout.insertWidget(self.mainLayout.indexOf(self.sourceGroup) + 1, box)
        self.pickButton.clicked.connect(lambda: self.start_picking())
        self.fillHeightsButton.clicked.connect(lambda: self.fill_heights())
        self.importPointsButton.clicked.connect(lambda: self.import_points())
        self.exportPointsButton.clicked.connect(lambda: self.export_points())

    def file_crs(self):
        """The CRS chosen for files that carry none (None: not set); remembered in
        QgsSettings (``pbsensor/gcp_file_crs``)."""
        from . import persist

        crs = self.crsWidget.crs()
        persist.set_setting("gcp_file_crs", crs.authid() if crs.isValid() else "")
        return crs if crs.isValid() else None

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
        if path.lower().endswith(".points"):
            return self.import_points(path)
        crs = self.file_crs()
        try:
            try:
                gcps = read_gcps(path)
            except GcpError as exc:
                # the chosen CRS is for a file that has none (CSV x,y columns): never
                # over a file's own CRS or lon/lat columns
                if getattr(exc, "field", None) != "crs" or crs is None:
                    raise
                gcps = read_gcps(path, crs=crs.toWkt())
        except PbsensorError as exc:
            if getattr(exc, "field", None) == "crs" and crs is None:
                self.show_error(
                    f"{path}: its x,y coordinates have no CRS: choose one in "
                    "'CRS of a file without one' and load it again."
                )
            else:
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
                t = self._cell(r, key).replace(",", ".")  # a decimal comma is accepted
                if key == "h" and not t:
                    raise GcpError(
                        "no height: type it, or fill it with 'Fill missing heights from DEM'",
                        path="GCP table",
                        record=f"{r + 1} (id {rec['id']})",
                        field="h",
                    )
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
        col = COLUMNS.index("enabled")
        en = sum(
            1
            for r in range(n)
            if self.table.item(r, col) is None or self.table.item(r, col).checkState() == Qt.Checked
        )
        text = f"{n} GCPs, {en} enabled."
        try:
            self.records()
        except PbsensorError as exc:  # say which cell, never "0 enabled"
            text += f" {exc}"
        if self._residuals and self._report_rmse is not None:
            text += " " + self._report_rmse["text"]
        self.summaryLabel.setText(text)
        self.update_live()
        self._persist()

    def _persist(self):
        """The table into the project (restored when the project is opened again)."""
        if getattr(self.plugin, "_restoring", False):
            return
        from . import persist

        persist.save_gcps(self._safe_records_partial())

    # -- live residuals (current model) -------------------------------------------------
    def _row_values(self, r):
        """The numbers of table row ``r`` (None where a cell is empty or not a number)."""
        rec = {}
        for key in ("row", "col", "lon_deg", "lat_deg", "h"):
            try:
                rec[key] = float(self._cell(r, key).replace(",", "."))
            except ValueError:
                rec[key] = None
        return rec

    def update_live(self):
        """dX, dY, residual (px) of every row under the current scene's model: where
        the model projects the ground point minus the measured image point."""
        from .gcp_points import live_residuals

        scene = getattr(self.plugin, "scene", None)
        recs = [self._row_values(r) for r in range(self.table.rowCount())]
        dx, dy, res = live_residuals(None if scene is None else scene.model, recs)
        self.table.blockSignals(True)
        try:
            for r in range(len(recs)):
                for key, vals in zip(LIVE, (dx, dy, res)):
                    v = float(vals[r])
                    it = QTableWidgetItem("" if not np.isfinite(v) else f"{v:.3f}")
                    it.setFlags(Qt.ItemIsEnabled | Qt.ItemIsSelectable)
                    it.setData(Qt.UserRole, v if np.isfinite(v) else None)
                    self.table.setItem(r, COLUMNS.index(key), it)
        finally:
            self.table.blockSignals(False)

    def live_values(self):
        """``[(dx, dy, residual)]`` per row as shown (None where not computed)."""
        out = []
        for r in range(self.table.rowCount()):
            out.append(tuple(self.table.item(r, COLUMNS.index(k)).data(Qt.UserRole) for k in LIVE))
        return out

    # -- picking on the canvas ---------------------------------------------------------
    def _canvas(self):
        iface = getattr(self.plugin, "iface", None)
        return None if iface is None else iface.mapCanvas()

    @guarded_slot
    def start_picking(self):
        """Pick one GCP: first the image point on the raw image layer, then the ground
        point on the canvas (any layer, any CRS); the GCP is then added to the table."""
        from .gcp_points import PointTool

        layer = self.imageLayerCombo.currentLayer()
        canvas = self._canvas()
        if layer is None:
            self.show_error("Choose the raw image layer (the scene's image, not georeferenced).")
            return None
        if canvas is None:
            self.show_error("No map canvas.")
            return None
        from .gcp_points import is_pixel_space, wgs84

        self._picked_image = None
        if is_pixel_space(layer):
            tool = PointTool(canvas, layer)  # pixel coordinates of the raw image
            tool.picked.connect(lambda p: self._image_picked(p))
        else:
            scene = getattr(self.plugin, "scene", None)
            if scene is None:
                self.show_error(
                    f"'{layer.name()}' is georeferenced: its image points come from the "
                    "current scene's model, and there is no scene yet."
                )
                return None
            tool = PointTool(canvas, wgs84())  # a layer warped with the current model
            tool.picked.connect(lambda p: self._warped_image_picked(p))
        self._activate(tool)
        self.pickStatus.setText(
            f"Click the image point on '{layer.name()}' (Esc or another tool cancels)."
        )
        return tool

    def _activate(self, tool):
        canvas = self._canvas()
        previous = canvas.mapTool()
        if self._picking is not None:
            previous = self._picking[1]
        self._picking = (tool, previous)
        canvas.setMapTool(tool)

    def _stop_picking(self):
        if self._picking is None:
            return
        tool, previous = self._picking
        self._picking = None
        canvas = self._canvas()
        if canvas is not None and canvas.mapTool() is tool:
            if previous is not None:
                canvas.setMapTool(previous)
            else:
                canvas.unsetMapTool(tool)

    @guarded_slot
    def _image_picked(self, point):
        from .gcp_points import PointTool, pixel_to_rowcol, wgs84

        self._picked_image = pixel_to_rowcol(point.x(), point.y())
        tool = PointTool(self._canvas(), wgs84())
        tool.picked.connect(lambda p: self._ground_picked(p))
        self._activate(tool)
        r, c = self._picked_image
        self.pickStatus.setText(
            f"Image point row {r:.2f}, col {c:.2f}: now click the ground point."
        )

    @guarded_slot
    def _warped_image_picked(self, point):
        """A click on a layer warped with the current model: the image point is where the
        model sees that ground point (at the DEM height, else the scene's reference
        height)."""
        from ._vendor.pbsensor.gis.rpc_fit import reference_height
        from .gcp_points import image_point_of_ground, rowcol_to_pixel

        scene = self.plugin.scene
        h = self._dem_heights([point.x()], [point.y()])
        hh = float(h[0]) if h is not None and np.isfinite(h[0]) else reference_height(scene)
        row, col = image_point_of_ground(scene.model, point.x(), point.y(), hh)
        if not (np.isfinite(row) and np.isfinite(col)):
            self.show_error("The scene does not see that point: click inside the image.")
            return None
        x, y = rowcol_to_pixel(row, col)
        from qgis.core import QgsPointXY

        return self._image_picked(QgsPointXY(x, y))

    @guarded_slot
    def _ground_picked(self, point):
        if self._picked_image is None:
            return None
        row, col = self._picked_image
        self._picked_image = None
        self._stop_picking()
        h = self._dem_heights([point.x()], [point.y()])
        return self.add_gcp(row, col, point.x(), point.y(), None if h is None else h[0])

    def add_gcp(self, row, col, lon, lat, h=None, gid=None, enabled=True):
        """Append one GCP to the table (``h`` None: left empty, to fill or type)."""
        recs = self._safe_records_partial()
        ids = {r["id"] for r in recs}
        n = len(recs) + 1
        while gid is None or gid in ids:
            gid = f"GCP{n}"
            n += 1
        recs.append(
            {
                "id": gid,
                "row": float(row),
                "col": float(col),
                "lon_deg": float(lon),
                "lat_deg": float(lat),
                "h": None if h is None or not np.isfinite(h) else float(h),
                "enabled": enabled,
            }
        )
        self.set_records(recs)
        self.pickStatus.setText(
            f"{gid} added: row {row:.2f}, col {col:.2f}, lon {lon:.7f}, lat {lat:.7f}"
            + ("" if h is not None and np.isfinite(h) else ", no height yet")
            + "."
        )
        return gid

    def _safe_records_partial(self):
        """Every row as a dict, with the cells as they are (None where not a number)."""
        out = []
        col = COLUMNS.index("enabled")
        for r in range(self.table.rowCount()):
            rec = {"id": self._cell(r, "id"), **self._row_values(r)}
            it = self.table.item(r, col)
            rec["enabled"] = it is None or it.checkState() == Qt.Checked
            out.append(rec)
        return out

    # -- heights from a DEM ------------------------------------------------------------
    def _dem_heights(self, lon, lat):
        layer = self.demCombo.currentLayer()
        if layer is None:
            return None
        from .gcp_points import heights_from_dem

        return heights_from_dem(layer, lon, lat)

    @guarded_slot
    def fill_heights(self):
        """Heights of the rows without one, from the DEM layer chosen."""
        if self.demCombo.currentLayer() is None:
            self.show_error("Choose the DEM layer for the heights.")
            return 0
        recs = self._safe_records_partial()
        todo = [
            k
            for k, r in enumerate(recs)
            if r["h"] is None and r["lon_deg"] is not None and r["lat_deg"] is not None
        ]
        if not todo:
            self.show_info("Every GCP has a height.")
            return 0
        h = self._dem_heights(
            [recs[k]["lon_deg"] for k in todo], [recs[k]["lat_deg"] for k in todo]
        )
        col = COLUMNS.index("h")
        filled = 0
        self.table.blockSignals(True)
        try:
            for k, v in zip(todo, h):
                if np.isfinite(v):
                    self.table.item(k, col).setText(repr(float(v)))
                    filled += 1
        finally:
            self.table.blockSignals(False)
        self._update_summary()
        missing = len(todo) - filled
        self.show_info(
            f"{filled} heights filled from the DEM"
            + (f"; {missing} GCPs are outside it or on nodata." if missing else ".")
        )
        return filled

    # -- .points files -----------------------------------------------------------------
    @guarded_slot
    def import_points(self, path=None) -> bool:
        """Load a QGIS Georeferencer ``.points`` file (map CRS from its #CRS line, else
        the CRS chosen); heights from the DEM layer when one is chosen."""
        from .gcp_points import read_points

        if path is None:
            path, _ = QFileDialog.getOpenFileName(
                self, "Import GCPs", "", "Georeferencer points (*.points)"
            )
            if not path:
                return False
        try:
            recs = read_points(path, self.file_crs())
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        h = self._dem_heights([r["lon_deg"] for r in recs], [r["lat_deg"] for r in recs])
        if h is not None:
            for r, v in zip(recs, h):
                r["h"] = float(v) if np.isfinite(v) else None
        self.set_records(recs)
        missing = sum(1 for r in recs if r["h"] is None)
        self.show_info(
            f"{len(recs)} GCPs loaded from {path}"
            + (
                f"; {missing} without a height (choose a DEM and fill them, or type them)."
                if missing
                else "."
            )
        )
        return True

    @guarded_slot
    def export_points(self, path=None) -> bool:
        """Write the table as a QGIS Georeferencer ``.points`` file (WGS 84, with the
        live dX, dY, residual)."""
        from .gcp_points import write_points

        if path is None:
            path, _ = QFileDialog.getSaveFileName(
                self, "Export GCPs", "", "Georeferencer points (*.points)"
            )
            if not path:
                return False
        recs = self._safe_records_partial()
        if any(r[k] is None for r in recs for k in ("row", "col", "lon_deg", "lat_deg")):
            self.show_error("A GCP has no image or ground point: complete the table first.")
            return False
        live = self.live_values()
        arr = [np.array([np.nan if v[k] is None else v[k] for v in live]) for k in range(3)]
        try:
            write_points(path, recs, arr)
        except OSError as exc:
            self.show_error(f"{path}: cannot write: {exc.strerror or exc}")
            return False
        self.show_info(f"{len(recs)} GCPs written to {path}.")
        return True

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
