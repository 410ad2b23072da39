"""Localize more points than fit in memory: blocks in, blocks out.

:func:`localize_blocks` takes an iterable of ``(row, col, h)`` blocks (a generator that
reads a file, slices of memory-mapped arrays, a tiled image grid) and yields
``(lon_deg, lat_deg, status)`` per block, so the memory in use is that of one block
(plus the model's per-thread chunk buffers) whatever the total.
:func:`localize_into` fills preallocated outputs (e.g. ``numpy.memmap`` arrays) from
inputs of any length, block by block.  Each block runs on the thread pool like any
``localize`` call.  Works with any model that has ``localize`` (physical models, RPCs).
"""

from __future__ import annotations

from typing import Iterable, Iterator, Optional, Tuple

import numpy as np

from .._parallel import resolve_workers

__all__ = ["BLOCK", "localize_blocks", "localize_into"]

#: Points per block (1 Mi): the block's inputs and outputs take ~40 MB.
BLOCK = 1 << 20


def localize_blocks(
    model, blocks: Iterable[Tuple], *, workers: Optional[int] = None
) -> Iterator[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield ``(lon_deg, lat_deg, status)`` for every ``(row, col, h)`` of ``blocks``.

    Examples
    --------
    >>> import numpy as np, pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> blocks = ((np.full(4, r), np.arange(4.0), 0.0) for r in range(3))
    >>> [lon.shape for lon, lat, st in localize_blocks(m, blocks)]
    [(4,), (4,), (4,)]
    """
    n = resolve_workers(workers)
    for block in blocks:
        row, col, h = block
        lon, lat, st = model.localize(row, col, h, return_status=True, workers=n)
        yield np.asarray(lon), np.asarray(lat), np.asarray(st)


def localize_into(
    model,
    row,
    col,
    h,
    lon_out,
    lat_out,
    status_out=None,
    *,
    block: int = BLOCK,
    workers: Optional[int] = None,
) -> None:
    """``localize`` 1-D inputs of any length (arrays, memmaps; ``h`` may be a scalar)
    into the preallocated 1-D outputs, ``block`` points at a time."""
    n = len(row)
    if len(col) != n or len(lon_out) != n or len(lat_out) != n:
        raise ValueError("row, col, lon_out and lat_out must have the same length")
    scalar_h = np.ndim(h) == 0
    if not scalar_h and len(h) != n:
        raise ValueError("h must be a scalar or have the length of row")
    if status_out is not None and len(status_out) != n:
        raise ValueError("status_out must have the length of row")
    if block < 1:
        raise ValueError(f"block must be a positive integer, got {block!r}")
    nw = resolve_workers(workers)
    for lo in range(0, n, block):
        sl = slice(lo, min(n, lo + block))
        hh = h if scalar_h else h[sl]
        lon, lat, st = model.localize(row[sl], col[sl], hh, return_status=True, workers=nw)
        lon_out[sl] = lon
        lat_out[sl] = lat
        if status_out is not None:
            status_out[sl] = st
