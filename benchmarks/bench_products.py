"""Benchmark of the GIS products (issue 4): RPC fit, footprint, geolocation grid.

Targets: fit <= 1 s with max error <= 1e-4 px, footprint <= 50 ms, full Pléiades-size
scene (35714 x 30000 px) geolocation grid at step 32 <= 5 s.  Prints the figures; run
with ``python benchmarks/bench_products.py``.
"""

import time

import numpy as np

import pbsensor
from pbsensor.footprint import footprint_feature
from pbsensor.geoloc import geolocation_grid


def best_of(fn, n=5):
    times = []
    out = None
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times)), out


def main():
    scene = pbsensor.load_scene("demo")
    scene.model.localize(0.0, 0.0, 0.0)   # build the model's row table once

    tb, tm, (rpc, rep) = best_of(lambda: pbsensor.fit_rpc(scene))
    print(f"RPC fit: best {tb:.3f} s, median {tm:.3f} s (target 1 s)")
    print(f"  ground->image max {rep.g2i_max_px:.2e} px, RMS {rep.g2i_rms_px:.2e} px")
    print(f"  image->ground max {rep.i2g_max_px:.2e} px, RMS {rep.i2g_rms_px:.2e} px "
          f"(target max 1e-4 px)")

    rng = np.random.default_rng(0)
    n = 1_000_000
    lon, lat = scene.model.localize(rng.uniform(0, scene.n_rows - 1, n),
                                    rng.uniform(0, scene.n_cols - 1, n), 0.0)
    t, _, _ = best_of(lambda: rpc.project(lon, lat, 0.0), 3)
    print(f"RPC ground->image: {n / t / 1e6:.1f} M points/s")
    rr = rng.uniform(0, scene.n_rows - 1, n // 10)
    cc = rng.uniform(0, scene.n_cols - 1, n // 10)
    t, _, _ = best_of(lambda: rpc.localize(rr, cc, 0.0), 3)
    print(f"RPC image->ground (Newton): {n / 10 / t / 1e6:.2f} M points/s")

    tb, tm, f = best_of(lambda: footprint_feature(scene), 10)
    print(f"footprint (scene): best {tb * 1e3:.1f} ms, median {tm * 1e3:.1f} ms, "
          f"{f['properties']['vertices']} vertices (target 50 ms)")
    tb, tm, f = best_of(lambda: footprint_feature(rpc), 10)
    print(f"footprint (RPC): best {tb * 1e3:.1f} ms, median {tm * 1e3:.1f} ms")

    tb, tm, g = best_of(lambda: geolocation_grid(scene, step=32, check=False), 3)
    print(f"geolocation grid {g.lon_deg.shape[0]} x {g.lon_deg.shape[1]} (step 32, "
          f"{scene.n_rows} x {scene.n_cols} px): best {tb:.2f} s, median {tm:.2f} s "
          "(target 5 s)")
    t = time.perf_counter()
    g = geolocation_grid(scene, step=32, check=True)
    t = time.perf_counter() - t
    print(f"  with the error check at every cell centre: {t:.2f} s; interpolation error "
          f"max {g.max_error_m:.2e} m ({g.max_error_px:.2e} px), RMS {g.rms_error_m:.2e} m")


if __name__ == "__main__":
    main()
