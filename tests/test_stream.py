"""Streaming localization (pbsensor.gis.stream): same values as one call, bounded memory."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from pbsensor.gis.stream import localize_blocks, localize_into


def test_localize_into_memmaps_equals_one_call(demo, tmp_path):
    m = demo.model
    rng = np.random.default_rng(1)
    n = 30_001
    row = np.lib.format.open_memmap(tmp_path / "row.npy", "w+", float, (n,))
    col = np.lib.format.open_memmap(tmp_path / "col.npy", "w+", float, (n,))
    row[:] = rng.uniform(-100, demo.n_rows + 100, n)
    col[:] = rng.uniform(-100, demo.n_cols + 100, n)
    lon = np.lib.format.open_memmap(tmp_path / "lon.npy", "w+", float, (n,))
    lat = np.lib.format.open_memmap(tmp_path / "lat.npy", "w+", float, (n,))
    st = np.zeros(n, dtype=np.int8)
    localize_into(m, row, col, 250.0, lon, lat, st, block=4096, workers=2)
    ref = m.localize(np.asarray(row), np.asarray(col), 250.0, return_status=True)
    np.testing.assert_array_equal(lon, ref[0])
    np.testing.assert_array_equal(lat, ref[1])
    np.testing.assert_array_equal(st, ref[2])
    with pytest.raises(ValueError, match="same length"):
        localize_into(m, row, col[:-1], 0.0, lon, lat)
    with pytest.raises(ValueError, match="block"):
        localize_into(m, row, col, 0.0, lon, lat, block=0)


def test_localize_blocks_streams_in_bounded_memory(demo):
    """4e6 points in blocks of 2**18: the traced peak stays near one block's worth
    (inputs + outputs + chunk buffers ~ 20 MB), far below the 100 MB of the whole."""
    m = demo.model
    m.localize(0.0, 0.0)
    block, n_blocks = 1 << 18, 16

    def blocks():
        rng = np.random.default_rng(2)
        for _ in range(n_blocks):
            yield (
                rng.uniform(0, demo.n_rows - 1, block),
                rng.uniform(0, demo.n_cols - 1, block),
                rng.uniform(0, 3000, block),
            )

    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        total, bad = 0, 0
        for lon, _lat, st in localize_blocks(m, blocks(), workers=2):
            total += lon.size
            bad += int((st != 0).sum())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert total == block * n_blocks and bad == 0
    assert peak < 40e6, peak
