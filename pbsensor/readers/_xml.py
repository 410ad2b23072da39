"""Shared helpers of the product readers: safe XML, strict numbers, UTC times.

* :func:`parse_xml` reads a file of at most ``max_bytes`` with expat and refuses any
  document type declaration (so no entity, internal or external, is ever expanded:
  no "billion laughs", no file or network access).  Namespace prefixes are dropped
  from the tags (``dim:Point`` is ``Point``).
* :class:`Node` wraps an element with its file and its path from the root
  (``Dimap_Document/Geometric_Data/.../Point[3]/TIME``); every lookup or conversion
  that fails raises one :class:`~pbsensor.errors.ProductError` naming the file and
  that path.
* Numbers are plain decimal literals only (``-12``, ``3.5``, ``.5e-3``): empty text,
  ``NaN``, ``inf``, hexadecimal, ``1_000``, non-ASCII digits and values that overflow
  a double (``1e999``) are refused.
* Times are UTC ISO 8601 strings (``2018-09-15T18:19:26.678361Z``, with or without
  ``Z`` or a ``+00:00`` offset, up to 9 fractional digits) turned into integer
  nanoseconds since 1970, so that differences keep sub-microsecond precision;
  :func:`seconds_between` gives seconds relative to an epoch.
"""

from __future__ import annotations

import datetime as _dt
import os
import re
from contextlib import contextmanager
from typing import (
    Any,
    Callable,
    Iterable,
    Iterator,
    List,
    Optional,
    Sequence,
    Tuple,
    Union,
    cast,
)
from xml.etree.ElementTree import Element, TreeBuilder
from xml.parsers import expat

import numpy as np
from numpy.typing import ArrayLike

from ..errors import EphemerisError, ProductError
from ..platforms.ephemeris import StateVectorEphemeris

__all__ = [
    "as_product_error",
    "floats_tuple",
    "MAX_XML_BYTES",
    "Node",
    "parse_xml",
    "read_head",
    "parse_number",
    "parse_utc_ns",
    "parse_utc",
    "format_utc_ns",
    "seconds_between",
    "column",
    "times_ns",
    "check_increasing",
    "extend_samples",
    "ephemeris_covering",
]

PathLike = Union[str, "os.PathLike[str]"]
"""A file path argument."""

MAX_XML_BYTES = 256 * 1024 * 1024
"""Largest metadata file read (bytes).  Real DIMAP / ISD files are a few MB; a full
SPOT 5 ``METADATA.DIM`` lists 12 000 detectors and stays far below this."""

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_UTC = re.compile(
    r"([0-9]{4})-([0-9]{2})-([0-9]{2})[T ]([0-9]{2}):([0-9]{2}):([0-9]{2})"
    r"(?:\.([0-9]+))?(Z|[+-]00:?00)?",
    re.ASCII,
)
_EPOCH = _dt.datetime(1970, 1, 1)


# ---------------------------------------------------------------------- parsing
def _local(tag: str) -> str:
    return tag.rsplit(":", 1)[-1]


def read_head(path: PathLike, n_bytes: int = 4096) -> bytes:
    """The first ``n_bytes`` of a file (for cheap format detection)."""
    with open(path, "rb") as f:
        return f.read(n_bytes)


def parse_xml(path: PathLike, *, max_bytes: int = MAX_XML_BYTES) -> "Node":
    """Parse an XML file safely and return its root :class:`Node`.

    Raises
    ------
    ProductError
        The file is missing, larger than ``max_bytes``, not well-formed XML, or
        declares a document type (DTD, entities).
    """
    path = os.fspath(path)
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise ProductError(f"cannot read the file: {exc.strerror or exc}", path=path) from None
    if size > max_bytes:
        raise ProductError(
            f"file is {size} bytes, larger than the {max_bytes} bytes a product "
            "metadata file may have",
            path=path,
        )
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise ProductError(f"cannot read the file: {exc.strerror or exc}", path=path) from None
    if len(data) > max_bytes:
        raise ProductError(f"file is larger than {max_bytes} bytes", path=path)

    builder = TreeBuilder()
    parser = expat.ParserCreate()
    parser.buffer_text = True

    def refuse_doctype(*_args: Any) -> None:
        raise ProductError(
            "not a plain XML document: a document type declaration (DTD or entities) "
            "is not allowed",
            path=path,
        )

    def refuse_entity(*_args: Any) -> int:
        raise ProductError("not a plain XML document: external entities are not allowed", path=path)

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_doctype
    parser.ExternalEntityRefHandler = refuse_entity
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartElementHandler = lambda tag, attrs: builder.start(_local(tag), attrs)
    parser.EndElementHandler = lambda tag: builder.end(_local(tag))
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
        root = builder.close()
    except expat.ExpatError as exc:
        raise ProductError(
            f"not well-formed XML: {expat.ErrorString(exc.code)} "
            f"at line {exc.lineno}, column {exc.offset}",
            path=path,
        ) from None
    except AssertionError:  # TreeBuilder.close on an empty document
        raise ProductError("not well-formed XML: no element found", path=path) from None
    return Node(root, root.tag, path)


# ---------------------------------------------------------------------- numbers
def parse_number(text: Optional[str]) -> float:
    """A finite float from a plain decimal literal, else ``ValueError``."""
    s = "" if text is None else text.strip()
    if not s:
        raise ValueError("empty value, expected a number")
    if not _NUMBER.fullmatch(s):
        raise ValueError(f"{s!r} is not a plain decimal number")
    x = float(s)
    if not np.isfinite(x):
        raise ValueError(f"{s!r} overflows a double-precision number")
    return x


def _parse_integer(text: Optional[str]) -> int:
    s = "" if text is None else text.strip()
    if not s:
        raise ValueError("empty value, expected an integer")
    if not _INTEGER.fullmatch(s):
        raise ValueError(f"{s!r} is not an integer")
    return int(s)


# ---------------------------------------------------------------------- times
def parse_utc_ns(text: Optional[str]) -> int:
    """Integer nanoseconds since 1970-01-01T00:00:00 UTC of an ISO 8601 UTC time.

    Accepts ``YYYY-MM-DDThh:mm:ss[.f…][Z|+00:00]`` (fraction rounded to the
    nanosecond); anything else raises ``ValueError``.

    >>> parse_utc_ns("1970-01-01T00:00:01.0000005Z")
    1000000500
    >>> parse_utc_ns("2018-09-15T18:19:26.678361Z") - parse_utc_ns("2018-09-15T18:19:26.678360")
    1000
    """
    s = "" if text is None else text.strip()
    m = _UTC.fullmatch(s)
    if m is None:
        raise ValueError(f"{s!r} is not a UTC time YYYY-MM-DDThh:mm:ss[.ffffff][Z]")
    y, mo, d, hh, mm, ss = (int(g) for g in m.groups()[:6])
    try:
        whole = _dt.datetime(y, mo, d, hh, mm, ss)
    except ValueError as exc:
        raise ValueError(f"{s!r} is not a valid UTC time: {exc}") from None
    frac = m.group(7) or ""
    if len(frac) > 9:
        ns_frac = int(frac[:9]) + (1 if frac[9] >= "5" else 0)
    else:
        ns_frac = int(frac.ljust(9, "0")) if frac else 0
    delta = whole - _EPOCH
    return (delta.days * 86400 + delta.seconds) * 1_000_000_000 + ns_frac


def parse_utc(text: Optional[str]) -> np.datetime64:
    """The UTC time as ``numpy.datetime64[ns]`` (see :func:`parse_utc_ns`)."""
    return np.datetime64(parse_utc_ns(text), "ns")


def format_utc_ns(ns: int) -> str:
    """ISO 8601 UTC string of integer nanoseconds since 1970 (µs digits, or ns digits
    when the value is not a whole microsecond), ending in ``Z``.

    >>> format_utc_ns(parse_utc_ns("2018-09-15T18:19:26.678361Z"))
    '2018-09-15T18:19:26.678361Z'
    """
    ns = int(ns)
    sec, frac = divmod(ns, 1_000_000_000)
    stamp = (_EPOCH + _dt.timedelta(seconds=sec)).strftime("%Y-%m-%dT%H:%M:%S")
    if frac % 1000 == 0:
        return f"{stamp}.{frac // 1000:06d}Z"
    return f"{stamp}.{frac:09d}Z"


def seconds_between(ns: Any, epoch_ns: int) -> Any:
    """Seconds from ``epoch_ns`` to ``ns`` (int or integer array of ns since 1970):
    the difference is taken in integers, then converted, so no precision is lost."""
    if isinstance(ns, (int, np.integer)):
        return (int(ns) - int(epoch_ns)) / 1e9
    return (np.asarray(ns, dtype=np.int64) - np.int64(epoch_ns)).astype(float) / 1e9


# ---------------------------------------------------------------------- nodes
class Node:
    """An XML element with the file it came from and its path from the root.

    Element paths in lookups are ``/``-separated tags relative to this node.  Every
    failure raises :class:`ProductError` with ``path`` = the file and ``field`` = the
    full element path.
    """

    __slots__ = ("element", "path", "file")

    def __init__(self, element: Element, path: str, file: str):
        self.element = element
        self.path = path
        self.file = file

    # -- errors
    def error(self, message: str, sub: Optional[str] = None) -> ProductError:
        """A :class:`ProductError` about this element (or its sub-path ``sub``)."""
        field = self.path if not sub else f"{self.path}/{sub}"
        return ProductError(message, path=self.file, field=field)

    @property
    def tag(self) -> str:
        return self.element.tag

    # -- lookup
    def find(self, sub: str) -> Optional["Node"]:
        """The element at ``sub`` or None; more than one match is an error."""
        cur = self
        for part in sub.split("/"):
            found = [e for e in cur.element if e.tag == part]
            if not found:
                return None
            if len(found) > 1:
                raise cur.error(f"element appears {len(found)} times, expected once", part)
            cur = Node(found[0], f"{cur.path}/{part}", self.file)
        return cur

    def child(self, sub: str, what: str = "") -> "Node":
        """The element at ``sub``; missing → ProductError."""
        node = self.find(sub)
        if node is None:
            extra = f" ({what})" if what else ""
            raise self.error(f"missing element{extra}", sub)
        return node

    def children(self, tag: str) -> List["Node"]:
        """Direct children with this tag, paths numbered ``tag[1]``, ``tag[2]`` …"""
        found = [e for e in self.element if e.tag == tag]
        return [Node(e, f"{self.path}/{tag}[{i + 1}]", self.file) for i, e in enumerate(found)]

    def has(self, sub: str) -> bool:
        return self.find(sub) is not None

    # -- values
    def text(self, sub: Optional[str] = None) -> str:
        """Stripped text of this element (or of ``sub``); empty → ProductError."""
        node = self if sub is None else self.child(sub)
        s = (node.element.text or "").strip()
        if not s:
            raise node.error("empty element, expected a value")
        return s

    def attr(self, name: str, default: Optional[str] = None) -> Optional[str]:
        v = self.element.get(name)
        return default if v is None else v.strip()

    def number(self, sub: Optional[str] = None) -> float:
        """A finite number (plain decimal literal)."""
        node = self if sub is None else self.child(sub)
        try:
            return parse_number(node.element.text)
        except ValueError as exc:
            raise node.error(str(exc)) from None

    def integer(self, sub: Optional[str] = None) -> int:
        node = self if sub is None else self.child(sub)
        try:
            return _parse_integer(node.element.text)
        except ValueError as exc:
            raise node.error(str(exc)) from None

    def numbers(self, sub: Optional[str] = None, count: Optional[int] = None) -> np.ndarray:
        """Whitespace/comma-separated numbers; ``count`` checks how many."""
        node = self if sub is None else self.child(sub)
        parts = [p for p in re.split(r"[\s,]+", node.element.text or "") if p]
        if count is not None and len(parts) != count:
            raise node.error(f"{len(parts)} values given, expected {count}")
        if not parts:
            raise node.error("empty element, expected numbers")
        out = np.empty(len(parts))
        for i, p in enumerate(parts):
            try:
                out[i] = parse_number(p)
            except ValueError as exc:
                raise node.error(f"value {i + 1}: {exc}") from None
        return out

    def utc_ns(self, sub: Optional[str] = None) -> int:
        """Integer ns since 1970 of a UTC time element."""
        node = self if sub is None else self.child(sub)
        try:
            return parse_utc_ns(node.element.text)
        except ValueError as exc:
            raise node.error(str(exc)) from None

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"Node({self.path!r})"


# ---------------------------------------------------------------------- helpers
def column(nodes: Sequence[Node], sub: str) -> np.ndarray:
    """``nodes[i].number(sub)`` for every node, as a float array."""
    return np.array([n.number(sub) for n in nodes], dtype=float)


def times_ns(nodes: Sequence[Node], sub: str) -> np.ndarray:
    """``nodes[i].utc_ns(sub)`` for every node, as an int64 array."""
    return np.array([n.utc_ns(sub) for n in nodes], dtype=np.int64)


def check_increasing(nodes: Sequence[Node], sub: str, values: Iterable) -> None:
    """Refuse values (times) that do not strictly increase, naming the element."""
    v = np.asarray(list(values) if not isinstance(values, np.ndarray) else values)
    if v.size < 2:
        return
    bad = np.flatnonzero(np.diff(v) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise nodes[k].error(
            f"times must strictly increase: {nodes[k].text(sub)} does not follow "
            f"{nodes[k - 1].text(sub)}",
            sub,
        )


def extend_samples(
    times: ArrayLike,
    values: ArrayLike,
    t_first: float,
    t_last: float,
    *,
    error: Callable[[str], Exception],
    max_steps: int = 4,
) -> Tuple[np.ndarray, np.ndarray]:
    """Samples that cover ``[t_first, t_last]`` (the image rows' times).

    Vendor sample lists sometimes stop a fraction of a sample short of the first or
    last image line (ASP notes it for Pléiades Neo; the SPOT 5 segment of the
    fixtures stops 0.02 s and 0.18 s short of its first and last rows).  Up to
    ``max_steps`` samples are added at each uncovered end, one end interval apart (so
    the spacing stays regular), their values extrapolated linearly from the two end
    samples (as ASP does).  A longer gap raises ``error(message)`` (a callable
    returning the exception).

    Returns ``(times, values)`` (new arrays when something was added).
    """
    t = np.asarray(times, dtype=float)
    v = np.asarray(values, dtype=float)
    if t.size < 2:
        return t, v
    gaps = (t[0] - t_first, t_last - t[-1])
    steps = (t[1] - t[0], t[-1] - t[-2])
    for gap, step in zip(gaps, steps):
        if gap > max_steps * step:
            raise error(
                f"the samples span {t[0]:.6f} .. {t[-1]:.6f} s but the image rows are "
                f"imaged {t_first:.6f} .. {t_last:.6f} s: they do not cover the image "
                f"(a gap of {gap:.6f} s, more than {max_steps} sample steps)"
            )
    k0 = int(np.ceil(gaps[0] / steps[0] - 1e-9)) if gaps[0] > 0 else 0
    k1 = int(np.ceil(gaps[1] / steps[1] - 1e-9)) if gaps[1] > 0 else 0
    if k0 == 0 and k1 == 0:
        return t, v
    j0 = np.arange(k0, 0, -1, dtype=float)
    j1 = np.arange(1, k1 + 1, dtype=float)
    d0, d1 = v[0] - v[1], v[-1] - v[-2]
    shape = (-1,) + (1,) * (v.ndim - 1)
    t = np.concatenate([t[0] - j0 * steps[0], t, t[-1] + j1 * steps[1]])
    v = np.concatenate([v[0] + j0.reshape(shape) * d0, v, v[-1] + j1.reshape(shape) * d1])
    return t, v


def ephemeris_covering(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    t_first: float,
    t_last: float,
    *,
    file: str,
    field: str,
    max_steps: int = 4,
) -> StateVectorEphemeris:
    """Lagrange (8-sample) state-vector ephemeris whose samples cover
    ``[t_first, t_last]``.

    When the samples stop short (by at most ``max_steps`` end intervals), samples are
    added one end interval apart, evaluated by Lagrange extrapolation of the four end
    samples; the model then stays valid exactly over the image.  Errors of the state
    vectors (too few, velocities not matching the positions …) and a longer gap raise
    a :class:`ProductError` naming ``file`` and ``field`` (the sample list element).
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)

    def error(message: str) -> ProductError:
        return ProductError(message, path=file, field=field)

    def build(
        tt: np.ndarray, pp: np.ndarray, vv: np.ndarray, extrapolate: bool = False, n_points: int = 8
    ) -> StateVectorEphemeris:
        try:
            vec3 = Tuple[Tuple[float, float, float], ...]
            return StateVectorEphemeris(
                tuple(float(x) for x in tt),
                cast(vec3, tuple(tuple(float(x) for x in r) for r in pp)),
                cast(vec3, tuple(tuple(float(x) for x in r) for r in vv)),
                method="lagrange",
                n_points=min(n_points, tt.size),
                extrapolate=extrapolate,
            )
        except EphemerisError as exc:
            rec = f"/Point[{exc.record}]" if exc.record is not None else ""
            raise ProductError(exc.message, path=file, field=field + rec) from None

    t_ext, _ = extend_samples(
        t, np.arange(t.size, dtype=float), t_first, t_last, error=error, max_steps=max_steps
    )
    if t_ext.size == t.size:
        return build(t, p, v)
    # 4 samples, not 8: a degree-7 extrapolation amplifies the samples' mm-level noise
    # ~250 times (0.14 m one step beyond SPOT6.XML's samples), degree 3 ~15 times
    pv = build(t, p, v, extrapolate=True, n_points=4).position_velocity(t_ext, None)
    k0 = int(np.searchsorted(t_ext, t[0]))
    P, V = np.array(pv[0]), np.array(pv[1])
    P[k0 : k0 + t.size], V[k0 : k0 + t.size] = p, v  # the samples themselves, as given
    return build(t_ext, P, V)


@contextmanager
def as_product_error(file: str, field: str) -> Iterator[None]:
    """Turn a component's ``ValueError`` (bad values) into a ProductError naming the
    file and the element the values came from."""
    try:
        yield
    except ProductError:
        raise
    except ValueError as exc:
        raise ProductError(str(exc), path=file, field=field) from None


def floats_tuple(a: ArrayLike) -> Tuple[float, ...]:
    """The values of ``a`` as a flat tuple of Python floats (component arguments)."""
    return tuple(float(x) for x in np.ravel(a))
