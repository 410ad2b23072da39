"""Benchmark of image points on a DEM (issue 11): ``localize(row, col, dem=...)`` of
the physical model and of its RPC fit, next to GDAL's RPC_DEM transformer on the same
points and the same DEM file.

Prints points per second, the ratio to GDAL (ours / GDAL's speed: > 1 is faster) and
the largest ground difference from GDAL (m).  Targets: >= 1e6 points/s for 1e6 points
with the physical model; agreement with GDAL within 1e-3 m.  Run with
``python benchmarks/bench_terrain.py [N]``.
"""

import os
import sys
import tempfile
import time

import numpy as np

import pbsensor


def hills(X, Y):
    return 800 + 600 * np.sin(X * 200) * np.cos(Y * 170) + 200 * np.sin(X * 900 + Y * 700)


def write_dem(path, scene, res=1 / 3600):
    import rasterio
    from rasterio.transform import from_origin

    m = scene.model
    R = np.array([0, 0, scene.n_rows - 1, scene.n_rows - 1])
    C = np.array([0, scene.n_cols - 1, 0, scene.n_cols - 1])
    lon, lat = m.localize(R, C, 0.0)
    x0, y1 = lon.min() - 0.03, lat.max() + 0.03
    nx = int((lon.max() + 0.03 - x0) / res)
    ny = int((y1 - lat.min() + 0.03) / res)
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y1 - (np.arange(ny) + 0.5) * res)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=nx,
        height=ny,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=from_origin(x0, y1, res, res),
    ) as ds:
        ds.write(hills(X, Y).astype("float32"), 1)
    return nx, ny


def best(fn, n=3):
    t = []
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        t.append(time.perf_counter() - t0)
    return min(t), out


def main(n=1_000_000, n_gdal=100_000):
    from osgeo import gdal

    gdal.UseExceptions()
    scene = pbsensor.load_scene("demo")
    m = scene.model
    rpc, _ = pbsensor.fit_rpc(scene)
    dem = os.path.join(tempfile.mkdtemp(), "dem.tif")
    nx, ny = write_dem(dem, scene)
    print(f"DEM {nx} x {ny} px, 1 arc-second, relief 0 .. 1600 m (sine hills)")
    rng = np.random.default_rng(0)
    r = rng.uniform(0, scene.n_rows - 1, n)
    c = rng.uniform(0, scene.n_cols - 1, n)

    cpu0 = time.process_time()
    t_phys, (lon, lat, h, st) = best(lambda: m.localize(r, c, dem=dem, return_status=True))
    cpu = (time.process_time() - cpu0) / 3
    print(
        f"physical model: {n} points in {t_phys:.2f} s = {n / t_phys:.3g} points/s "
        f"(CPU time {cpu:.2f} s per run = {n / cpu:.3g} points/s; failed "
        f"{np.count_nonzero(st)})"
    )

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
    t_gdal, (out, ok) = best(lambda: tr.TransformPoints(0, pts), 2)
    out = np.array(out)
    t_rpc, (lo2, la2, h2, st2) = best(
        lambda: rpc.localize(r[:k], c[:k], dem=dem, return_status=True), 2
    )
    t_phys_k, _ = best(lambda: m.localize(r[:k], c[:k], dem=dem), 2)
    dx = (out[:, 0] - lo2) * 111320.0 * np.cos(np.radians(la2))
    dy = (out[:, 1] - la2) * 110574.0
    diff = np.hypot(dx, dy)
    print(
        f"GDAL RPC_DEM:  {k} points in {t_gdal:.2f} s = {k / t_gdal:.3g} points/s "
        f"(failed {k - int(np.sum(ok))})"
    )
    print(
        f"our RPC:       {k} points in {t_rpc:.2f} s = {k / t_rpc:.3g} points/s, "
        f"ratio to GDAL {t_gdal / t_rpc:.2f}; max ground difference {np.nanmax(diff):.2e} m, "
        f"failed {np.count_nonzero(st2)}"
    )
    print(
        f"physical:      {k} points in {t_phys_k:.2f} s = {k / t_phys_k:.3g} points/s, "
        f"ratio to GDAL {t_gdal / t_phys_k:.2f}"
    )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
