"""``pbsensor catalog``: a STAC catalog of many products, the work spread by Dask."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import click

from ..catalog.build import SCHEDULERS, build_catalog
from ..errors import InputError
from .words import in_cli_words


def _scheduler(ctx, param, value):
    if value in SCHEDULERS or value.startswith(("tcp://", "tls://")):
        return value
    raise click.BadParameter(
        f"expected {', '.join(SCHEDULERS)} or a scheduler address tcp://HOST:PORT, got {value!r}"
    )


@click.command(short_help="STAC catalog of many products (footprints, RPC, view angles).")
@click.argument("products", nargs=-1, required=True, metavar="PRODUCTS...")
@click.option(
    "-o",
    "--output",
    "out_dir",
    required=True,
    metavar="DIR",
    help="Catalog folder (catalog.json and one folder per product).",
)
@click.option("--dem", default=None, metavar="DEM.TIF", help="Footprints at this DEM's heights.")
@click.option(
    "--scheduler",
    default="processes",
    show_default=True,
    callback=_scheduler,
    metavar="processes|threads|serial|tcp://HOST:PORT",
    help="A local Dask cluster of worker processes or of threads, this process only "
    "(serial), or the address of a running Dask scheduler.",
)
@click.option(
    "--workers",
    "n_workers",
    type=click.IntRange(min=1),
    default=None,
    help="Local workers (default: PBSENSOR_NUM_THREADS or the cores available).",
)
@click.option(
    "--rpc/--no-rpc",
    "rpc",
    default=True,
    show_default=True,
    help="Fit and write an RPC for every physical model.",
)
@click.option(
    "--strict",
    is_flag=True,
    help="Write nothing and exit with status 2 when any product fails (default: the "
    "catalog of the others is written and the failures are listed).",
)
def catalog(products, out_dir, dem, scheduler, n_workers, rpc, strict):
    """Describe PRODUCTS (scene JSON files, 'demo', product metadata, RPC files or
    rasters with RPC metadata) as STAC Items: footprint as geometry, view angles,
    orbit state, a geolocation summary, the metadata and the fitted RPC as assets.

    The catalog folder DIR must not exist yet: it is built in a temporary folder
    beside it and renamed into place at the end (nothing is left on failure or
    interrupt).  One line per product that fails, on standard output; the others are
    written and the command ends with one warning line (exit status 0), unless
    --strict.  When no product succeeds nothing is written (exit status 2).

    \b
    Examples:
      pbsensor catalog scenes/*.json DIM_*.XML -o catalog/
      pbsensor catalog products/*.XML -o cat --scheduler tcp://10.0.0.5:8786
    """
    target = _check_target(out_dir)
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}-tmp-", dir=target.parent))
    try:
        with (
            click.progressbar(length=len(products), label="products", file=sys.stderr)
            if sys.stderr.isatty()
            else _NoBar() as bar
        ):
            last = [0]

            def progress(done, total):
                bar.update(done - last[0])
                last[0] = done

            res = build_catalog(
                list(products),
                tmp,
                dem=dem,
                rpc=rpc,
                scheduler=scheduler,
                n_workers=n_workers,
                progress=progress,
            )
        dt = time.perf_counter() - t0
        for line in res.failures:
            click.echo(f"FAILED {in_cli_words(line)}")
        n_ok = len(res.items)
        if n_ok == 0 or (strict and res.failures):
            why = "no product succeeded" if n_ok == 0 else f"{len(res.failures)} failed (--strict)"
            raise InputError(f"catalog not written: {why}", path=out_dir)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    click.echo(
        f"{n_ok} of {len(products)} products in {target / 'catalog.json'} "
        f"({dt:.1f} s, {n_ok / dt if dt > 0 else 0.0:.2f} products/s, "
        f"{res.scheduler}, {res.n_workers} worker(s))"
    )
    if res.failures:
        click.echo(
            f"Warning: {len(res.failures)} of {len(products)} products failed (listed above)",
            err=True,
        )


class _NoBar:
    """No progress bar (standard error is not a terminal)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n):
        pass


def _check_target(out_dir):
    """The catalog folder to create: a new path (so never an input) in a writable folder."""
    target = Path(os.path.abspath(out_dir))
    if os.path.lexists(target):
        raise InputError(
            "exists already: the catalog goes into a new folder (remove it, or give another name)",
            path=out_dir,
        )
    if not target.parent.is_dir():
        raise InputError("the folder to create it in does not exist", path=out_dir)
    if not os.access(target.parent, os.W_OK):
        raise InputError("cannot write in its folder (permission denied)", path=out_dir)
    return target
