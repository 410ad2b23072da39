"""Out-of-core grids: ``localize`` over Dask arrays, written to Zarr or a COG.

:func:`localize_dask` maps ``model.localize`` over the blocks of Dask arrays
(``map_blocks``): nothing is computed until the result is stored, and only a few
blocks live in memory at a time.  :func:`geolocation_arrays` is the per-pixel lon/lat
of a whole image as such arrays; :func:`write_zarr` stores them (and the status) in a
Zarr group, :func:`write_cog` in a two-band Cloud Optimized GeoTIFF (block by block
through rasterio windows).
"""

from __future__ import annotations

import os
import warnings
from typing import Optional, Union

import numpy as np

from ..errors import MissingDependencyError
from ..gis._common import image_size, reference_height
from ..io.atomic import atomic_path
from ..sensor.scene import Scene

__all__ = ["localize_dask", "geolocation_arrays", "write_zarr", "write_cog"]


def _dask_array():
    try:
        import dask.array as da  # optional: the catalog extra
    except ImportError:
        raise MissingDependencyError(
            "out-of-core grids need dask: pip install 'pbsensor[catalog]'"
        ) from None
    return da


def _block(row, col, h, *, model, workers):
    """One block: lon, lat and status stacked on a new first axis (floats)."""
    lon, lat, st = model.localize(row, col, h, return_status=True, workers=workers)
    return np.stack([np.asarray(lon, float), np.asarray(lat, float), np.asarray(st, float)])


def localize_dask(model, row, col, h=0.0, *, workers: Optional[int] = 1):
    """``(lon_deg, lat_deg, status)`` as lazy Dask arrays for Dask array (or array-like)
    ``row``, ``col``, ``h`` (broadcast together; blocks aligned by Dask).

    ``workers``: threads per block (default 1: the Dask scheduler runs the blocks in
    parallel).  The three outputs share one ``localize`` per block, so store or
    compute them together (:func:`write_zarr`, ``dask.compute(lon, lat, st)``).

    """
    da = _dask_array()
    model = model.model if isinstance(model, Scene) else model
    r, c, hh = da.broadcast_arrays(*(da.asarray(a, dtype=float) for a in (row, col, h)))
    r, c, hh = (x.rechunk(r.chunks) for x in (r, c, hh))
    both = da.map_blocks(
        _block,
        r,
        c,
        hh,
        model=model,
        workers=workers,
        new_axis=0,
        chunks=((3,),) + r.chunks,
        dtype=float,
    )
    return both[0], both[1], both[2].astype(np.int8)


def geolocation_arrays(
    source, *, h: Optional[float] = None, chunks: int = 2048, workers: Optional[int] = 1
):
    """Per-pixel ``(lon_deg, lat_deg, status)`` of the whole image of ``source`` (Scene,
    model or RPC) at height ``h`` (default the reference height), as Dask arrays of
    shape (rows, cols) in ``chunks`` x ``chunks`` blocks."""
    da = _dask_array()
    n_rows, n_cols = image_size(source)
    hh = reference_height(source) if h is None else float(h)
    rows = da.arange(n_rows, dtype=float, chunks=chunks)[:, None]
    cols = da.arange(n_cols, dtype=float, chunks=chunks)[None, :]
    R, C = (a.rechunk((chunks, chunks)) for a in da.broadcast_arrays(rows, cols))
    model = source.model if isinstance(source, Scene) else source
    return localize_dask(model, R, C, da.full_like(R, hh), workers=workers)


def write_zarr(path: Union[str, os.PathLike], lon, lat, status=None) -> None:
    """Store lazy ``lon``/``lat`` (and ``status``) arrays in the Zarr group ``path``
    (arrays ``lon_deg``, ``lat_deg``, ``status``), computed block by block."""
    da = _dask_array()
    try:
        import zarr  # optional: the catalog extra
    except ImportError:
        raise MissingDependencyError(
            "Zarr output needs zarr: pip install 'pbsensor[catalog]'"
        ) from None
    group = zarr.open_group(os.fspath(path), mode="w")
    arrays = {"lon_deg": lon, "lat_deg": lat}
    if status is not None:
        arrays["status"] = status
    targets = []
    sources = []
    for name, a in arrays.items():
        a = da.asarray(a)
        chunks = tuple(c[0] for c in a.chunks)
        z = group.create_array(name, shape=a.shape, chunks=chunks, dtype=a.dtype)
        sources.append(a)
        targets.append(z)
    da.store(sources, targets, lock=False)


def write_cog(path: Union[str, os.PathLike], lon, lat, *, blocksize: int = 512) -> None:
    """Write lazy ``lon``/``lat`` as the two float64 bands of a Cloud Optimized GeoTIFF
    (no georeferencing: the bands are the geolocation of the image's pixels), block
    by block (a tiled GeoTIFF, then GDAL's COG driver)."""
    da = _dask_array()
    from rasterio.errors import NotGeoreferencedWarning  # optional: the gis extra
    from rasterio.shutil import copy as rio_copy  # optional: the gis extra

    lon, lat = da.asarray(lon), da.asarray(lat)
    n_rows, n_cols = lon.shape
    tmp_tif = os.fspath(path) + ".tiled.tif"
    profile = dict(
        driver="GTiff",
        width=n_cols,
        height=n_rows,
        count=2,
        dtype="float64",
        tiled=True,
        blockxsize=blocksize,
        blockysize=blocksize,
        nodata=float("nan"),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)  # pixel-space bands
        _write_tiled(tmp_tif, profile, lon, lat, blocksize, da)
    try:
        with atomic_path(path) as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            rio_copy(tmp_tif, tmp, driver="COG", COMPRESS="DEFLATE", BLOCKSIZE=str(blocksize))
    finally:
        os.remove(tmp_tif)


def _write_tiled(tmp_tif, profile, lon, lat, blocksize, da):
    import rasterio  # optional: the gis extra
    from rasterio.windows import Window  # optional: the gis extra

    n_rows, n_cols = lon.shape
    with rasterio.open(tmp_tif, "w", **profile) as dst:
        lon_b, lat_b = lon.rechunk(blocksize), lat.rechunk(blocksize)
        for i0 in range(0, n_rows, blocksize):
            for j0 in range(0, n_cols, blocksize):
                sl = (
                    slice(i0, min(n_rows, i0 + blocksize)),
                    slice(j0, min(n_cols, j0 + blocksize)),
                )
                a, b = da.compute(lon_b[sl], lat_b[sl])
                w = Window(j0, i0, a.shape[1], a.shape[0])
                dst.write(a, 1, window=w)
                dst.write(b, 2, window=w)
