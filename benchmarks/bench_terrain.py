"""Benchmark of image points on a DEM (issue 11): ``localize(row, col, dem=...)`` of
the physical model (demo scene), of its RPC fit, and of a real WorldView product
model, next to GDAL's RPC_DEM transformer on the same points and the same DEM file.

Timings are CPU times of one thread (the machine is shared), each run interleaved
with a plain ``localize(row, col, h)`` of the same points: the ratio DEM / plain (in
speed) is what carries across machines; then the wall-clock throughput with every
core (the search runs in chunks on the thread pool).  Prints points per second,
that ratio, the ratio to GDAL (ours / GDAL's speed, both one thread: > 1 is faster)
and the largest ground difference from GDAL (m).  Targets: >= 1e6 points/s with the
physical model on this machine with all its cores (issue 11, printed, not checked:
absolute rates do not carry across machines); no slower than GDAL (checked: the exit
status is 1 if missed).  Run with ``python benchmarks/bench_terrain.py [N]``.
"""

import os
import sys
import tempfile
import time

import numpy as np

import pbsensor
from pbsensor._parallel import resolve_workers, threads
from pbsensor.sensor.terrain import DemGrid, localize_on_dem

WV1 = "/work/shared/data/real_metadata/worldview/wv_test1.xml"


def hills(X, Y):
    return 800 + 600 * np.sin(X * 200) * np.cos(Y * 170) + 200 * np.sin(X * 900 + Y * 700)


def dem_box(model, n_rows, n_cols, margin):
    R = np.array([0, 0, n_rows - 1, n_rows - 1.0])
    C = np.array([0, n_cols - 1, 0, n_cols - 1.0])
    lon, lat = model.localize(R, C, 0.0)
    return lon.min() - margin, lat.min() - margin, lon.max() + margin, lat.max() + margin


def dem_grid(box, res=1 / 3600):
    x0, y0, x1, y1 = box
    nx, ny = int((x1 - x0) / res), int((y1 - y0) / res)
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    return hills(X, Y).astype("float32"), (x0, res, 0.0, y1, 0.0, -res)


def write_dem(path, Z, gt):
    import rasterio
    from rasterio.transform import Affine

    ny, nx = Z.shape
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=nx,
        height=ny,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=Affine.from_gdal(*gt),
    ) as ds:
        ds.write(Z, 1)


def interleaved(model, r, c, on_dem, runs=3):
    """(best CPU s of the DEM run, best CPU s of a plain localize, the DEM result), one
    thread."""
    t_dem, t_loc, out = [], [], None
    with threads(1):
        for _ in range(runs):
            t0 = time.process_time()
            model.localize(r, c, 500.0)
            t1 = time.process_time()
            out = on_dem()
            t2 = time.process_time()
            t_loc.append(t1 - t0)
            t_dem.append(t2 - t1)
    return min(t_dem), min(t_loc), out


def wall(fn, runs=3):
    """Best wall-clock seconds of ``fn()`` with the default threads."""
    best = np.inf
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def report(name, n, t_dem, t_loc, st):
    print(
        f"{name}: {n} points in {t_dem:.2f} s CPU = {n / t_dem:.3g} points/s; plain "
        f"localize {n / t_loc:.3g} points/s; DEM / plain {t_loc / t_dem:.3f}; failed "
        f"{np.count_nonzero(st)}"
    )


def main(n=1_000_000, n_gdal=100_000):
    from osgeo import gdal

    gdal.UseExceptions()
    scene = pbsensor.load_scene("demo")
    m = scene.model
    rpc, _ = pbsensor.fit_rpc(scene)
    Z, gt = dem_grid(dem_box(m, scene.n_rows, scene.n_cols, 0.03))
    dem = os.path.join(tempfile.mkdtemp(), "dem.tif")
    write_dem(dem, Z, gt)
    ny, nx = Z.shape
    print(f"DEM {nx} x {ny} px, 1 arc-second, relief 0 .. 1600 m (sine hills)")
    rng = np.random.default_rng(0)
    r = rng.uniform(0, scene.n_rows - 1, n)
    c = rng.uniform(0, scene.n_cols - 1, n)

    # the grid in memory (the search itself), then the file (its window read too)
    grid = DemGrid(Z, gt)
    t_dem, t_loc, out = interleaved(
        m, r, c, lambda: localize_on_dem(m, r, c, grid, return_status=True)
    )
    report("physical model, DEM grid, 1 thread", n, t_dem, t_loc, out[3])
    nw = resolve_workers()
    t_all = wall(lambda: localize_on_dem(m, r, c, grid))
    with threads(1):
        t_one = wall(lambda: localize_on_dem(m, r, c, grid))
    rate = n / t_all
    print(
        f"physical model, DEM grid, {nw} threads: {rate:.3g} points/s wall-clock "
        f"({t_one / t_all:.2f}x one thread's {n / t_one:.3g}); target on this machine "
        f">= 1e6: {'OK' if rate >= 1e6 else 'MISSED'} (not checked: absolute)"
    )
    t_dem, t_loc, out = interleaved(m, r, c, lambda: m.localize(r, c, dem=dem, return_status=True))
    report("physical model, DEM file, 1 thread", n, t_dem, t_loc, out[3])

    k = n_gdal
    mem = gdal.GetDriverByName("MEM").Create("", scene.n_cols, scene.n_rows, 1)
    mem.SetMetadata(rpc.to_gdal(), "RPC")
    tr = gdal.Transformer(
        mem,
        None,
        [
            "METHOD=RPC",
            f"RPC_DEM={dem}",
            "RPC_DEMINTERPOLATION=bilinear",
            "RPC_PIXEL_ERROR_THRESHOLD=1e-7",
            "RPC_MAX_ITERATIONS=100",
        ],
    )
    pts = np.c_[c[:k] + 0.5, r[:k] + 0.5, np.zeros(k)].tolist()
    t0 = time.process_time()
    out_g, ok = tr.TransformPoints(0, pts)
    t_gdal = time.process_time() - t0
    out_g = np.array(out_g)
    t_rpc, t_rpc_loc, (lo2, la2, h2, st2) = interleaved(
        rpc, r[:k], c[:k], lambda: rpc.localize(r[:k], c[:k], dem=dem, return_status=True), 2
    )
    t_phys_k, _, _ = interleaved(m, r[:k], c[:k], lambda: m.localize(r[:k], c[:k], dem=dem), 2)
    missed = [name for name, t in (("our RPC", t_rpc), ("physical", t_phys_k)) if not t <= t_gdal]
    dx = (out_g[:, 0] - lo2) * 111320.0 * np.cos(np.radians(la2))
    dy = (out_g[:, 1] - la2) * 110574.0
    diff = np.hypot(dx, dy)
    print(
        f"GDAL RPC_DEM:  {k} points in {t_gdal:.2f} s CPU = {k / t_gdal:.3g} points/s "
        f"(failed {k - int(np.sum(ok))})"
    )
    print(
        f"our RPC:       {k} points = {k / t_rpc:.3g} points/s (DEM / plain "
        f"{t_rpc_loc / t_rpc:.3f}), ratio to GDAL {t_gdal / t_rpc:.2f}; max ground "
        f"difference {np.nanmax(diff):.2e} m, failed {np.count_nonzero(st2)}"
    )
    print(
        f"physical:      {k} points = {k / t_phys_k:.3g} points/s, ratio to GDAL "
        f"{t_gdal / t_phys_k:.2f}"
    )
    print(
        "no slower than GDAL RPC_DEM (target ratio >= 1): "
        + ("OK" if not missed else "MISSED by " + ", ".join(missed))
    )

    if os.path.exists(WV1):
        from pbsensor.readers.worldview import read_worldview

        s = read_worldview(WV1)
        pm = s.model
        Zw, gtw = dem_grid(dem_box(pm, s.n_rows, s.n_cols, 0.01))
        gw = DemGrid(Zw, gtw)
        kw = min(n, 300_000)
        rw = rng.uniform(0, s.n_rows - 1, kw)
        cw = rng.uniform(0, s.n_cols - 1, kw)
        t_dem, t_loc, out = interleaved(
            pm, rw, cw, lambda: localize_on_dem(pm, rw, cw, gw, return_status=True), 2
        )
        report(
            f"WorldView product model ({os.path.basename(WV1)}), DEM grid, 1 thread",
            kw,
            t_dem,
            t_loc,
            out[3],
        )
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:])))
