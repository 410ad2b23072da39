"""Reading and writing RPC models in the forms GDAL, QGIS and vendors use.

Forms written (byte-for-byte as GDAL 3.x writes them, numbers as ``%.15g``):

- the GDAL ``RPC`` metadata domain of a raster (keys LINE_OFF … SAMP_DEN_COEFF,
  MIN/MAX_LONG/LAT, ERR_BIAS/ERR_RAND) — :func:`write_rpc_into_raster`; a GeoTIFF keeps
  it in its RPC tag, which has no room for MIN/MAX_LONG/LAT (GDAL drops them, and does
  not take them from a ``.aux.xml`` while the tag exists);
- the ``_RPC.TXT`` sidecar (``KEY: value`` lines, coefficients ``LINE_NUM_COEFF_1`` …);
- the DigitalGlobe ``.RPB`` keyword file.

GDAL's two sidecar formats have no MIN/MAX_LONG/LAT either (GDAL 3.6 neither writes
nor reads them there), so the validity domain survives only in memory, in a VRT or in
vendor files; readers fall back to LONG/LAT_OFF ± SCALE.

Forms read: the three above, GDAL's metadata of any raster it opens (including its own
sidecar discovery), and vendor files: DIMAP v2 (Pléiades, SPOT 6/7; they count rows and
columns from 1, so 1 is subtracted from LINE_OFF/SAMP_OFF as GDAL does) and Pléiades Neo
(DIMAP V3, counting from 0: nothing subtracted), DigitalGlobe
XML (``<RPB>`` section of WorldView ``.XML``), and the IKONOS / Planet text files.

GDAL and rasterio are imported only inside the raster functions.
"""

from __future__ import annotations

import os
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Optional, Sequence, Union

from ..errors import RpcError
from ..sensor.rpc import (
    _REQUIRED,
    COEFF_KEYS,
    RPC,
    SCALAR_KEYS,
    _number,
    rpc_from_gdal_metadata,
    rpc_to_gdal_metadata,
)
from .atomic import atomic_path, write_atomic

__all__ = [
    "read_rpc",
    "write_rpc",
    "write_rpc_into_raster",
    "read_rpc_from_raster",
    "check_rpc_target",
    "rpc_sidecars",
    "copy_with_rpc",
    "rpc_to_gdal_metadata",
    "rpc_from_gdal_metadata",
    "format_rpc_txt",
    "format_rpb",
    "parse_rpc_txt",
    "parse_rpb",
    "parse_rpc_xml",
    "SCALAR_KEYS",
    "COEFF_KEYS",
]

_RPB_NAMES = {
    "ERR_BIAS": "errBias",
    "ERR_RAND": "errRand",
    "LINE_OFF": "lineOffset",
    "SAMP_OFF": "sampOffset",
    "LAT_OFF": "latOffset",
    "LONG_OFF": "longOffset",
    "HEIGHT_OFF": "heightOffset",
    "LINE_SCALE": "lineScale",
    "SAMP_SCALE": "sampScale",
    "LAT_SCALE": "latScale",
    "LONG_SCALE": "longScale",
    "HEIGHT_SCALE": "heightScale",
    "LINE_NUM_COEFF": "lineNumCoef",
    "LINE_DEN_COEFF": "lineDenCoef",
    "SAMP_NUM_COEFF": "sampNumCoef",
    "SAMP_DEN_COEFF": "sampDenCoef",
}


def format_rpc_txt(rpc: RPC) -> str:
    """The ``_RPC.TXT`` sidecar text of ``rpc``, as GDAL writes it."""
    md = rpc_to_gdal_metadata(rpc)
    lines = [f"{key}: {md[key]}" for key in SCALAR_KEYS]
    for key in COEFF_KEYS:
        for i, v in enumerate(md[key].split(), start=1):
            lines.append(f"{key}_{i}: {v}")
    return "\n".join(lines) + "\n"


def format_rpb(rpc: RPC) -> str:
    """The ``.RPB`` keyword text of ``rpc``, as GDAL writes it (GDAL's fixed header)."""
    md = rpc_to_gdal_metadata(rpc)
    out = ['satId = "QB02";', 'bandId = "P";', 'SpecId = "RPC00B";', "BEGIN_GROUP = IMAGE"]
    for key in SCALAR_KEYS:
        out.append(f"\t{_RPB_NAMES[key]} = {md[key]};")
    for key in COEFF_KEYS:
        out.append(f"\t{_RPB_NAMES[key]} = (")
        items = md[key].split()
        for j, v in enumerate(items):
            out.append(f"\t\t\t{v}" + ("," if j < 19 else ");"))
    out += ["END_GROUP = IMAGE", "END;"]
    return "\n".join(out) + "\n"


def parse_rpc_txt(text: str, path: Union[str, os.PathLike[str], None] = None) -> RPC:
    """Parse ``KEY: value`` RPC text (GDAL ``_RPC.TXT``, IKONOS, Planet).

    Values may carry units (``+005124.00 pixels``), as in IKONOS files.
    """
    md = {}
    coeff: dict[str, dict[int, str]] = {k: {} for k in COEFF_KEYS}
    seen: dict[str, int] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        if ":" not in line:
            continue
        key, _, value = line.partition(":")
        key = re.sub(r"[^A-Za-z0-9_]", "", key).upper()
        value = value.strip()
        if key in seen:
            raise RpcError(
                f"appears twice (lines {seen[key]} and {lineno}); expected once",
                path=path,
                record=lineno,
                field=key,
            )
        seen[key] = lineno
        m = re.fullmatch(r"(LINE|SAMP)_(NUM|DEN)_COEFF_(\d+)", key)
        if m:
            i = int(m.group(3))
            if not 1 <= i <= 20:
                raise RpcError(
                    f"coefficient index {i} out of 1..20", path=path, record=lineno, field=key
                )
            coeff[f"{m.group(1)}_{m.group(2)}_COEFF"][i] = _number(value, key, path, lineno)
        elif key in SCALAR_KEYS or key in ("MIN_LONG", "MIN_LAT", "MAX_LONG", "MAX_LAT"):
            md[key] = str(_number(value, key, path, lineno))
    for key, d in coeff.items():
        if not d:
            continue
        absent = [i for i in range(1, 21) if i not in d]
        if absent:
            raise RpcError("missing coefficient", path=path, field=f"{key}_{absent[0]}")
        md[key] = " ".join(repr(d[i]) for i in range(1, 21))
    return rpc_from_gdal_metadata(md, path=path)


def parse_rpb(text: str, path: Union[str, os.PathLike[str], None] = None) -> RPC:
    """Parse a DigitalGlobe/GDAL ``.RPB`` keyword file."""
    inv = {v.lower(): k for k, v in _RPB_NAMES.items()}
    md = {}
    for m in re.finditer(r"(\w+)[ \t]*=[ \t]*(\([^)]*\)|[^;\n]*);", text):
        name = m.group(1).lower()
        if name in inv and inv[name] in md:
            raise RpcError("appears twice; expected once", path=path, field=m.group(1))
        if name in inv:
            md[inv[name]] = m.group(2).strip().strip("()").replace("\n", " ")
    return rpc_from_gdal_metadata(md, path=path)


def _xml_text(el, tag, path):
    node = el.find(tag)
    if node is None or node.text is None:
        raise RpcError("missing element", path=path, field=tag)
    return node.text


def _dimap_pixel_origin(val: ET.Element, profile: str, path: Any) -> tuple:
    """(row, col) of the centre of the top-left pixel in a DIMAP RPC's convention.

    DIMAP V2 (Pléiades 1A/1B, SPOT 6/7) counts from 1; DIMAP V3 (Pléiades Neo) from 0,
    which its ``ImagetoGround_Validity_Domain`` FIRST_ROW/FIRST_COL state (read there,
    as GDAL does since 3.5); a Neo file without that domain is taken as 0-based.
    """
    dom = val.find("ImagetoGround_Validity_Domain")
    if dom is not None:
        return tuple(
            _number(_xml_text(dom, key, path), key, path) for key in ("FIRST_ROW", "FIRST_COL")
        )
    if profile.upper().startswith("PNEO"):
        return 0.0, 0.0
    return 1.0, 1.0


def parse_rpc_xml(text: Union[str, bytes], path: Union[str, os.PathLike[str], None] = None) -> RPC:
    """Parse a vendor XML RPC: DIMAP (Pléiades, SPOT 6/7, Pléiades Neo) or DigitalGlobe
    (``<RPB>``).

    DIMAP V2's LINE_OFF/SAMP_OFF count from 1 (the centre of the top-left pixel is
    (1, 1)), Pléiades Neo's (DIMAP V3: ``GroundtoImage_Values``,
    ``ImagetoGround_Validity_Domain``) from 0; the origin is subtracted so that the
    result follows RPC00B's 0-based convention.  DIMAP's ERR_BIAS_ROW/ERR_BIAS_COL are in
    pixels (V2) while RPC00B's ERR_BIAS is in metres, so they are not copied: ERR_BIAS
    stays -1 (unknown).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RpcError(f"not valid XML: {exc}", path=path) from None
    profile = root.find("Metadata_Identification/METADATA_PROFILE")
    if root.find("Rational_Function_Model") is not None:
        glob = "Rational_Function_Model/Global_RFM"
        inv = root.find(f"{glob}/Inverse_Model")
        if inv is None:
            inv = root.find(f"{glob}/GroundtoImage_Values")  # DIMAP V3 (Pléiades Neo)
        val = root.find(f"{glob}/RFM_Validity")
        if inv is None or val is None:
            raise RpcError(
                "DIMAP RPC without Inverse_Model (or GroundtoImage_Values) and RFM_Validity",
                path=path,
                field="Global_RFM",
            )
        md = {}
        for key in COEFF_KEYS:
            md[key] = " ".join(_xml_text(inv, f"{key}_{i}", path) for i in range(1, 21))
        for key in _REQUIRED[:10]:
            md[key] = _xml_text(val, key, path)
        extra: dict[str, Any] = {}
        # DIMAP's ERR_BIAS_ROW/COL are pixels; RPC00B's ERR_BIAS is metres: not mixed,
        # ERR_BIAS/ERR_RAND stay -1 (unknown)
        dom = val.find("Direct_Model_Validity_Domain")
        if dom is None:
            dom = val.find("ImagetoGround_Validity_Domain")
        if dom is not None:
            try:
                first_r = _number(_xml_text(dom, "FIRST_ROW", path), "FIRST_ROW", path)
                last_r = _number(_xml_text(dom, "LAST_ROW", path), "LAST_ROW", path)
                first_c = _number(_xml_text(dom, "FIRST_COL", path), "FIRST_COL", path)
                last_c = _number(_xml_text(dom, "LAST_COL", path), "LAST_COL", path)
                extra["n_rows"] = int(round(last_r - first_r + 1))
                extra["n_cols"] = int(round(last_c - first_c + 1))
            except RpcError:
                pass
        prof = profile.text.strip() if profile is not None and profile.text else ""
        extra["sensor"] = prof or "DIMAP"
        row0, col0 = _dimap_pixel_origin(val, prof, path)
        md["LINE_OFF"] = repr(_number(md["LINE_OFF"], "LINE_OFF", path) - row0)
        md["SAMP_OFF"] = repr(_number(md["SAMP_OFF"], "SAMP_OFF", path) - col0)
        return rpc_from_gdal_metadata(md, path=path, **extra)
    rpb = root.find("RPB/IMAGE")
    if rpb is not None:
        tags = {
            "LINE_OFF": "LINEOFFSET",
            "SAMP_OFF": "SAMPOFFSET",
            "LAT_OFF": "LATOFFSET",
            "LONG_OFF": "LONGOFFSET",
            "HEIGHT_OFF": "HEIGHTOFFSET",
            "LINE_SCALE": "LINESCALE",
            "SAMP_SCALE": "SAMPSCALE",
            "LAT_SCALE": "LATSCALE",
            "LONG_SCALE": "LONGSCALE",
            "HEIGHT_SCALE": "HEIGHTSCALE",
            "ERR_BIAS": "ERRBIAS",
            "ERR_RAND": "ERRRAND",
            "LINE_NUM_COEFF": "LINENUMCOEFList/LINENUMCOEF",
            "LINE_DEN_COEFF": "LINEDENCOEFList/LINEDENCOEF",
            "SAMP_NUM_COEFF": "SAMPNUMCOEFList/SAMPNUMCOEF",
            "SAMP_DEN_COEFF": "SAMPDENCOEFList/SAMPDENCOEF",
        }
        md = {}
        for key, tag in tags.items():
            node = rpb.find(tag)
            if node is not None and node.text is not None:
                md[key] = node.text
        extra = {}
        sat = root.find("RPB/SATID")
        extra["sensor"] = sat.text if sat is not None and sat.text else "DigitalGlobe"
        nr, nc = root.find("IMD/NUMROWS"), root.find("IMD/NUMCOLUMNS")
        if nr is not None and nc is not None:
            try:
                extra["n_rows"], extra["n_cols"] = int(nr.text), int(nc.text)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                pass
        return rpc_from_gdal_metadata(md, path=path, **extra)
    raise RpcError(
        "unsupported XML: neither DIMAP <Rational_Function_Model> nor DigitalGlobe <RPB>", path=path
    )


def _is_text(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    try:
        head.decode("utf-8")
        return True
    except UnicodeDecodeError:
        try:
            head.decode("latin-1")
            return not head.startswith((b"II*\x00", b"MM\x00*"))
        except UnicodeDecodeError:
            return False


def read_rpc(path: Union[str, os.PathLike[str]]) -> RPC:
    """Read an RPC from a raster (GDAL RPC metadata, sidecars included), a ``_RPC.TXT``
    / IKONOS / Planet text file, an ``.RPB`` file, or a DIMAP / DigitalGlobe XML file.

    Raises
    ------
    RpcError
        One line naming the file and the missing/invalid key.

    Examples
    --------
    >>> import tempfile, os, pbsensor
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> d = tempfile.mkdtemp()
    >>> write_rpc(rpc, os.path.join(d, "scene_RPC.TXT"))
    >>> read_rpc(os.path.join(d, "scene_RPC.TXT")).samp_num == rpc.samp_num
    True
    """
    p = Path(path)
    if not p.exists():
        raise RpcError("no such file", path=p)
    if p.is_dir():
        raise RpcError("is a directory, expected an RPC file or a raster", path=p)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise RpcError(f"cannot read: {exc.strerror}", path=p) from None
    if _is_text(head):
        raw = p.read_bytes()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
        stripped = text.lstrip()
        if stripped.startswith("<"):
            return parse_rpc_xml(raw, path=p)
        if re.search(r"BEGIN_GROUP\s*=\s*IMAGE", text):
            return parse_rpb(text, path=p)
        if re.search(r"^\s*LINE_OFF\s*:", text, re.M):
            return parse_rpc_txt(text, path=p)
        raise RpcError(
            "not an RPC file (no LINE_OFF key, RPB group or RPC XML) and not a raster", path=p
        )
    return read_rpc_from_raster(p)


def read_rpc_from_raster(path: Union[str, os.PathLike[str]]) -> RPC:
    """The RPC of a raster GDAL can open (its RPC domain, ``.RPB`` or ``_RPC.TXT``);
    ``n_rows``/``n_cols`` are the raster's size."""
    md, (nx, ny) = _raster_rpc_metadata(path)
    if not md:
        raise RpcError(
            "raster has no RPC metadata (no RPC domain, .RPB or _RPC.TXT sidecar)", path=path
        )
    return rpc_from_gdal_metadata(md, path=path, n_rows=ny, n_cols=nx)


def _raster_rpc_metadata(path):
    try:
        # osgeo: optional (GDAL's bindings come from the system), only OGR/GDAL files need it
        from osgeo import gdal
    except ImportError:  # pragma: no cover - rasterio fallback
        gdal = None
    if gdal is not None:
        with _gdal_errors(gdal):
            try:
                ds = gdal.Open(str(path))
            except RuntimeError as exc:
                raise RpcError(f"cannot open raster: {_first_line(exc)}", path=path) from None
        if ds is None:
            raise RpcError("cannot open raster", path=path)
        md = ds.GetMetadata("RPC") or {}
        size = (ds.RasterXSize, ds.RasterYSize)
        ds = None
        return md, size
    # rasterio: optional extra [gis], only raster files need it
    import rasterio

    try:
        with rasterio.open(str(path)) as ds:
            rp = ds.rpcs
            size = (ds.width, ds.height)
    except rasterio.errors.RasterioIOError as exc:
        raise RpcError(f"cannot open raster: {_first_line(exc)}", path=path) from None
    return (rp.to_gdal() if rp is not None else {}), size


def raster_size(path):
    """(n_rows, n_cols) of a raster (raises :class:`RpcError` if it cannot be opened)."""
    _, (nx, ny) = _raster_rpc_metadata(path)
    return ny, nx


def _first_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


class _gdal_errors:
    """Temporarily make GDAL raise exceptions, restoring the previous mode."""

    def __init__(self, gdal):
        self.gdal = gdal

    def __enter__(self):
        self.prev = self.gdal.GetUseExceptions()
        self.gdal.UseExceptions()
        self.gdal.PushErrorHandler("CPLQuietErrorHandler")
        return self

    def __exit__(self, *exc):
        self.gdal.PopErrorHandler()
        if not self.prev:
            self.gdal.DontUseExceptions()
        return False


def write_rpc(rpc: RPC, path: Union[str, os.PathLike[str]], *, fmt: Optional[str] = None) -> None:
    """Write ``rpc`` as a sidecar: ``fmt="rpb"`` (default for ``.RPB``) or
    ``fmt="txt"`` (``_RPC.TXT``, default otherwise); atomic (temp file + rename).

    Examples
    --------
    >>> import tempfile, os, pbsensor
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> write_rpc(rpc, os.path.join(tempfile.mkdtemp(), "scene.RPB"))
    """
    p = Path(path)
    if fmt is None:
        fmt = "rpb" if p.suffix.lower() == ".rpb" else "txt"
    if fmt not in ("rpb", "txt"):
        raise ValueError(f"fmt must be 'rpb' or 'txt', got {fmt!r}")
    if not p.parent.exists():
        raise RpcError("output folder does not exist", path=p)
    write_atomic(p, format_rpb(rpc) if fmt == "rpb" else format_rpc_txt(rpc))


def rpc_sidecars(raster: Union[str, os.PathLike[str]]) -> list:
    """The RPC sidecars GDAL would read for ``raster`` instead of its own RPC metadata:
    existing ``<stem>.RPB`` and ``<stem>_RPC.TXT`` files beside it (any letter case,
    as GDAL finds them).

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> open(os.path.join(d, "img_rpc.txt"), "w").close()
    >>> [p.name for p in rpc_sidecars(os.path.join(d, "img.tif"))]
    ['img_rpc.txt']
    """
    p = Path(raster)
    folder = p.parent if str(p.parent) else Path(".")
    names = {f"{p.stem}.rpb".lower(), f"{p.stem}_rpc.txt".lower()}
    try:
        return sorted(q for q in folder.iterdir() if q.name.lower() in names)
    except OSError:
        return []


def check_rpc_target(
    raster: Union[str, os.PathLike[str]],
    *,
    n_rows: Optional[int] = None,
    n_cols: Optional[int] = None,
    replaced: Sequence[Union[str, os.PathLike[str]]] = (),
) -> None:
    """Check that an RPC can be attached to ``raster`` and will be the one GDAL reads:
    an existing GeoTIFF (the RPC goes into its RPC tag), of ``n_rows`` x ``n_cols``
    when given, writable (file and folder: it is rewritten through a temporary copy),
    with no ``.RPB`` / ``_RPC.TXT`` sidecar beside it (GDAL reads a sidecar in
    preference to the TIFF tag, so the attached RPC would be silently ignored) except
    those in ``replaced`` (sidecars about to be rewritten with the same RPC).

    Raises
    ------
    RpcError
        Naming the raster and what is wrong.

    Examples
    --------
    >>> import os, tempfile
    >>> check_rpc_target(os.path.join(tempfile.mkdtemp(), "none.tif"))
    Traceback (most recent call last):
    ...
    pbsensor.errors.RpcError: ...none.tif: no such raster
    """
    p = Path(raster)
    if not p.exists():
        raise RpcError("no such raster", path=p)
    if p.is_dir():
        raise RpcError("is a folder, expected a GeoTIFF", path=p)
    driver, (ny, nx) = _raster_driver_and_size(p)
    if driver != "GTiff":
        raise RpcError(
            f"is a {driver} raster: an RPC can be attached to a GeoTIFF only "
            f"(its RPC tag); write a sidecar instead ({p.stem}_RPC.TXT)",
            path=p,
        )
    if n_rows is not None and n_cols is not None and (ny, nx) != (n_rows, n_cols):
        raise RpcError(
            f"raster is {ny} rows x {nx} cols but the RPC describes "
            f"{n_rows} x {n_cols}; refusing to attach it",
            path=p,
        )
    folder = p.parent if str(p.parent) else Path(".")
    if not os.access(p, os.W_OK):
        raise RpcError("cannot write: the raster is read-only", path=p)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RpcError(
            f"cannot write: no permission to write in {str(folder)!r} (the "
            "raster is rewritten through a temporary copy)",
            path=p,
        )
    skip = {Path(q).resolve() for q in replaced}
    side = [q for q in rpc_sidecars(p) if q.resolve() not in skip]
    if side:
        raise RpcError(
            f"the sidecar {side[0].name} beside it holds an RPC that GDAL reads "
            "instead of the one written into the GeoTIFF; remove it, or write "
            "the new RPC into that sidecar instead of the GeoTIFF",
            path=p,
        )


def _raster_driver_and_size(path):
    try:
        # osgeo: optional (GDAL's bindings come from the system), only OGR/GDAL files need it
        from osgeo import gdal
    except ImportError:  # pragma: no cover - rasterio fallback
        # rasterio: optional extra [gis], only raster files need it
        import rasterio

        try:
            with rasterio.open(str(path)) as ds:
                return ds.driver, (ds.height, ds.width)
        except rasterio.errors.RasterioIOError as exc:
            raise RpcError(f"cannot open raster: {_first_line(exc)}", path=path) from None
    with _gdal_errors(gdal):
        try:
            ds = gdal.Open(str(path))
        except RuntimeError as exc:
            raise RpcError(f"cannot open raster: {_first_line(exc)}", path=path) from None
    if ds is None:
        raise RpcError("cannot open raster", path=path)
    out = ds.GetDriver().ShortName, (ds.RasterYSize, ds.RasterXSize)
    ds = None
    return out


def write_rpc_into_raster(
    rpc: RPC, raster: Union[str, os.PathLike[str]], *, check_size: bool = True
) -> None:
    """Attach ``rpc`` to an existing GeoTIFF's GDAL RPC metadata (its RPC tag).

    The raster is checked first (:func:`check_rpc_target`: a writable GeoTIFF of the
    RPC's size, no ``.RPB``/``_RPC.TXT`` sidecar that GDAL would read instead), then
    copied to a temporary file beside it, updated there with GDAL and renamed over the
    original, so a failure leaves the original untouched.

    Notes
    -----
    The TIFF RPC tag holds ERR_BIAS, ERR_RAND, the offsets, scales and coefficients
    only: MIN/MAX_LONG/LAT (the validity domain) are not kept, and GDAL does not read
    them from a ``.aux.xml`` either while the tag exists (nor from its ``_RPC.TXT`` /
    ``.RPB`` sidecars, whose formats lack them).

    Examples
    --------
    >>> import os, tempfile, numpy as np, rasterio, pbsensor
    >>> scene = pbsensor.load_scene("demo")
    >>> rpc, _ = pbsensor.fit_rpc(scene)
    >>> p = os.path.join(tempfile.mkdtemp(), "img.tif")
    >>> with rasterio.open(p, "w", driver="GTiff", width=scene.n_cols,
    ...                    height=scene.n_rows, count=1, dtype="uint8",
    ...                    tiled=True, sparse_ok=True) as ds:
    ...     pass
    >>> write_rpc_into_raster(rpc, p)
    >>> read_rpc(p).line_num == rpc.line_num
    True
    """
    p = Path(raster)
    check_rpc_target(
        p, n_rows=rpc.n_rows if check_size else None, n_cols=rpc.n_cols if check_size else None
    )
    with atomic_path(p) as tmp:
        copy_with_rpc(rpc, p, tmp)


def copy_with_rpc(
    rpc: RPC, raster: Union[str, os.PathLike[str]], tmp: Union[str, os.PathLike[str]]
) -> None:
    """Copy ``raster`` to ``tmp`` and set ``rpc`` as its RPC metadata there (errors
    name ``raster``, not the temporary file); the caller renames ``tmp`` (see
    :func:`pbsensor.io.atomic.atomic_path`)."""
    try:
        shutil.copyfile(raster, tmp)
    except OSError as exc:
        raise RpcError(f"cannot copy the raster: {exc.strerror or exc}", path=raster) from None
    _set_rpc_metadata(tmp, rpc_to_gdal_metadata(rpc), shown=raster)


def _set_rpc_metadata(path, md, shown=None):
    shown = path if shown is None else shown
    try:
        # osgeo: optional (GDAL's bindings come from the system), only OGR/GDAL files need it
        from osgeo import gdal
    except ImportError:  # pragma: no cover - rasterio fallback
        # rasterio: optional extra [gis], only raster files need it
        import rasterio
        from rasterio.rpc import RPC as RioRPC

        with rasterio.open(path, "r+") as ds:
            ds.rpcs = RioRPC.from_gdal(md)
        return
    with _gdal_errors(gdal):
        try:
            ds = gdal.Open(str(path), gdal.GA_Update)
            ds.SetMetadata(md, "RPC")
            ds.FlushCache()
            ds = None
        except RuntimeError as exc:
            raise RpcError(f"cannot write RPC metadata: {_first_line(exc)}", path=shown) from None
