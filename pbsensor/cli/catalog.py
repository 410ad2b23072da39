"""``pbsensor catalog``: a STAC catalog of many products, the work spread by Dask."""

from __future__ import annotations

import sys
import time

import click

from ..catalog.build import SCHEDULERS, build_catalog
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
def catalog(products, out_dir, dem, scheduler, n_workers, rpc):
    """Describe PRODUCTS (scene JSON files, 'demo', product metadata, RPC files or
    rasters with RPC metadata) as STAC Items: footprint as geometry, view angles,
    orbit state, a geolocation summary, the metadata and the fitted RPC as assets.

    One line per product that fails (on standard error); the others are written.
    Exit status 1 when any product failed.
    """
    t0 = time.perf_counter()
    with click.progressbar(length=len(products), label="products", file=sys.stderr) as bar:
        last = [0]

        def progress(done, total):
            bar.update(done - last[0])
            last[0] = done

        res = build_catalog(
            list(products),
            out_dir,
            dem=dem,
            rpc=rpc,
            scheduler=scheduler,
            n_workers=n_workers,
            progress=progress,
        )
    dt = time.perf_counter() - t0
    for line in res.failures:
        click.echo(f"FAILED {in_cli_words(line)}", err=True)
    n_ok = len(res.items)
    click.echo(
        f"{n_ok} of {len(products)} products in {res.catalog_path} "
        f"({dt:.1f} s, {n_ok / dt if dt > 0 else 0.0:.2f} products/s, "
        f"{res.scheduler}, {res.n_workers} worker(s))",
        err=True,
    )
    if res.failures:
        raise SystemExit(1)
