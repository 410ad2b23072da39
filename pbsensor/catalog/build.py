"""A STAC catalog of many products, the per-product work scheduled by Dask.

:func:`build_catalog` runs :func:`pbsensor.catalog.product.product_item` once per
input, as Dask tasks on a ``dask.distributed`` cluster (a local cluster of worker
processes by default, local threads, or the address of a running scheduler), or
serially in this process (``scheduler="serial"``, no Dask needed).  A product that
fails gives one line in the returned failures and does not stop the others.  The
Items are assembled with pystac into a self-contained Catalog written to ``out_dir``;
the Items do not depend on the scheduler.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

from .._parallel import resolve_workers, threads
from ..errors import MissingDependencyError, OptionError
from .product import failure_line, item_id_for, product_item, pystac_module

__all__ = ["SCHEDULERS", "CatalogResult", "build_catalog", "item_ids"]

#: The scheduler names (besides a ``tcp://HOST:PORT`` address).
SCHEDULERS = ("processes", "threads", "serial")


@dataclass
class CatalogResult:
    """What :func:`build_catalog` made: the catalog file, the Items (dicts, in input
    order), one line per failed product, and the scheduler used."""

    catalog_path: Optional[Path]
    items: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    scheduler: str = "serial"
    n_workers: int = 1


def item_ids(inputs: Sequence) -> list:
    """Item ids for ``inputs`` in order, made unique with ``-2``, ``-3`` ... suffixes."""
    seen: dict = {}
    out = []
    for p in inputs:
        base = item_id_for(p)
        k = seen.get(base, 0) + 1
        seen[base] = k
        out.append(base if k == 1 else f"{base}-{k}")
    return out


def _task(path, item_id, out_dir, dem, rpc):
    """One product, never raising: ("ok", item) or ("error", line).  One thread per
    task (the cluster's workers are the parallelism)."""
    try:
        with threads(1):
            return "ok", product_item(path, item_id=item_id, out_dir=out_dir, dem=dem, rpc=rpc)
    except Exception as exc:  # reported per product, the batch goes on
        return "error", failure_line(path, exc)


def _tasks(paths, item_ids_, out_dir, dem, rpc):
    """A group of products as one Dask task: :func:`_task` on each, in order."""
    return [_task(p, i, out_dir, dem, rpc) for p, i in zip(paths, item_ids_)]


#: tasks per worker a catalog is cut into (products of a task run one after the
#: other): Dask's scheduling costs ~1 ms of the machine's CPU per task, which a
#: 25-ms product (a synthetic scene on the compiled kernels) does not hide on two
#: cores; 8 tasks per worker still balance the load and tick the progress bar
_TASKS_PER_WORKER = 8
#: at most this many products per task (a large catalog: the progress bar moves and
#: a lost worker loses little; 32 real products are tens of seconds of work)
_MAX_PER_TASK = 32


def _groups(total: int, workers: int) -> list:
    """Slices of ``range(total)``: about ``_TASKS_PER_WORKER`` per worker, at most
    ``_MAX_PER_TASK`` products each, none empty."""
    size = max(1, min(_MAX_PER_TASK, -(-total // (workers * _TASKS_PER_WORKER))))
    return [slice(lo, min(total, lo + size)) for lo in range(0, total, size)]


def _client(scheduler: str, n_workers: Optional[int]):
    try:
        from dask.distributed import Client, LocalCluster  # optional: the catalog extra
    except ImportError:
        raise MissingDependencyError(
            "Dask scheduling needs dask[distributed]: pip install 'pbsensor[catalog]'"
        ) from None
    if scheduler.startswith("tcp://") or scheduler.startswith("tls://"):
        return Client(scheduler), None
    nw = resolve_workers(n_workers)
    if scheduler == "processes":
        cluster = LocalCluster(
            n_workers=nw, threads_per_worker=1, processes=True, dashboard_address=None
        )
    else:
        cluster = LocalCluster(
            n_workers=1, threads_per_worker=nw, processes=False, dashboard_address=None
        )
    return Client(cluster), cluster


def build_catalog(
    inputs: Sequence[Union[str, os.PathLike]],
    out_dir: Union[str, os.PathLike, None],
    *,
    dem=None,
    rpc: bool = True,
    scheduler: str = "processes",
    n_workers: Optional[int] = None,
    catalog_id: str = "pbsensor-catalog",
    description: str = "Products described by pbsensor",
    progress: Optional[Callable[[int, int], None]] = None,
    client=None,
) -> CatalogResult:
    """Describe every input as a STAC Item and write a self-contained catalog.

    Parameters
    ----------
    inputs : paths
        Scene JSON / product metadata files, ``"demo"``, RPC files or rasters.
    out_dir : path or None
        The catalog's folder (``catalog.json``, one folder per Item with its JSON and
        RPC); None computes the Items without writing anything.
    dem : path, optional
        Footprints at this DEM's heights.
    rpc : bool
        Fit and write an RPC per physical model.
    scheduler : str
        ``"processes"`` (a local Dask cluster of ``n_workers`` processes), ``"threads"``
        (a local cluster of one process with ``n_workers`` threads), a scheduler
        address ``"tcp://HOST:PORT"``, or ``"serial"`` (this process, no Dask).
    n_workers : int, optional
        Local workers (default ``PBSENSOR_NUM_THREADS`` or the cores available).
    progress : callable, optional
        ``progress(done, total)`` after each product (on Dask the products run in
        about 8 tasks per worker, so that scheduling stays cheap: their calls come
        when each task ends).
    client : dask.distributed.Client, optional
        Use this client instead of starting one (``scheduler`` is then ignored).

    Returns
    -------
    CatalogResult
    """
    inputs = [os.fspath(p) for p in inputs]
    if not isinstance(scheduler, str) or not (
        scheduler in SCHEDULERS or scheduler.startswith(("tcp://", "tls://"))
    ):
        raise OptionError(
            f"scheduler must be one of {', '.join(SCHEDULERS)} or tcp://HOST:PORT, "
            f"got {scheduler!r}"
        )
    pystac = pystac_module() if out_dir is not None else None
    ids = item_ids(inputs)
    root = None if out_dir is None else Path(out_dir).resolve()
    if root is not None:
        root.mkdir(parents=True, exist_ok=True)
    results: list = [None] * len(inputs)
    total = len(inputs)
    used, nw = "serial", 1
    if client is None and scheduler == "serial":
        for i, (p, iid) in enumerate(zip(inputs, ids)):
            results[i] = _task(p, iid, root, dem, rpc)
            if progress is not None:
                progress(i + 1, total)
    else:
        cluster, own = None, client is None
        if own:
            client, cluster = _client(scheduler, n_workers)
            used = scheduler
        else:
            used = "client"
        try:
            from dask.distributed import as_completed  # optional: the catalog extra

            nw = max(1, sum(client.nthreads().values()))
            groups = _groups(total, nw)
            futures = client.map(
                _tasks,
                [inputs[g] for g in groups],
                [ids[g] for g in groups],
                [root] * len(groups),
                [dem] * len(groups),
                [rpc] * len(groups),
                pure=False,
            )
            index = {f.key: g for g, f in zip(groups, futures)}
            done = 0
            for fut in as_completed(futures):
                g = index[fut.key]
                results[g] = fut.result()
                for _ in range(g.start, g.stop):  # one tick per product, as serially
                    done += 1
                    if progress is not None:
                        progress(done, total)
        finally:
            if own:
                client.close()
            if cluster is not None:
                cluster.close()
    items = [r[1] for r in results if r[0] == "ok"]
    failures = [r[1] for r in results if r[0] == "error"]
    path = None
    if root is not None and pystac is not None:
        cat = pystac.Catalog(id=catalog_id, description=description)
        for d in items:
            cat.add_item(pystac.Item.from_dict(d, preserve_dict=False))
        # a folder: the trailing separator keeps pystac from taking a dotted name
        # ("catalog.v2", a temporary ".cat-x1y2") for a file and writing beside it
        cat.normalize_hrefs(str(root) + os.sep)
        cat.save(catalog_type=pystac.CatalogType.SELF_CONTAINED)
        path = root / "catalog.json"
    return CatalogResult(path, items, failures, used, nw)
