"""Small CSV helpers for the command line: numeric columns with precise errors."""

from __future__ import annotations

import csv
import io
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from .._limits import parse_number
from ..errors import InputError

__all__ = ["read_points_csv", "format_points_csv"]


def read_points_csv(
    text: str,
    source: str,
    required: Sequence[str],
    optional: Optional[Mapping[str, float]] = None,
) -> tuple[list[str], list[list[str]], dict[str, np.ndarray]]:
    """Parse CSV ``text`` with a header row; return (header, rows, columns).

    Parameters
    ----------
    text : str
        The whole CSV document.
    source : str
        File name used in error messages (``"<stdin>"`` for standard input).
    required : sequence of str
        Numeric columns that must exist (matched case-insensitively).
    optional : dict, optional
        Numeric columns that may be missing, with their default value.

    Returns
    -------
    header : list of str
    records : list of list of str
        The raw records (to echo them in the output).
    columns : dict of str -> ndarray
        The numeric columns (keys as given in ``required``/``optional``).

    Raises
    ------
    InputError
        Naming the file, the record (1-based data line) and the field.
    """
    optional = optional or {}
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise InputError(
            f"empty file; expected a CSV header with {', '.join(required)}", path=source
        ) from None
    except csv.Error as exc:
        raise InputError(f"not valid CSV: {exc}", path=source) from None
    names = [h.strip() for h in header]
    lower = [h.lower() for h in names]
    dup = next((n for k, n in enumerate(lower) if n and n in lower[:k]), None)
    if dup is not None:
        raise InputError(
            "appears twice in the header; expected each column once",
            path=source,
            record="header",
            field=names[lower.index(dup)],
        )
    index = {}
    for col in list(required) + list(optional):
        if col.lower() in lower:
            index[col] = lower.index(col.lower())
        elif col in required:
            raise InputError(
                f"missing column; the header has {', '.join(names) or 'nothing'}, "
                f"expected {', '.join(required)}",
                path=source,
                field=col,
            )
    records: list[list[str]] = []
    values: dict[str, list[float]] = {k: [] for k in index}
    try:
        for rec in reader:
            if not rec or all(not f.strip() for f in rec):
                continue
            n = len(records) + 1
            if len(rec) != len(names):
                raise InputError(
                    f"has {len(rec)} fields, the header has {len(names)}", path=source, record=n
                )
            for key, j in index.items():
                v = parse_number(rec[j], path=source, record=n, field=names[j])
                values[key].append(v)
            records.append(rec)
    except csv.Error as exc:
        raise InputError(f"not valid CSV: {exc}", path=source, record=len(records) + 1) from None
    cols = {k: np.asarray(v, dtype=float) for k, v in values.items()}
    for k, default in optional.items():
        if k not in cols:
            cols[k] = np.full(len(records), float(default))
    return names, records, cols


def read_text(path: Union[str, os.PathLike[str], None]) -> tuple[str, str]:
    """Read a text file or standard input (``"-"``); return (text, source name)."""
    if path is None or str(path) == "-":
        return sys.stdin.read(), "<stdin>"
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8-sig"), str(p)
    except FileNotFoundError:
        raise InputError("no such file", path=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path=p) from None


def format_points_csv(
    header: Sequence[str],
    records: Sequence[Sequence[str]],
    new_names: Sequence[str],
    new_columns: Sequence[Any],
    fmts: Sequence[str],
) -> str:
    """CSV text: the input records with new numeric columns (NaN -> empty field).

    A new column whose name already exists in the header (case-insensitive) replaces
    that column instead of being appended twice.
    """
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    lower = [h.lower() for h in header]
    header = list(header)
    slots = []
    for name in new_names:
        if name.lower() in lower:
            slots.append(lower.index(name.lower()))
        else:
            slots.append(len(header))
            header.append(name)
            lower.append(name.lower())
    w.writerow(header)
    cols = [np.asarray(c) for c in new_columns]
    for i, rec in enumerate(records):
        row = list(rec) + [""] * (len(header) - len(rec))
        for slot, c, fmt in zip(slots, cols, fmts):
            v = c[i]
            row[slot] = "" if not np.isfinite(v) else fmt % v
        w.writerow(row)
    return out.getvalue()
