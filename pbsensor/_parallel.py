"""Run a per-chunk kernel over the chunks of a batch on a thread pool.

numpy's element-wise operations, ``take`` and reductions release the GIL, so the
chunks of one vectorized call (``localize``, ``project``, a grid, a fit) run in
parallel on threads.  Each worker thread gets its own scratch buffers (``scratch()``
is called once per thread and per call); the chunk boundaries do not depend on the
number of threads and every chunk is computed by the same kernel, so results are
bit-identical to one thread.

The number of threads: the ``workers`` argument, else the environment variable
``PBSENSOR_NUM_THREADS``, else the cores available to the process
(``os.sched_getaffinity``).  A call made from inside a pool thread runs serially (no
nested pools, no deadlock).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import inspect
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Iterator, Optional, TypeVar

__all__ = [
    "ENV_VAR",
    "resolve_workers",
    "run_chunks",
    "chunk_slices",
    "threads",
    "accepts_workers",
]

F = TypeVar("F", bound=Callable[..., Any])

#: The environment variable read when ``workers`` is None.
ENV_VAR = "PBSENSOR_NUM_THREADS"

_local = threading.local()
_default: contextvars.ContextVar[Optional[int]] = contextvars.ContextVar(
    "pbsensor_workers", default=None
)
_pools: dict[int, ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()


def _forget_pools_in_child() -> None:
    """After ``fork`` the child has none of the parent's pool threads: start afresh
    (a cached pool would queue the chunks for threads that do not exist)."""
    global _pools_lock
    _pools.clear()
    _pools_lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools_in_child)


def _available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def resolve_workers(workers: Optional[int] = None) -> int:
    """The number of threads for ``workers`` (None: the innermost :func:`threads`
    block, else ``PBSENSOR_NUM_THREADS``, else the cores available to the process).
    Raises ValueError for a non-positive count."""
    if workers is None:
        workers = _default.get()
    if workers is None:
        env = os.environ.get(ENV_VAR, "").strip()
        if env:
            try:
                workers = int(env)
            except ValueError:
                raise ValueError(f"{ENV_VAR} must be a positive integer, got {env!r}") from None
            if workers < 1:
                raise ValueError(f"{ENV_VAR} must be a positive integer, got {env!r}")
        else:
            workers = _available_cores()
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    return int(workers)


def _pool(n: int) -> ThreadPoolExecutor:
    with _pools_lock:
        pool = _pools.get(n)
        if pool is None:
            pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="pbsensor")
            _pools[n] = pool
        return pool


def chunk_slices(n: int, chunk: int) -> list[slice]:
    """The slices of ``range(n)`` in chunks of ``chunk`` (the last one shorter)."""
    return [slice(lo, min(n, lo + chunk)) for lo in range(0, n, chunk)]


def run_chunks(
    kernel: Callable[[slice, Any], None],
    n: int,
    chunk: int,
    *,
    scratch: Callable[[], Any] = lambda: None,
    workers: Optional[int] = None,
    first_alone: bool = False,
) -> None:
    """Call ``kernel(sl, buffers)`` for every chunk ``sl`` of ``range(n)``.

    ``kernel`` writes its results into arrays it closes over (each chunk into its own
    slice), so the order in which chunks finish does not matter.  ``buffers`` is the
    result of ``scratch()``, made once per thread.  The first exception raised by a
    kernel is re-raised here after every thread has stopped.  ``first_alone``: the
    first chunk runs by itself before the others start (it builds the lazily cached
    tables the other chunks then share, instead of every thread building them).
    """
    slices = chunk_slices(n, chunk)
    if first_alone and len(slices) > 1 and resolve_workers(workers) > 1:
        kernel(slices[0], scratch())
        rest = slices[1:]
        n_rest = n - rest[0].start

        def shifted(sl: slice, buf: Any) -> None:
            kernel(slice(sl.start + rest[0].start, sl.stop + rest[0].start), buf)

        return run_chunks(shifted, n_rest, chunk, scratch=scratch, workers=workers)
    nw = min(resolve_workers(workers), len(slices))
    if nw <= 1 or getattr(_local, "inside", False):
        buf = scratch() if slices else None
        for sl in slices:
            kernel(sl, buf)
        return
    it = iter(slices)
    lock = threading.Lock()
    failed: list[BaseException] = []

    def worker() -> None:
        _local.inside = True
        try:
            buf = scratch()
            while not failed:
                with lock:
                    sl = next(it, None)
                if sl is None:
                    return
                kernel(sl, buf)
        except BaseException as exc:  # re-raised in the caller
            failed.append(exc)
        finally:
            _local.inside = False

    futures = [_pool(nw).submit(worker) for _ in range(nw)]
    for f in futures:
        f.result()
    if failed:
        raise failed[0]


@contextlib.contextmanager
def threads(workers: Optional[int]) -> Iterator[int]:
    """Within the block, calls that get ``workers=None`` use ``workers`` threads (None:
    no change).  Per thread and per asyncio task (a context variable)."""
    n = resolve_workers(workers)
    token = _default.set(n if workers is not None else _default.get())
    try:
        yield n
    finally:
        _default.reset(token)


def accepts_workers(fn: F) -> F:
    """Give ``fn`` a keyword ``workers=None``: the number of threads of every chunked
    call it makes (see :func:`threads`)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, workers: Optional[int] = None, **kwargs: Any) -> Any:
        if workers is None:
            return fn(*args, **kwargs)
        with threads(workers):
            return fn(*args, **kwargs)

    sig = inspect.signature(fn)
    params = list(sig.parameters.values())
    extra = inspect.Parameter("workers", inspect.Parameter.KEYWORD_ONLY, default=None)
    at = next((i for i, p in enumerate(params) if p.kind is p.VAR_KEYWORD), len(params))
    wrapper.__signature__ = sig.replace(  # type: ignore[attr-defined]
        parameters=params[:at] + [extra] + params[at:]
    )
    wrapper.__doc__ = (fn.__doc__ or "").rstrip() + _WORKERS_DOC
    return wrapper  # type: ignore[return-value]


_WORKERS_DOC = """

    Threads: the keyword ``workers`` (default ``PBSENSOR_NUM_THREADS`` or the cores
    available) sets the threads of the chunked computations; the result does not
    depend on it.
"""
