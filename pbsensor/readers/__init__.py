"""Vendor product metadata readers: a Level-1 product's metadata → a physical model.

A reader turns a product's metadata file into a :class:`~pbsensor.sensor.scene.Scene`
whose model is a :class:`~pbsensor.sensor.product_model.ProductModel`:

* ``worldview`` — Maxar/DigitalGlobe ISD: one ``.XML`` (IMD, EPH, ATT, GEO …) or the
  separate ``.IMD/.EPH/.ATT/.GEO`` files (:func:`read_worldview`);
* ``dimap_v2`` — Airbus DIMAP V2 sensor products ``DIM_*.XML``: SPOT 6/7
  (``S6_SENSOR``, ``S7_SENSOR``), Pléiades 1A/1B (``PHR_SENSOR``), Pléiades Neo
  (``PNEO_SENSOR``) (:func:`read_dimap_v2`);
* ``dimap_v1`` — SPOT 1–5 DIMAP v1 ``METADATA.DIM``, level 1A (``SPOTSCENE_1A``,
  ``SPOTSEGMENT_1A``) (:func:`read_dimap_v1`).

:func:`detect_product` recognises the format by the file's content (its root element,
``METADATA_FORMAT`` and ``METADATA_PROFILE``), never by its name, reading only the
head of the file; :func:`read_product` dispatches to the reader.  Every bad or
unsupported product raises one :class:`~pbsensor.errors.ProductError` naming the file
and the XML element.

This package sits between :mod:`pbsensor.sensor` and :mod:`pbsensor.io`: a reader
builds a model from the sensor, platform, attitude and geodesy layers;
:mod:`pbsensor.io` calls the readers (so that ``load_scene`` takes a product), never
the reverse.
"""

from __future__ import annotations

import os
from typing import Any, Optional
from xml.parsers import expat

from ..errors import ProductError
from ..sensor.scene import Scene
from ._xml import PathLike, read_head
from .dimap_v1 import read_dimap_v1
from .dimap_v2 import PROFILE_PREFIXES, read_dimap_v2
from .worldview import detect as _is_worldview_head
from .worldview import read_worldview

__all__ = [
    "PRODUCT_FORMATS",
    "detect_product",
    "read_product",
    "read_worldview",
    "read_dimap_v2",
    "read_dimap_v1",
]

PRODUCT_FORMATS = ("worldview", "dimap_v2", "dimap_v1")
"""The values :func:`detect_product` returns (besides None)."""

SUPPORTED = (
    "supported product metadata files are: Maxar/DigitalGlobe WorldView ISD "
    "(.XML with IMD/EPH/ATT/GEO, or the .IMD text file), Airbus DIMAP V2 sensor "
    "products (SPOT 6/7, Pléiades 1A/1B, Pléiades Neo DIM_*.XML) and SPOT 1-5 "
    "DIMAP v1 level 1A/1B (METADATA.DIM)"
)

_HEAD_BYTES = 65536


def _scan_head(head: bytes) -> dict:
    """Root tag and the DIMAP identification fields found in the head of a file (a
    document type declaration or entity stops the scan: such files are not products)."""
    info: dict = {"root": None, "format": None, "format_version": None, "profile": None}
    text: list = []

    def start(tag, attrs):
        tag = tag.rsplit(":", 1)[-1]
        if info["root"] is None:
            info["root"] = tag
        text.clear()
        if tag == "METADATA_FORMAT" and info["format_version"] is None:
            info["format_version"] = attrs.get("version")

    def end(tag):
        tag = tag.rsplit(":", 1)[-1]
        if tag == "METADATA_FORMAT" and info["format"] is None:
            info["format"] = "".join(text).strip()
        elif tag == "METADATA_PROFILE" and info["profile"] is None:
            info["profile"] = "".join(text).strip()
        text.clear()

    def refuse(*_args):
        raise ValueError("document type declaration")

    parser = expat.ParserCreate()
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text.append
    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        parser.Parse(head, False)
    except ValueError:
        return {"root": None, "format": None, "format_version": None, "profile": None}
    except expat.ExpatError:
        pass  # a head that is not XML, or XML cut mid-element: what was read stands
    return info


def detect_product(path: PathLike) -> Optional[str]:
    """The product format of a metadata file by its content, or None.

    Returns ``"worldview"`` (ISD XML root ``isd``, or the separate ``.IMD``/``.EPH``/…
    text files as :func:`pbsensor.readers.worldview.detect` recognises them),
    ``"dimap_v2"`` (``Dimap_Document`` with ``METADATA_FORMAT`` version 2.x — 3.x for
    Pléiades Neo — or an
    Airbus V2 profile: S6/S7/PHR/PNEO), ``"dimap_v1"`` (``METADATA_FORMAT`` version 1.x,
    SPOT 1–5 profiles) or None.  Only the first 64 KiB are read; ortho or other
    unsupported DIMAP profiles are still detected (the reader then explains why it
    refuses them).  A file that cannot be read gives None.
    """
    try:
        if not os.path.isfile(path):
            return None
        head = read_head(path, _HEAD_BYTES)
    except OSError:
        return None
    info = _scan_head(head)
    root = info["root"]
    if root == "isd" or (root is None and _is_worldview_head(head)):
        return "worldview"  # the ISD XML, or the separate .IMD/.EPH/... text files
    if root not in ("Dimap_Document", "DIMAP_Document"):
        return None
    fmt = (info["format"] or "").upper()
    if fmt and fmt != "DIMAP":
        return None
    version = (info["format_version"] or "").strip()
    if version.startswith(("2", "3")):  # Pléiades Neo files say 3.x
        return "dimap_v2"
    if version.startswith("1"):
        return "dimap_v1"
    profile = (info["profile"] or "").upper()
    if profile.startswith(PROFILE_PREFIXES):
        return "dimap_v2"
    if profile.startswith("SPOT"):
        return "dimap_v1"
    return None


def read_product(path: PathLike, **options: Any) -> Scene:
    """Read a product metadata file into a :class:`~pbsensor.sensor.scene.Scene`.

    ``options`` go to the format's reader (for example ``aberration=False`` for
    WorldView, ``band="P"`` for a DIMAP V2 file with several bands).

    Raises
    ------
    ProductError
        The file is not a supported product, or the reader refuses it.
    """
    kind = detect_product(path)
    if kind is None:
        if not os.path.isfile(path):
            raise ProductError("no such file", path=os.fspath(path))
        raise ProductError(f"not a recognised product metadata file; {SUPPORTED}", path=path)
    reader = {
        "worldview": read_worldview,
        "dimap_v2": read_dimap_v2,
        "dimap_v1": read_dimap_v1,
    }[kind]
    return reader(path, **options)
