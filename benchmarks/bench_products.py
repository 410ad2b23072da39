"""Benchmark of the GIS products (issue 4): RPC fit, footprint, geolocation grid.

Prints the times (for the record: no absolute speed target, see bench_model.py for the
ratios) and checks the accuracy target of the fit (max error <= 1e-4 px); run with
``python benchmarks/bench_products.py``.

The RPC fit's time used to depend on BLAS threading under load (0.05 .. 5 s on a shared
2-core machine with 2 OpenBLAS threads): the benchmark prints the BLAS libraries loaded
and their thread counts, and times the fit in fresh processes with 1 and 2 BLAS threads.
"""

import ctypes
import os
import subprocess
import sys
import time

import numpy as np

import pbsensor
from pbsensor.gis.footprint import footprint_feature
from pbsensor.gis.geoloc import geolocation_grid


def best_of(fn, n=5):
    times = []
    out = None
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times)), out


def blas_threads():
    """[(library, threads)] for every BLAS library loaded in this process (numpy's and
    scipy's may differ); threads None when the library has no threading API
    (reference BLAS: single-threaded)."""
    import scipy.linalg  # noqa: F401  (load scipy's BLAS too)

    libs = sorted(
        {
            ln.split()[-1]
            for ln in open("/proc/self/maps")
            if ln.split()[-1].startswith("/")
            and os.path.basename(ln.split()[-1]).startswith("lib")
            and ("blas" in ln.lower() or "mkl" in ln.lower())
        }
    )
    out = []
    for lib in libs:
        n = None
        try:
            h = ctypes.CDLL(lib)
        except OSError:
            h = None
        for sym in (
            "openblas_get_num_threads",
            "openblas_get_num_threads64_",
            "scipy_openblas_get_num_threads",
            "scipy_openblas_get_num_threads64_",
        ):
            f = getattr(h, sym, None) if h is not None else None
            if f is not None:
                f.restype = ctypes.c_int
                n = int(f())
                break
        out.append((os.path.basename(lib), n))
    return out


_CHILD = """
import time, numpy as np, pbsensor
s = pbsensor.load_scene("demo"); s.model.localize(0.0, 0.0, 0.0)
ts = []
for _ in range(7):
    t = time.perf_counter(); pbsensor.fit_rpc(s); ts.append(time.perf_counter() - t)
print(f"{min(ts):.3f} {np.median(ts):.3f} {max(ts):.3f}")
"""


def fit_time_with_threads(n):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(n), "OMP_NUM_THREADS": str(n)}
    r = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
    )
    return [float(v) for v in r.stdout.split()]


def main():
    scene = pbsensor.load_scene("demo")
    scene.model.localize(0.0, 0.0, 0.0)  # build the model's row table once

    print(
        f"CPUs: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}; "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}"
    )
    for lib, n in blas_threads():
        print(f"  BLAS {lib}: {n if n is not None else 'no threading API (1)'} thread(s)")
    tb, tm, (rpc, rep) = best_of(lambda: pbsensor.fit_rpc(scene))
    print(f"RPC fit: best {tb:.3f} s, median {tm:.3f} s ")
    for n in (1, 2):
        lo, med, hi = fit_time_with_threads(n)
        print(
            f"  in a fresh process with {n} BLAS thread(s): best {lo:.3f} s, median "
            f"{med:.3f} s, worst {hi:.3f} s"
        )
    print(f"  ground->image max {rep.g2i_max_px:.2e} px, RMS {rep.g2i_rms_px:.2e} px")
    print(
        f"  image->ground max {rep.i2g_max_px:.2e} px, RMS {rep.i2g_rms_px:.2e} px "
        f"(target max 1e-4 px)"
    )

    rng = np.random.default_rng(0)
    n = 1_000_000
    lon, lat = scene.model.localize(
        rng.uniform(0, scene.n_rows - 1, n), rng.uniform(0, scene.n_cols - 1, n), 0.0
    )
    t, _, _ = best_of(lambda: rpc.project(lon, lat, 0.0), 3)
    print(f"RPC ground->image: {t:.3f} s for {n:.0e} points")
    rr = rng.uniform(0, scene.n_rows - 1, n // 10)
    cc = rng.uniform(0, scene.n_cols - 1, n // 10)
    t, _, _ = best_of(lambda: rpc.localize(rr, cc, 0.0), 3)
    print(f"RPC image->ground (Newton): {t:.3f} s for {n // 10:.0e} points")

    tb, tm, f = best_of(lambda: footprint_feature(scene), 10)
    print(
        f"footprint (scene): best {tb * 1e3:.1f} ms, median {tm * 1e3:.1f} ms, "
        f"{f['properties']['vertices']} vertices"
    )
    tb, tm, f = best_of(lambda: footprint_feature(rpc), 10)
    print(f"footprint (RPC): best {tb * 1e3:.1f} ms, median {tm * 1e3:.1f} ms")
    polar = pbsensor.io.scene.scene_from_dict(
        {
            **pbsensor.io.scene.DEMO,
            "orbit": {
                **pbsensor.io.scene.DEMO["orbit"],
                "inclination_deg": 90.0,
                "initial_position_deg": 89.95,
            },
            "attitude": {"roll": [0.0], "pitch": [0.0], "yaw": [0.0]},
        }
    )
    tb, tm, f = best_of(lambda: footprint_feature(polar), 5)
    p = f["properties"]
    print(
        f"footprint around the pole (nadir, 0.05 deg from it): best {tb * 1e3:.1f} ms, "
        f"median {tm * 1e3:.1f} ms, {p['vertices']} vertices, max deviation "
        f"{p['border_max_deviation_px']} px"
    )

    tb, tm, g = best_of(lambda: geolocation_grid(scene, step=32, check=False), 3)
    print(
        f"geolocation grid {g.lon_deg.shape[0]} x {g.lon_deg.shape[1]} (step 32, "
        f"{scene.n_rows} x {scene.n_cols} px): best {tb:.2f} s, median {tm:.2f} s "
        "(all cores)"
    )
    t = time.perf_counter()
    g = geolocation_grid(scene, step=32, check=True)
    t = time.perf_counter() - t
    print(
        f"  with the error check at every cell centre: {t:.2f} s; interpolation error "
        f"max {g.max_error_m:.2e} m ({g.max_error_px:.2e} px), RMS {g.rms_error_m:.2e} m"
    )


if __name__ == "__main__":
    main()
