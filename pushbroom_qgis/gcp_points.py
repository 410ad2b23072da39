"""GCPs the Georeferencer way: QGIS ``.points`` files read and written, the image point
of a raw (not georeferenced) image layer, live residuals of the current model, heights
from a DEM layer, and the map tools that pick image and ground points on the canvas.

Pixel coordinates.  QGIS shows a raster without georeferencing in its pixel/line space
with y pointing up: the layer coordinate of the top-left *corner* of the image is
(0, 0) and of pixel (line, pixel) = (r, c)'s corner (c, -r).  pbsensor puts integer
(row, col) at pixel *centres*.  So ``x = col + 0.5``, ``y = -(row + 0.5)``; a
Georeferencer ``.points`` file stores these x, y as ``pixelX, pixelY`` (a negative
pixelY), and its ``mapX, mapY`` in the CRS of its ``#CRS:`` first line (WKT; QGIS writes
it since 3.20), else in the CRS the caller chooses.
"""

from __future__ import annotations

import math

import numpy as np
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsCsException,
    QgsPointXY,
    QgsProject,
)
from qgis.gui import QgsMapToolEmitPoint
from qgis.PyQt.QtCore import pyqtSignal

from ._vendor.pbsensor.errors import GcpError
from ._vendor.pbsensor.io.atomic import write_atomic

HEADER = "mapX,mapY,pixelX,pixelY,enable,dX,dY,residual"
CRS_PREFIX = "#CRS: "


def wgs84():
    return QgsCoordinateReferenceSystem("EPSG:4326")


def pixel_to_rowcol(x, y):
    """(row, col) of pbsensor of a point in a raw image layer's pixel coordinates."""
    return -float(y) - 0.5, float(x) - 0.5


def rowcol_to_pixel(row, col):
    """Pixel coordinates (x, y) of QGIS / the Georeferencer of pbsensor's (row, col)."""
    return float(col) + 0.5, -(float(row) + 0.5)


def _number(text, path, line, name):
    try:
        v = float(text.strip().replace(",", "."))
    except ValueError:
        raise GcpError(
            f"expected a number, got {text!r}", path=path, record=line, field=name
        ) from None
    if not math.isfinite(v):
        raise GcpError("expected a finite number", path=path, record=line, field=name)
    return v


def read_points(path, crs=None):
    """Records (dicts: id, row, col, lon_deg, lat_deg, h=None, enabled) of a QGIS
    Georeferencer ``.points`` file; its map coordinates are in the CRS of its ``#CRS:``
    line, else ``crs`` (a QgsCoordinateReferenceSystem; required then), and are
    transformed to WGS 84 lon/lat.  ``h`` is None (the file has no heights)."""
    try:
        with open(path, encoding="utf-8-sig") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise GcpError(f"cannot read: {exc.strerror or exc}", path=path) from None
    k = 0
    file_crs = None
    while k < len(lines) and (not lines[k].strip() or lines[k].startswith("#")):
        if lines[k].startswith(CRS_PREFIX):
            file_crs = QgsCoordinateReferenceSystem.fromWkt(lines[k][len(CRS_PREFIX) :].strip())
            if not file_crs.isValid():
                raise GcpError("the #CRS line is not a valid CRS", path=path, record=k + 1)
        k += 1
    if k >= len(lines) or not lines[k].replace(" ", "").lower().startswith("mapx,mapy"):
        raise GcpError(
            f"not a QGIS .points file (expected the header {HEADER})", path=path, record=k + 1
        )
    src = file_crs if file_crs is not None else crs
    if src is None or not src.isValid():
        raise GcpError(
            "the file has no #CRS line: choose the CRS of its map coordinates",
            path=path,
            field="crs",
        )
    names = [n.strip() for n in lines[k].split(",")]
    idx = {n.lower(): i for i, n in enumerate(names)}
    px = idx.get("pixelx", idx.get("sourcex"))
    py = idx.get("pixely", idx.get("sourcey"))
    if px is None or py is None:
        raise GcpError("no pixelX/pixelY columns", path=path, record=k + 1)
    tr = None if src == wgs84() else QgsCoordinateTransform(src, wgs84(), QgsProject.instance())
    out = []
    for n, line in enumerate(lines[k + 1 :], start=k + 2):
        if not line.strip() or line.startswith("#"):
            continue
        cells = line.split(",")
        if len(cells) < len(names) - 3 or len(cells) < 4:
            raise GcpError(f"{len(cells)} fields, expected {len(names)}", path=path, record=n)
        mx = _number(cells[idx["mapx"]], path, n, "mapX")
        my = _number(cells[idx["mapy"]], path, n, "mapY")
        x = _number(cells[px], path, n, names[px])
        y = _number(cells[py], path, n, names[py])
        en = idx.get("enable")
        enabled = True if en is None or en >= len(cells) else cells[en].strip() not in ("0", "")
        if tr is not None:
            try:
                p = tr.transform(QgsPointXY(mx, my))
            except QgsCsException:
                raise GcpError(
                    f"({mx:g}, {my:g}) cannot be transformed to WGS 84", path=path, record=n
                ) from None
            mx, my = p.x(), p.y()
        row, col = pixel_to_rowcol(x, y)
        out.append(
            {
                "id": f"P{len(out) + 1}",
                "row": row,
                "col": col,
                "lon_deg": mx,
                "lat_deg": my,
                "h": None,
                "enabled": enabled,
            }
        )
    if not out:
        raise GcpError("no points", path=path)
    return out


def write_points(path, records, residuals=None):
    """Write ``records`` as a QGIS Georeferencer ``.points`` file (map coordinates WGS 84
    lon/lat, with its ``#CRS:`` line; dX, dY, residual in pixels from ``residuals``:
    ``(dx, dy, res)`` arrays, or zeros)."""
    n = len(records)
    dx, dy, res = residuals if residuals is not None else (np.zeros(n),) * 3
    out = [CRS_PREFIX + wgs84().toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED), HEADER]
    for k, r in enumerate(records):
        x, y = rowcol_to_pixel(r["row"], r["col"])
        vals = [r["lon_deg"], r["lat_deg"], x, y]
        tail = [dx[k], dy[k], res[k]]
        out.append(
            ",".join(
                [repr(float(v)) for v in vals]
                + ["1" if r.get("enabled", True) else "0"]
                + [("0" if not np.isfinite(v) else repr(float(v))) for v in tail]
            )
        )
    write_atomic(path, "\n".join(out) + "\n")


def live_residuals(model, records):
    """``(dx, dy, res)`` (px) of each record under ``model``: where the model projects
    the ground point minus the measured image point (dx along columns, dy along rows).
    NaN where a value is missing or the point cannot be projected."""
    n = len(records)
    if model is None or n == 0:
        return (np.full(n, np.nan),) * 3
    cols = ("row", "col", "lon_deg", "lat_deg", "h")
    arr = {
        k: np.array([np.nan if r.get(k) is None else float(r[k]) for r in records], dtype=float)
        for k in cols
    }
    h = np.where(np.isfinite(arr["h"]), arr["h"], 0.0)
    ok = np.isfinite(arr["lon_deg"]) & np.isfinite(arr["lat_deg"])
    rp = np.full(n, np.nan)
    cp = np.full(n, np.nan)
    if ok.any():
        r1, c1, st = model.project(
            arr["lon_deg"][ok], arr["lat_deg"][ok], h[ok], return_status=True
        )
        r1 = np.where(np.asarray(st) == 0, r1, np.nan)
        c1 = np.where(np.asarray(st) == 0, c1, np.nan)
        rp[ok], cp[ok] = r1, c1
    dx = cp - arr["col"]
    dy = rp - arr["row"]
    return dx, dy, np.hypot(dx, dy)


def heights_from_dem(layer, lon, lat):
    """Heights (m) of a DEM raster layer at lon/lat (NaN outside / nodata), read
    through the layer's provider (the window around the points only)."""
    from .dem_layer import pixel_window, read_dem_layer

    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    if lon.size == 0:
        return lon
    crs = layer.crs()
    xs, ys = lon, lat
    if crs != wgs84():
        tr = QgsCoordinateTransform(wgs84(), crs, QgsProject.instance())
        pts = [tr.transform(QgsPointXY(float(a), float(b))) for a, b in zip(lon, lat)]
        xs = np.array([p.x() for p in pts])
        ys = np.array([p.y() for p in pts])
    window = pixel_window(layer, xs.min(), ys.min(), xs.max(), ys.max())
    if window is None:
        return np.full(lon.shape, np.nan)
    grid = read_dem_layer(layer, window)
    h, inside = grid.sampler()(lon, lat)
    return np.where(inside, h, np.nan)


def is_pixel_space(layer) -> bool:
    """True for a raster QGIS shows in its own pixel/line space (not georeferenced:
    extent (0, -height) .. (width, 0) and no CRS); False for a georeferenced layer, e.g.
    the image warped with the current model (Export RPC… adds one)."""
    ext = layer.extent()
    w, h = layer.width(), layer.height()
    same = (
        abs(ext.xMinimum()) < 1e-9
        and abs(ext.yMaximum()) < 1e-9
        and abs(ext.xMaximum() - w) < 1e-6
        and abs(ext.yMinimum() + h) < 1e-6
    )
    return same and not layer.crs().isValid()


def image_point_of_ground(model, lon, lat, h):
    """(row, col) where ``model`` sees the ground point (lon, lat, h): the image point of
    a click on a layer warped with that model; ProjectionError-free, NaN when it cannot
    project."""
    r, c, st = model.project(
        np.array([float(lon)]), np.array([float(lat)]), np.array([float(h)]), return_status=True
    )
    if np.asarray(st)[0] != 0:
        return float("nan"), float("nan")
    return float(r[0]), float(c[0])


class PointTool(QgsMapToolEmitPoint):
    """A map tool that emits ``picked(QgsPointXY)`` in the coordinates of ``target``:
    a layer (its layer coordinates: the pixel coordinates of a raw image layer) or a CRS
    (``QgsCoordinateReferenceSystem``: the canvas point transformed to it)."""

    picked = pyqtSignal(object)

    def __init__(self, canvas, target):
        super().__init__(canvas)
        self.target = target
        self.canvasClicked.connect(self._clicked)

    def _clicked(self, point, _button):
        if isinstance(self.target, QgsCoordinateReferenceSystem):
            dest = self.canvas().mapSettings().destinationCrs()
            if dest.isValid() and dest != self.target:
                tr = QgsCoordinateTransform(dest, self.target, QgsProject.instance())
                point = tr.transform(point)
        else:
            point = self.toLayerCoordinates(self.target, point)
        self.picked.emit(QgsPointXY(point))
