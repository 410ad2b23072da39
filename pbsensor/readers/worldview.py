"""Maxar / DigitalGlobe (WorldView-1/2/3/4, GeoEye-1, QuickBird) Level-1B ISD reader.

Two forms hold the same fields:

* one ISD ``.XML`` with the blocks ``IMD``, ``EPH``, ``ATT``, ``GEO``, ``RPB`` (and
  ``TIL``) under ``<isd>``;
* separate ``.IMD``, ``.EPH``, ``.ATT``, ``.GEO``, ``.RPB`` text files next to each other
  (same stem), in the ``key = value;`` / ``BEGIN_GROUP = NAME`` syntax; keys are the
  XML element names in another case (``TLCTime``, ``ephemList``), lists are
  parenthesised (``TLCList = ((0, 0.0), (21756, 1.0878));``).  They are turned into
  the XML's element tree, so both forms are read by the same code and every error names
  the file and the element path.

Model (``../shared/real_products.md``):

* ``EPH``: sample ``i`` (``EPHEMLIST`` index, 1-based) at ``STARTTIME + (i - 1)
  TIMEINTERVAL``: ECEF position, velocity — Lagrange, 8 points, clamped windows;
* ``ATT``: the same grid, ``q1 q2 q3 q4`` with **q4 the scalar**, body -> ECEF;
* ``GEO``: :class:`~pbsensor.sensor.line_of_sight.DetectorArrayCamera` (PD, detector
  origin, rotation, pitch, camera -> body quaternion QCS, perspective centre);
  ``OPTICAL_DISTORTION`` ``POLYORDER`` must be -1 or 0 (no distortion);
* ``IMD/IMAGE``: line times from ``TLCTIME`` and the ``TLCLIST`` (line, seconds)
  pairs, piecewise linear with the end slopes extended; one pair: slope
  ``±1 / AVGLINERATE`` (``SCANDIRECTION`` Reverse: minus).  Reverse scans have
  decreasing TLC seconds; the model takes any monotone timing.  ``FIRSTLINETIME`` must
  agree with the TLC time of line 0 (to a tenth of a line);
* lines/samples are 0-based, integer = pixel centre, as in the RPB;
* velocity aberration and atmospheric refraction are applied by default (the vendor's
  model uses them; ``aberration=False`` / ``refraction=False`` switch them off).

The scene's time axis starts at ``TLCTIME`` (``epoch_utc``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Dict, List, Optional
from xml.etree.ElementTree import Element, SubElement

import numpy as np

from ..attitude.quaternion import QuaternionAttitude
from ..errors import EphemerisError, ProductError
from ..geodesy.wgs84 import WGS84Earth
from ..platforms.ephemeris import StateVectorEphemeris
from ..sensor.corrections import RayCorrections
from ..sensor.line_of_sight import DetectorArrayCamera
from ..sensor.line_timing import AffineLineTiming, PiecewiseLineTiming
from ..sensor.product_model import ProductModel
from ..sensor.rpc import RPC
from ..sensor.scene import Scene
from ._xml import MAX_XML_BYTES, Node, format_utc_ns, parse_xml, read_head, seconds_between

__all__ = ["read_worldview", "read_worldview_rpc", "detect", "read_worldview_blocks"]

_BLOCKS = ("IMD", "EPH", "ATT", "GEO", "RPB")
_SEPARATE = (".IMD", ".EPH", ".ATT", ".GEO", ".RPB", ".TIL")


# ---------------------------------------------------------------------- detection
def detect(head: bytes) -> bool:
    """True if the first bytes of a file look like a WorldView ISD (XML or text)."""
    text = head.decode("latin-1", "replace")
    if "<isd" in text and ("<IMD" in text or "<EPH" in text or "<ATT" in text):
        return True
    # separate-file form: the IMD starts with version/generationTime and groups
    return bool(
        re.search(r"(?im)^\s*(BEGIN_GROUP\s*=\s*(IMAGE_|BAND_)|satId\s*=|ephemList|attList)", text)
        and re.search(r"(?i)(generationTime|startTime|TLCTime|satId)\s*=", text)
    )


# ---------------------------------------------------------------------- text form
_TOKEN = re.compile(r'\s*("(?:[^"]*)"|\(|\)|,|;|=|[^\s(),;="]+)')


def _odl_tokens(text, path):
    pos = 0
    out = []
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            if text[pos:].strip() == "":
                break
            raise ProductError(f"cannot read the text near {text[pos : pos + 30]!r}", path=path)
        out.append(m.group(1))
        pos = m.end()
    return out


def _odl_value(tokens, k, path, key):
    """Parse a value starting at tokens[k]: a scalar or a (nested) list."""
    if k >= len(tokens):
        raise ProductError("value missing at the end of the file", path=path, field=key)
    t = tokens[k]
    if t != "(":
        return t.strip('"'), k + 1
    items: list = []
    k += 1
    while True:
        if k >= len(tokens):
            raise ProductError("unclosed '(' in a list", path=path, field=key)
        if tokens[k] == ")":
            return items, k + 1
        if tokens[k] == ",":
            k += 1
            continue
        v, k = _odl_value(tokens, k, path, key)
        items.append(v)


def _odl_tree(text: str, root_tag: str, path: str) -> Element:
    """The element tree of a separate-file block (tags as in the ISD XML)."""
    tokens = _odl_tokens(text, path)
    root = Element(root_tag)
    stack = [root]
    k = 0
    while k < len(tokens):
        key = tokens[k]
        if key == ";":
            k += 1
            continue
        if key.upper() == "END":
            break
        if k + 1 >= len(tokens) or tokens[k + 1] != "=":
            raise ProductError(f"expected 'key = value;' at {key!r}", path=path)
        value, k = _odl_value(tokens, k + 2, path, key)
        if key.upper() == "BEGIN_GROUP":
            stack.append(SubElement(stack[-1], str(value).upper()))
        elif key.upper() == "END_GROUP":
            if len(stack) == 1:
                raise ProductError(f"END_GROUP {value} without BEGIN_GROUP", path=path)
            stack.pop()
        else:
            tag = key.upper()
            if isinstance(value, list):
                holder = SubElement(stack[-1], tag + "List")
                nested = value and all(isinstance(v, list) for v in value)
                for item in value if nested else [value]:
                    SubElement(holder, tag).text = " ".join(str(v) for v in _flat(item))
            else:
                SubElement(stack[-1], tag).text = value
    return root


def _flat(v):
    if isinstance(v, list):
        for x in v:
            yield from _flat(x)
    else:
        yield v


def _sibling(path: Path, ext: str) -> Optional[Path]:
    for cand in (path.with_suffix(ext), path.with_suffix(ext.lower())):
        if cand.is_file():
            return cand
    return None


def read_worldview_blocks(
    path: Any, required: tuple = ("IMD", "EPH", "ATT", "GEO")
) -> Dict[str, Node]:
    """The ISD blocks (``IMD``, ``EPH``, ``ATT``, ``GEO``, ``RPB``) as nodes, from
    the XML or from the separate files next to ``path``; a missing block of
    ``required`` is an error, others are left out."""
    p = Path(os.fspath(path))
    try:
        head = read_head(p, 512)
    except OSError as exc:
        raise ProductError(f"cannot read the file: {exc.strerror or exc}", path=str(p)) from None
    if head.lstrip().startswith(b"<"):
        root = parse_xml(p)
        if root.tag != "isd":
            raise root.error("not a WorldView ISD document (root element isd expected)")
        blocks = {}
        for name in _BLOCKS:
            node = root.find(name)
            if node is None:
                if name in required:
                    raise root.error(f"missing block {name}", name)
                continue
            blocks[name] = node
        return blocks
    blocks = {}
    for name in _BLOCKS:
        f = _sibling(p, "." + name)
        if f is None and name not in required:
            continue
        if f is None:
            raise ProductError(
                f"missing the .{name} file of the separate-file product next to it",
                path=str(p),
                field=name,
            )
        if f.stat().st_size > MAX_XML_BYTES:
            raise ProductError("file too large for product metadata", path=str(f))
        text = f.read_text(encoding="latin-1")
        blocks[name] = Node(_odl_tree(text, name, str(f)), name, str(f))
    return blocks


# ---------------------------------------------------------------------- model
def _rows_of(node: Node, tag: str, count: int, width: int) -> np.ndarray:
    """The ``count`` lists ``tag`` under ``tagList``, each with at least ``width``
    numbers, as a ``(count, width)`` array."""
    holder = node.child(tag + "List")
    items = holder.children(tag)
    if len(items) != count:
        raise holder.error(f"{len(items)} {tag} entries but the count says {count}")
    out = np.empty((count, width))
    for k, it in enumerate(items):
        v = it.numbers()
        if v.size < width:
            raise it.error(f"{v.size} values, expected at least {width}")
        out[k] = v[:width]
    return out


def _image_node(imd: Node) -> Node:
    node = imd.find("IMAGE")
    if node is None:
        for e in imd.element:
            if e.tag.startswith("IMAGE_"):
                return Node(e, f"{imd.path}/{e.tag}", imd.file)
        raise imd.error("missing element", "IMAGE")
    return node


def _sampled(block: Node, list_tag: str, width: int, epoch_ns: int) -> tuple:
    n = block.integer("NUMPOINTS")
    if n < 2:
        raise block.error(f"NUMPOINTS is {n}, at least 2 samples needed", "NUMPOINTS")
    dt = block.number("TIMEINTERVAL")
    if not dt > 0:
        raise block.error("TIMEINTERVAL must be positive", "TIMEINTERVAL")
    start = seconds_between(block.utc_ns("STARTTIME"), epoch_ns)
    rows = _rows_of(block, list_tag, n, width)
    idx = rows[:, 0]
    if np.any(np.diff(idx) <= 0):
        k = int(np.argmax(np.diff(idx) <= 0)) + 1
        raise block.error(
            f"sample indices must increase (entry {k + 1} has index {idx[k]:g})",
            f"{list_tag}List/{list_tag}[{k + 1}]",
        )
    t = start + (idx - 1.0) * dt
    return t, rows[:, 1:]


def _timing(image: Node, epoch_ns: int) -> Any:
    tlc_s = seconds_between(image.utc_ns("TLCTIME"), epoch_ns)
    n = image.integer("NUMTLC")
    pairs = _rows_of(image, "TLCLIST", n, 2)
    reverse = image.find("SCANDIRECTION") is not None and image.text(
        "SCANDIRECTION"
    ).lower().startswith("rev")
    rate = image.number("AVGLINERATE") if image.has("AVGLINERATE") else None
    if n == 1:
        if rate is None or not rate > 0:
            raise image.error("one TLC pair needs a positive AVGLINERATE", "AVGLINERATE")
        period = (-1.0 if reverse else 1.0) / rate
        timing: Any = AffineLineTiming(tlc_s + pairs[0, 1] - pairs[0, 0] * period, period)
    else:
        try:
            timing = PiecewiseLineTiming(tuple(pairs[:, 0]), tuple(tlc_s + pairs[:, 1]))
        except ValueError as exc:
            raise image.error(str(exc), "TLCLISTList") from None
    if image.has("FIRSTLINETIME"):
        first = seconds_between(image.utc_ns("FIRSTLINETIME"), epoch_ns)
        tol = 0.1 / rate if rate else 1e-5
        t0 = float(timing.time_s(0.0))
        if abs(first - t0) > tol:
            raise image.error(
                f"FIRSTLINETIME is {first:.6f} s after TLCTIME but the TLC list gives "
                f"{t0:.6f} s for line 0",
                "FIRSTLINETIME",
            )
    return timing


def _camera(geo: Node, band: str, n_cols: int) -> DetectorArrayCamera:
    dist = geo.child("OPTICAL_DISTORTION")
    order = dist.integer("POLYORDER")
    if order > 0:
        raise dist.error(
            f"POLYORDER {order}: optical distortion polynomials are not supported "
            "(only -1 or 0, no distortion)",
            "POLYORDER",
        )
    pd = geo.child("PRINCIPAL_DISTANCE").number("PD")
    cam = geo.child("CAMERA_ATTITUDE")
    q = [cam.number(f"QCS{k}") for k in (1, 2, 3, 4)]
    pc_node = geo.find("PERSPECTIVE_CENTER")
    pc = (
        (0.0, 0.0, 0.0) if pc_node is None else tuple(pc_node.number(c) for c in ("CX", "CY", "CZ"))
    )
    mount = geo.child("DETECTOR_MOUNTING")
    bnode = mount.find(f"BAND_{band}")
    if bnode is None:
        bands = [e for e in mount.element if e.tag.startswith("BAND_")]
        if len(bands) != 1:
            raise mount.error(f"no detector mounting for band {band}", f"BAND_{band}")
        bnode = Node(bands[0], f"{mount.path}/{bands[0].tag}", mount.file)
    arrays = bnode.children("DETECTOR_ARRAY")
    if not arrays:
        raise bnode.error("missing element", "DETECTOR_ARRAY")
    arr = arrays[0]
    try:
        return DetectorArrayCamera(
            n_cols,
            pd,
            arr.number("DETORIGINX"),
            arr.number("DETORIGINY"),
            arr.number("DETROTANGLE"),
            arr.number("DETPITCH"),
            (q[3], q[0], q[1], q[2]),
            pc,  # type: ignore[arg-type]
        )
    except ValueError as exc:
        raise arr.error(str(exc)) from None


def _imd_size(imd: Node) -> tuple:
    n_rows = imd.integer("NUMROWS")
    n_cols = imd.integer("NUMCOLUMNS")
    if n_rows < 1 or n_cols < 1:
        raise imd.error(f"image size {n_rows} x {n_cols} is empty", "NUMROWS")
    return n_rows, n_cols


def read_worldview(path: Any, *, aberration: bool = True, refraction: bool = True) -> Scene:
    """The :class:`Scene` (a :class:`ProductModel`) of a WorldView ISD product.

    Parameters
    ----------
    path : path
        The ISD ``.XML``, or one of the separate ``.IMD``/``.EPH``/... files.
    aberration, refraction : bool
        Apply the velocity aberration / atmospheric refraction corrections (both on:
        the vendor's model uses them).

    Raises
    ------
    ProductError
        Missing block or element, inconsistent counts, unsupported distortion,
        non-monotonic times, non-finite numbers (naming the file and the element).
    """
    blocks = read_worldview_blocks(path)
    imd, eph, att, geo = blocks["IMD"], blocks["EPH"], blocks["ATT"], blocks["GEO"]
    image = _image_node(imd)
    n_rows, n_cols = _imd_size(imd)
    epoch_ns = image.utc_ns("TLCTIME")
    timing = _timing(image, epoch_ns)
    te, pv = _sampled(eph, "EPHEMLIST", 7, epoch_ns)
    ta, q = _sampled(att, "ATTLIST", 5, epoch_ns)
    try:
        platform = StateVectorEphemeris(
            tuple(te),
            tuple(map(tuple, pv[:, 0:3])),
            tuple(map(tuple, pv[:, 3:6])),
            method="lagrange",
        )
    except EphemerisError as exc:
        raise eph.error(exc.message, "EPHEMLISTList") from None
    try:
        attitude = QuaternionAttitude(tuple(ta), tuple(map(tuple, q[:, [3, 0, 1, 2]])))
    except ValueError as exc:
        raise att.error(str(exc), "ATTLISTList") from None
    band = imd.text("BANDID") if imd.has("BANDID") else "P"
    camera = _camera(geo, band, n_cols)
    sat = image.text("SATID") if image.has("SATID") else "WorldView"
    name = Path(os.fspath(path)).stem
    model = ProductModel(
        camera=camera,
        platform=platform,
        attitude=attitude,
        timing=timing,
        n_rows=n_rows,
        earth=WGS84Earth(),
        corrections=RayCorrections(aberration, refraction),
        epoch_utc=format_utc_ns(epoch_ns),
        name=f"{sat} {name}",
    )
    t = timing.time_s(np.array([-0.5, n_rows - 0.5]))
    t0 = float(min(t))
    return Scene(
        model=model,
        name=name,
        start_time=format_utc_ns(epoch_ns + int(round(t0 * 1e9))),
        duration_s=float(abs(t[1] - t[0])),
        sensor=sat,
    )


_RPB_FIELDS = {
    "line_off": "LINEOFFSET",
    "samp_off": "SAMPOFFSET",
    "lat_off": "LATOFFSET",
    "long_off": "LONGOFFSET",
    "height_off": "HEIGHTOFFSET",
    "line_scale": "LINESCALE",
    "samp_scale": "SAMPSCALE",
    "lat_scale": "LATSCALE",
    "long_scale": "LONGSCALE",
    "height_scale": "HEIGHTSCALE",
}
_RPB_COEFS = {
    "line_num": "LINENUMCOEF",
    "line_den": "LINEDENCOEF",
    "samp_num": "SAMPNUMCOEF",
    "samp_den": "SAMPDENCOEF",
}


def read_worldview_rpc(path: Any) -> RPC:
    """The vendor RPC (``RPB`` block) of a WorldView product, 0-based lines/samples."""
    blocks = read_worldview_blocks(path, required=("IMD", "RPB"))
    rpb = blocks["RPB"]
    img = rpb.child("IMAGE")
    kw: dict = {k: img.number(v) for k, v in _RPB_FIELDS.items()}
    for k, tag in _RPB_COEFS.items():
        holder = img.child(tag + "List")
        items: List[Node] = holder.children(tag)
        if not items:
            raise holder.error("missing element", tag)
        vals = np.concatenate([it.numbers() for it in items])
        if vals.size != 20:
            raise holder.error(f"{vals.size} coefficients, expected 20")
        kw[k] = tuple(float(v) for v in vals)
    for k, tag in (("err_bias", "ERRBIAS"), ("err_rand", "ERRRAND")):
        if img.has(tag):
            kw[k] = img.number(tag)
    try:
        n_rows, n_cols = _imd_size(blocks["IMD"])
        kw["n_rows"], kw["n_cols"] = n_rows, n_cols
    except ProductError:
        pass
    sat = rpb.text("SATID") if rpb.has("SATID") else "WorldView"
    try:
        return RPC(sensor=f"{sat} RPB", **kw)
    except (ValueError, ProductError) as exc:
        raise img.error(str(exc)) from None
