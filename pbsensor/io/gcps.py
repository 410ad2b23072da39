"""Ground control points (GCPs): the record type and the file readers.

A GCP ties an image point (``row``, ``col``; pbsensor convention: integer values are
pixel centres, row = along-track) to a ground point (``lon_deg``, ``lat_deg``, ``h``;
``h`` in metres above the Earth model of the scene).

Readers (:func:`read_gcps`, chosen by the file extension):

* **CSV** (``.csv``, ``.txt``): a header line, then one GCP per line.  Columns
  ``id,row,col,lon,lat,h`` (``lon_deg``/``lat_deg`` accepted too), or ``x,y`` in place of
  ``lon,lat`` together with ``crs=`` (reprojected to WGS 84 longitude/latitude with
  pyproj).  An optional ``enabled`` column (1/0, true/false, yes/no) switches GCPs off.
* **GeoJSON** (``.geojson``, ``.json``): a FeatureCollection of Point features with
  properties ``row``, ``col``, optionally ``id`` (else the feature id, else its index),
  ``h`` (else the 3rd coordinate) and ``enabled``.  Coordinates are WGS 84 lon/lat
  (RFC 7946) unless ``crs=`` is given or the file has a legacy ``crs`` member.
* **ESRI Shapefile** (``.shp``) and **GeoPackage** (``.gpkg``) through GDAL/OGR: the
  first layer, Point (or PointZ) geometries, fields as for GeoJSON, the CRS read from
  the file (``crs=`` overrides it; a file without a CRS needs ``crs=``).

CRS rules (field ``crs`` of the error when broken): CSV ``lon,lat`` columns hold degrees,
so their CRS (``crs=``; default WGS 84) must be geographic; ``x,y`` columns, GeoJSON and
OGR geometries need a geographic or projected CRS (of a compound CRS, the horizontal
part is used).  Geocentric, vertical and engineering (local) CRSs, and CRSs pyproj
cannot convert to WGS 84, are refused.  Heights are taken as given (metres above the
Earth model of the scene).

Every bad input raises :class:`~pbsensor.errors.GcpError` naming the file, the record
(1-based data record, or the GCP id) and the field.  GDAL/OGR and pyproj are imported
only when needed.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Union, cast

import numpy as np
from numpy.typing import ArrayLike

from .._limits import MAX_CSV_FIELD, check_height, check_lon_lat, loads_json, parse_number
from ..errors import GcpError

if TYPE_CHECKING:  # pragma: no cover
    import os

    import pyproj

__all__ = ["GcpSet", "read_gcps"]


@dataclass(frozen=True)
class GcpSet:
    """A set of ground control points (arrays of equal length ``n``).

    Attributes
    ----------
    id : ndarray of str
        Unique identifiers.
    row, col : ndarray of float
        Image coordinates (pbsensor convention: pixel centres are integers).
    lon_deg, lat_deg : ndarray of float
        WGS 84 / Earth-model longitude and latitude (degrees).
    h : ndarray of float
        Height above the Earth model (m).
    path : str or None
        The file the points were read from (used in error messages).
    enabled : ndarray of bool
        GCPs switched off are kept (and reported) but not used.
    record : ndarray of int
        1-based record number in the file (for messages).

    Examples
    --------
    >>> g = GcpSet.from_arrays(["a", "b"], [10, 20], [30, 40], [30.0, 30.1], [45, 45.1], [0, 5])
    >>> len(g), g.id.tolist()
    (2, ['a', 'b'])
    """

    id: np.ndarray
    row: np.ndarray
    col: np.ndarray
    lon_deg: np.ndarray
    lat_deg: np.ndarray
    h: np.ndarray
    path: Optional[str] = None
    enabled: Optional[np.ndarray] = None
    record: Optional[np.ndarray] = field(default=None, repr=False)

    def __post_init__(self):
        ids = np.asarray(self.id).astype(str)
        n = ids.size
        object.__setattr__(self, "id", ids.reshape(n))
        for name in ("row", "col", "lon_deg", "lat_deg", "h"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if a.size != n:
                raise ValueError(f"GcpSet.{name} has {a.size} values, expected {n}")
            object.__setattr__(self, name, a)
        en = np.ones(n, bool) if self.enabled is None else np.asarray(self.enabled, bool)
        object.__setattr__(self, "enabled", en.reshape(n))
        rec = np.arange(1, n + 1) if self.record is None else np.asarray(self.record, int)
        object.__setattr__(self, "record", rec.reshape(n))

    @classmethod
    def from_arrays(
        cls,
        id: ArrayLike,
        row: ArrayLike,
        col: ArrayLike,
        lon_deg: ArrayLike,
        lat_deg: ArrayLike,
        h: ArrayLike,
        *,
        path: Optional[str] = None,
        enabled: Optional[ArrayLike] = None,
    ) -> "GcpSet":
        """Build a GCP set from arrays, checking values (raises :class:`GcpError`)."""
        # __post_init__ turns the array_likes into the fields' arrays
        g = cls(id, row, col, lon_deg, lat_deg, h, path=path, enabled=enabled)  # type: ignore[arg-type]
        g.validate()
        return g

    def __len__(self) -> int:
        return int(self.id.size)

    def subset(self, mask: ArrayLike) -> "GcpSet":
        """The GCPs where ``mask`` is true (or at the given indices)."""
        m = np.asarray(mask)
        return GcpSet(
            self.id[m],
            self.row[m],
            self.col[m],
            self.lon_deg[m],
            self.lat_deg[m],
            self.h[m],
            path=self.path,
            enabled=cast(np.ndarray, self.enabled)[m],  # arrays after __post_init__
            record=cast(np.ndarray, self.record)[m],
        )

    def validate(self) -> None:
        """Check finiteness, latitude range and unique ids (raises :class:`GcpError`)."""
        for name in ("row", "col", "lon_deg", "lat_deg", "h"):
            a = getattr(self, name)
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                k = bad[0]
                raise GcpError(
                    f"{name} is {a[k]!r}; expected a finite number",
                    path=self.path,
                    record=self._rec(k),
                    field=name,
                )
        bad = np.flatnonzero(np.abs(self.lat_deg) > 90.0)
        if bad.size:
            k = bad[0]
            raise GcpError(
                f"latitude {self.lat_deg[k]!r} is outside [-90, 90] degrees",
                path=self.path,
                record=self._rec(k),
                field="lat",
            )
        seen: dict[str, int] = {}
        for k, name in enumerate(self.id.tolist()):
            if name in seen:
                raise GcpError(
                    f"duplicate id {name!r} (first at record {self._rec(seen[name])})",
                    path=self.path,
                    record=self._rec(k),
                    field="id",
                )
            seen[name] = k

    def check_inside(self, n_rows: int, n_cols: int) -> None:
        """Raise :class:`GcpError` for the first GCP outside the image
        (``-0.5 <= row <= n_rows - 0.5``, same for columns)."""
        for name, n in (("row", n_rows), ("col", n_cols)):
            a = getattr(self, name)
            bad = np.flatnonzero((a < -0.5) | (a > n - 0.5))
            if bad.size:
                k = bad[0]
                raise GcpError(
                    f"{name} {a[k]:g} is outside the image (0 .. {n - 1})",
                    path=self.path,
                    record=self._rec(k),
                    field=name,
                )

    def _rec(self, k: int) -> str:
        return f"{int(cast(np.ndarray, self.record)[k])} (id {self.id[k]})"

    def to_dict(self) -> dict:
        return {
            "id": self.id.tolist(),
            "row": self.row.tolist(),
            "col": self.col.tolist(),
            "lon_deg": self.lon_deg.tolist(),
            "lat_deg": self.lat_deg.tolist(),
            "h": self.h.tolist(),
            "enabled": cast(np.ndarray, self.enabled).tolist(),
        }


# -- helpers -------------------------------------------------------------------

_TRUE = {"1", "true", "yes", "y", "t", "on"}
_FALSE = {"0", "false", "no", "n", "f", "off"}


def _number(value, path, record, fieldname, text_ok=True):
    """A strict finite number (:func:`pbsensor._limits.parse_number`); a GeoJSON
    property or coordinate must be a JSON number (``text_ok=False``)."""
    return parse_number(
        value, path=path, record=record, field=fieldname, text_ok=text_ok, error=GcpError
    )


def _flag(value, path, record):
    if isinstance(value, bool):
        return value
    if value is None:
        return True
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise GcpError(
        f"expected 1/0, true/false or yes/no, got {value!r}",
        path=path,
        record=record,
        field="enabled",
    )


def _crs_label(crs: Any, src: Optional[pyproj.CRS] = None) -> str:
    if src is not None and src.name and src.name != "unknown":
        return repr(src.name[:60])
    return repr(str(crs)[:60])


def _horizontal_crs(crs: Any, path: Optional[str], *, columns: str) -> pyproj.CRS:
    """The horizontal 2-D CRS of ``crs`` (a pyproj CRS), or a GcpError (field 'crs').

    ``columns`` is ``"lon,lat"`` (CSV longitude/latitude columns: a geographic CRS is
    required) or ``"x,y"`` (CSV x,y columns, GeoJSON or OGR geometries: a geographic or
    projected CRS).  Geocentric, vertical, engineering (local) CRSs and compound CRSs
    without a horizontal component are refused: their coordinates are not a position
    on the Earth's surface that can be converted to WGS 84 longitude/latitude.
    """
    # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
    import pyproj

    try:
        src = crs if isinstance(crs, pyproj.CRS) else pyproj.CRS.from_user_input(crs)
    except (pyproj.exceptions.CRSError, TypeError, ValueError) as exc:
        raise GcpError(
            f"unknown CRS {str(crs)[:80]!r} ({str(exc).splitlines()[0][:100]})",
            path=path,
            field="crs",
        ) from None
    label = _crs_label(crs, src)
    if src.is_compound:
        horiz = [c for c in src.sub_crs_list if c.is_geographic or c.is_projected]
        if not horiz:
            raise GcpError(
                f"compound CRS {label} has no horizontal (geographic or projected) component",
                path=path,
                field="crs",
            )
        src = horiz[0]
        label = _crs_label(crs, src)
    if src.is_geocentric:
        raise GcpError(
            f"CRS {label} is geocentric (Earth-centred X, Y, Z); give the GCPs "
            "in a geographic (lon/lat) or projected (x/y) CRS",
            path=path,
            field="crs",
        )
    if src.is_vertical:
        raise GcpError(
            f"CRS {label} is a vertical CRS (heights only); give a geographic "
            "or projected CRS for the GCP positions",
            path=path,
            field="crs",
        )
    if not (src.is_geographic or src.is_projected):
        raise GcpError(
            f"CRS {label} ({src.type_name}) is neither geographic nor projected: "
            "it cannot be converted to WGS 84",
            path=path,
            field="crs",
        )
    if columns == "lon,lat" and not src.is_geographic:
        raise GcpError(
            f"columns lon,lat hold degrees but CRS {label} is projected; name "
            "the columns x,y for projected coordinates, or give a geographic "
            "CRS",
            path=path,
            field="crs",
        )
    return src


def _crs_transformer(
    crs: Any, path: Optional[str], *, columns: str = "x,y"
) -> tuple[pyproj.CRS, pyproj.Transformer]:
    """pyproj transformer from ``crs`` to WGS 84 lon/lat, or a GcpError naming the
    file and field 'crs' (unknown CRS, wrong kind of CRS, or no transformation)."""
    # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
    import pyproj

    src = _horizontal_crs(crs, path, columns=columns)
    try:
        tr = pyproj.Transformer.from_crs(src, _wgs84(), always_xy=True)
    except (pyproj.exceptions.ProjError, pyproj.exceptions.CRSError) as exc:
        raise GcpError(
            f"cannot convert from CRS {_crs_label(crs, src)} to WGS 84 "
            f"({str(exc).splitlines()[0][:100]})",
            path=path,
            field="crs",
        ) from None
    return src, tr


def _to_lonlat(
    x: list[float],
    y: list[float],
    crs: Any,
    path: Optional[str],
    records: Any,
    *,
    columns: str = "x,y",
) -> tuple[np.ndarray, np.ndarray]:
    # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
    import pyproj

    src, tr = _crs_transformer(crs, path, columns=columns)
    if src.is_geographic and src.equals(_wgs84(), ignore_axis_order=True):
        return np.asarray(x, float), np.asarray(y, float)
    try:
        lon, lat = tr.transform(np.asarray(x, float), np.asarray(y, float))
    except pyproj.exceptions.ProjError as exc:
        raise GcpError(
            f"cannot convert from CRS {_crs_label(crs, src)} to WGS 84 "
            f"({str(exc).splitlines()[0][:100]})",
            path=path,
            field="crs",
        ) from None
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    bad = np.flatnonzero(~(np.isfinite(lon) & np.isfinite(lat)))
    if bad.size:
        fx, fy = columns.split(",")
        raise GcpError(
            f"cannot reproject ({x[bad[0]]}, {y[bad[0]]}) from {src.name} to WGS 84",
            path=path,
            record=records[bad[0]],
            field=fx,
        )
    return lon, lat


def _wgs84():
    # pyproj: loaded on first use (only CRS work needs it), keeps `import pbsensor` light
    import pyproj

    return pyproj.CRS.from_epsg(4326)


def _finish(path, ids, rows, cols, xs, ys, hs, enabled, records, crs, columns="x,y"):
    if not ids:
        raise GcpError("no GCP records in the file", path=path)
    if crs is not None:
        lon, lat = _to_lonlat(xs, ys, crs, path, records, columns=columns)
    else:
        lon, lat = np.asarray(xs, float), np.asarray(ys, float)
    check_lon_lat(lon, lat, path=path, records=records, error=GcpError)
    check_height(hs, path=path, records=records, error=GcpError)
    g = GcpSet(ids, rows, cols, lon, lat, hs, path=path, enabled=enabled, record=records)
    g.validate()
    return g


# -- CSV -----------------------------------------------------------------------

_ALIASES = {
    "lon_deg": "lon",
    "longitude": "lon",
    "lat_deg": "lat",
    "latitude": "lat",
    "height": "h",
    "h_m": "h",
    "z": "h",
    "name": "id",
}


def _csv_records(reader, path):
    """``reader``'s records, a CSV error (a field over the size limit, a stray quote)
    being one :class:`GcpError`."""
    k = 0
    try:
        for k, rec in enumerate(reader):
            if any(len(f) > MAX_CSV_FIELD for f in rec):
                raise GcpError(
                    f"a field of more than {MAX_CSV_FIELD} characters",
                    path=path,
                    record=k or "header",
                )
            yield rec
    except csv.Error as exc:
        raise GcpError(f"not valid CSV: {exc}", path=path, record=k + 1) from None


def _read_csv(path: Path, crs: Any) -> GcpSet:
    p = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise GcpError(f"not a UTF-8 text file ({exc.reason})", path=p) from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise GcpError("empty file; expected a header line id,row,col,lon,lat,h", path=p)
    try:
        dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t")
        delim = dialect.delimiter
    except csv.Error:
        delim = ","
    reader = _csv_records(csv.reader(lines, delimiter=delim), p)
    header = [c.strip().lower() for c in next(reader)]
    header = [_ALIASES.get(c, c) for c in header]
    dup = [c for c in header if header.count(c) > 1]
    if dup:
        raise GcpError(
            f"column {dup[0]!r} appears twice in the header", path=p, record="header", field=dup[0]
        )
    if "x" in header and "y" in header:
        xk, yk = "x", "y"
        if crs is None:
            raise GcpError("columns x,y need a CRS (give crs=...)", path=p, field="crs")
    else:
        xk, yk = "lon", "lat"
    for need in ("id", "row", "col", xk, yk, "h"):
        if need not in header:
            raise GcpError(
                f"missing column {need!r}; the header must name id,row,col,"
                "lon,lat,h (or x,y with a CRS)",
                path=p,
                record="header",
                field=need,
            )
    idx = {c: header.index(c) for c in header}
    ids, rows, cols, xs, ys, hs, en, recs = [], [], [], [], [], [], [], []
    for k, rec in enumerate(reader, start=1):
        if len(rec) != len(header):
            raise GcpError(
                f"{len(rec)} values, expected {len(header)} (as in the header)", path=p, record=k
            )
        get = lambda c: rec[idx[c]]  # noqa: E731, B023  (used in this iteration only)
        name = get("id").strip()
        if not name:
            raise GcpError("empty id", path=p, record=k, field="id")
        ids.append(name)
        rows.append(_number(get("row"), p, k, "row"))
        cols.append(_number(get("col"), p, k, "col"))
        xs.append(_number(get(xk), p, k, xk))
        ys.append(_number(get(yk), p, k, yk))
        hs.append(_number(get("h"), p, k, "h"))
        en.append(_flag(get("enabled"), p, k) if "enabled" in idx else True)
        recs.append(k)
    return _finish(p, ids, rows, cols, xs, ys, hs, en, recs, crs, columns=f"{xk},{yk}")


# -- GeoJSON -------------------------------------------------------------------


def _read_geojson(path: Path, crs: Any) -> GcpSet:
    p = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise GcpError(f"not valid GeoJSON: {exc}", path=p) from None
    doc = loads_json(text, path=p, error=GcpError, what="GeoJSON")
    if not isinstance(doc, dict) or doc.get("type") not in ("FeatureCollection", "Feature"):
        raise GcpError("expected a GeoJSON FeatureCollection", path=p, field="type")
    feats = doc.get("features") if doc["type"] == "FeatureCollection" else [doc]
    if not isinstance(feats, list):
        raise GcpError("'features' must be a list", path=p, field="features")
    legacy = doc.get("crs")
    if legacy is not None and not (
        isinstance(legacy, dict)
        and isinstance(legacy.get("properties", {}), dict)
        and isinstance(legacy.get("properties", {}).get("name", ""), str)
    ):
        raise GcpError(
            'expected a legacy GeoJSON crs object {"type": "name", "properties": '
            '{"name": "EPSG:..."}}',
            path=p,
            field="crs",
        )
    if crs is None and isinstance(legacy, dict):
        name = (legacy.get("properties") or {}).get("name")
        if name:
            crs = name
    rows: list[float]
    cols: list[float]
    ids, rows, cols, xs, ys, hs, en, recs = [], [], [], [], [], [], [], []
    for k, f in enumerate(feats, start=1):
        if not isinstance(f, dict):
            raise GcpError("expected a Feature object", path=p, record=k)
        geom = f.get("geometry")
        if not isinstance(geom, dict) or geom.get("type") != "Point":
            got = geom.get("type") if isinstance(geom, dict) else geom
            raise GcpError(
                f"expected a Point geometry, got {got!r}", path=p, record=k, field="geometry"
            )
        coords = geom.get("coordinates")
        if not isinstance(coords, list) or len(coords) < 2:
            raise GcpError(
                "Point coordinates must be [x, y] or [x, y, z]",
                path=p,
                record=k,
                field="geometry.coordinates",
            )
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise GcpError("'properties' must be an object", path=p, record=k, field="properties")
        name = props.get("id", f.get("id", k))
        ids.append(str(name))
        for key, out in (("row", rows), ("col", cols)):
            if key not in props:
                raise GcpError(
                    f"missing property {key!r}", path=p, record=k, field=f"properties.{key}"
                )
            out.append(_number(props[key], p, k, f"properties.{key}", text_ok=False))
        xs.append(_number(coords[0], p, k, "geometry.coordinates[0]", text_ok=False))
        ys.append(_number(coords[1], p, k, "geometry.coordinates[1]", text_ok=False))
        if "h" in props:
            hs.append(_number(props["h"], p, k, "properties.h", text_ok=False))
        elif len(coords) >= 3:
            hs.append(_number(coords[2], p, k, "geometry.coordinates[2]", text_ok=False))
        else:
            raise GcpError(
                "no height: give property 'h' or a 3rd coordinate",
                path=p,
                record=k,
                field="properties.h",
            )
        en.append(_flag(props.get("enabled"), p, k))
        recs.append(k)
    return _finish(p, ids, rows, cols, xs, ys, hs, en, recs, crs)


# -- OGR (Shapefile, GeoPackage) -------------------------------------------------


def _read_ogr(path: Path, crs: Any) -> GcpSet:
    p = str(path)
    try:
        # osgeo: optional (GDAL's bindings come from the system), only OGR/GDAL files need it
        from osgeo import ogr, osr
    except ImportError:  # pragma: no cover - depends on the installation
        raise GcpError(
            "reading Shapefile/GeoPackage needs GDAL's Python bindings (osgeo)", path=p
        ) from None
    ogr.UseExceptions()
    osr.UseExceptions()
    try:
        ds = ogr.Open(p, 0)
    except RuntimeError as exc:
        raise GcpError(f"GDAL/OGR cannot open it: {str(exc).strip()[:120]}", path=p) from None
    if ds is None or ds.GetLayerCount() == 0:
        raise GcpError("no vector layer in the file", path=p)
    try:
        layer = ds.GetLayer(0)
        defn = layer.GetLayerDefn()
        names = [defn.GetFieldDefn(i).GetName() for i in range(defn.GetFieldCount())]
        lower = {n.lower(): n for n in names}
        for need in ("row", "col"):
            if need not in lower:
                raise GcpError(
                    f"missing field {need!r} (fields: {', '.join(names) or 'none'})",
                    path=p,
                    record="layer " + layer.GetName(),
                    field=need,
                )
        if crs is None:
            srs = layer.GetSpatialRef()
            if srs is None:
                raise GcpError("the layer has no CRS; give crs=...", path=p, field="crs")
            srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
            crs = srs.ExportToWkt()
        ids, rows, cols, xs, ys, hs, en, recs = [], [], [], [], [], [], [], []
        for k, feat in enumerate(layer, start=1):
            geom = feat.GetGeometryRef()
            if geom is None or ogr.GT_Flatten(geom.GetGeometryType()) != ogr.wkbPoint:
                got = "none" if geom is None else geom.GetGeometryName()
                raise GcpError(
                    f"expected a Point geometry, got {got}", path=p, record=k, field="geometry"
                )
            fid = feat.GetField(lower["id"]) if "id" in lower else None
            ids.append(str(fid) if fid is not None else str(feat.GetFID()))
            rows.append(_number(feat.GetField(lower["row"]), p, k, "row"))
            cols.append(_number(feat.GetField(lower["col"]), p, k, "col"))
            xs.append(_number(geom.GetX(), p, k, "geometry.x"))
            ys.append(_number(geom.GetY(), p, k, "geometry.y"))
            if "h" in lower and feat.IsFieldSetAndNotNull(lower["h"]):
                hs.append(_number(feat.GetField(lower["h"]), p, k, "h"))
            elif geom.GetCoordinateDimension() == 3:
                hs.append(_number(geom.GetZ(), p, k, "geometry.z"))
            else:
                raise GcpError(
                    "no height: give field 'h' or a 3-D point", path=p, record=k, field="h"
                )
            en.append(_flag(feat.GetField(lower["enabled"]), p, k) if "enabled" in lower else True)
            recs.append(k)
    finally:
        ds = None  # noqa: F841 - close the dataset
    return _finish(p, ids, rows, cols, xs, ys, hs, en, recs, crs)


_READERS = {
    ".csv": _read_csv,
    ".txt": _read_csv,
    ".geojson": _read_geojson,
    ".json": _read_geojson,
    ".shp": _read_ogr,
    ".gpkg": _read_ogr,
}


def read_gcps(
    path: Union[str, "os.PathLike[str]"], crs: Union[str, "pyproj.CRS", None] = None
) -> GcpSet:
    """Read ground control points from CSV, GeoJSON, Shapefile or GeoPackage.

    Parameters
    ----------
    path : str or Path
        The file; its extension picks the reader (see the module docstring).
    crs : str or pyproj.CRS, optional
        CRS of the coordinates (``"EPSG:32631"``, WKT, PROJ string ...).  Required for
        CSV ``x,y`` columns; overrides the CRS of a GeoJSON/Shapefile/GeoPackage.  Must
        be geographic for CSV ``lon,lat`` columns, geographic or projected otherwise
        (see the module docstring).

    Returns
    -------
    GcpSet

    Raises
    ------
    GcpError
        One line naming the file, the record and the field.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> p = os.path.join(d, "g.csv")
    >>> _ = open(p, "w").write("id,row,col,lon,lat,h\\nA,10,20,30.1,45.2,100\\n")
    >>> g = read_gcps(p)
    >>> g.id.tolist(), float(g.h[0])
    (['A'], 100.0)
    """
    path = Path(path)
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise GcpError(
            f"unsupported GCP file type {path.suffix!r}; expected one of "
            f"{', '.join(sorted(_READERS))}",
            path=str(path),
        )
    if not path.exists():
        raise GcpError("no such file", path=str(path))
    if path.is_dir():
        raise GcpError("is a directory, expected a GCP file", path=str(path))
    return reader(path, crs)
