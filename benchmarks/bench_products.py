"""Benchmark of the GIS products (issue 4): RPC fit, footprint, geolocation grid; and
of the real products (issue 10): ``localize``/``project`` throughput of a WorldView
ProductModel against the demo scene in the same run (target: within 2x), with the
tabulated ray corrections (the default), the exact per-point corrections (the model
before the field) and none.  ``PBSENSOR_BENCH_REPEAT`` sets the repetitions (7).

Run ``python benchmarks/bench_products.py`` for everything, ``... real`` for the real
products part only (``PBSENSOR_SHARED`` locates the fixtures).

Prints the times (for the record: no absolute speed target, see bench_model.py for the
ratios) and checks the accuracy target of the fit (max error <= 1e-4 px), and the
products' 2x target like for like (against the demo on the same path: the compiled
kernels with numba, else numpy): exit status 1 when a fixture misses it; run with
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
from pbsensor.sensor._compiled import ENV_VAR as JIT_VAR
from pbsensor.sensor._compiled import kernels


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


def _points(n_rows, n_cols, n, seed):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(0, n_rows - 1, n),
        rng.uniform(0, n_cols - 1, n),
        rng.uniform(0.0, 1000.0, n),
    )


def _interleaved(models, n=300_000, repeat=7):
    """Best-of points/s of localize and project for each model, the models timed in
    turn within each repetition (the load of a shared machine drifts: interleaving keeps
    the ratios fair).  Returns [(localize pt/s, project pt/s, round-trip px)]."""
    pts = [_points(m.n_rows, m.n_cols, n, 10 + k) for k, m in enumerate(models)]
    grounds = []
    for m, (row, col, h) in zip(models, pts):
        lon, lat = m.localize(row, col, h)  # tables and P0 built here
        m.project(lon[:16], lat[:16], h[:16])
        grounds.append((lon, lat))
    best_l = [np.inf] * len(models)
    best_p = [np.inf] * len(models)
    err = [0.0] * len(models)
    for _ in range(repeat):
        for k, m in enumerate(models):
            row, col, h = pts[k]
            t = time.perf_counter()
            m.localize(row, col, h)
            best_l[k] = min(best_l[k], time.perf_counter() - t)
            t = time.perf_counter()
            r2, c2 = m.project(grounds[k][0], grounds[k][1], h)
            best_p[k] = min(best_p[k], time.perf_counter() - t)
            err[k] = float(np.nanmax(np.hypot(r2 - row, c2 - col)))
    return [(n / a, n / b, e) for a, b, e in zip(best_l, best_p, err)]


class _Sized:
    """The demo scene's model with the n_cols attribute of a product model;
    ``numpy=True``: its numpy path (``PBSENSOR_JIT=0`` during the calls)."""

    def __init__(self, scene, numpy=False):
        self.model = scene.model
        self.n_rows, self.n_cols = scene.n_rows, scene.n_cols
        self.numpy = numpy

    def _call(self, fn, a, k):
        if not self.numpy:
            return fn(*a, **k)
        old = os.environ.get(JIT_VAR)
        os.environ[JIT_VAR] = "0"
        try:
            return fn(*a, **k)
        finally:
            if old is None:
                del os.environ[JIT_VAR]
            else:
                os.environ[JIT_VAR] = old

    def localize(self, *a, **k):
        return self._call(self.model.localize, a, k)

    def project(self, *a, **k):
        return self._call(self.model.project, a, k)


def bench_real_products():
    """The product models vs the demo scene, same run, as ratios; True when every
    fixture meets the 2x target like for like."""
    from pathlib import Path

    from pbsensor.readers.worldview import read_worldview

    shared = Path(os.environ.get("PBSENSOR_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    if not (shared / "data").is_dir():
        shared = Path("/work/shared")
    path = shared / "data" / "real_metadata" / "worldview" / "wv_test1.xml"
    demo = _Sized(pbsensor.load_scene("demo"))
    t = time.perf_counter()
    wv = read_worldview(path).model
    t_read = time.perf_counter() - t
    t = time.perf_counter()
    tab = wv.table
    t_tab = time.perf_counter() - t
    print(
        f"real products: {path.name} ({wv.n_rows} x {wv.n_cols} px) read in "
        f"{t_read * 1e3:.0f} ms, row table {tab.n_cells} cells built in {t_tab * 1e3:.0f} ms"
    )
    t = time.perf_counter()
    field = wv.correction_field
    t_field = time.perf_counter() - t
    if field is not None:
        print(
            f"  correction field: {field.n_terms} terms, bound "
            f"{field.bound_rad / wv.pixel_angle_rad:.1e} px, built in {t_field * 1e3:.0f} ms"
        )
    labels = [
        "WorldView, aberration + refraction",
        "WorldView, corrections exact per point",
        "WorldView, no corrections",
    ]
    jit = kernels() is not None
    demos = [demo] + ([_Sized(pbsensor.load_scene("demo"), numpy=True)] if jit else [])
    res = _interleaved(
        demos + [wv, wv.with_exact_corrections(), wv.with_corrections(False, False)],
        repeat=int(os.environ.get("PBSENSOR_BENCH_REPEAT", "7")),
    )
    d, dn = res[0], res[len(demos) - 1]
    for label, (loc, prj) in (
        ("demo scene (sphere), compiled kernels" if jit else "demo scene (sphere)", d[:2]),
    ) + ((("demo scene (sphere), numpy path", dn[:2]),) if jit else ()):
        print(f"  {label:40s} localize {loc:9.3e} pt/s   project {prj:9.3e} pt/s")
    for label, (loc, prj, err) in zip(labels, res[len(demos) :]):
        also = (f" [{d[0] / loc:4.2f}x]", f" [{d[1] / prj:4.2f}x]") if jit else ("", "")
        print(
            f"  {label:40s} localize {loc:9.3e} pt/s ({dn[0] / loc:4.2f}x demo{also[0]})   "
            f"project {prj:9.3e} pt/s ({dn[1] / prj:4.2f}x demo{also[1]})   round trip {err:.1e} px"
        )
    print(
        "  (time per point relative to the demo scene's numpy path [and to its compiled "
        "kernels], same run, interleaved; target <= 2x)"
        if jit
        else "  (time per point relative to the demo scene, same run, interleaved; target <= 2x)"
    )
    # every fixture with its default model (WorldView: corrections on; DIMAP: off)
    real = shared / "data" / "real_metadata"
    files = [
        real / "worldview" / n
        for n in ("wv_test1.xml", "wv_test2.xml", "wv_mvp_1.xml", "wv_mvp_2.xml")
    ] + [real / "dimap_v2" / "SPOT6.XML", real / "dimap_v1" / "spot_example1.xml"]
    files = [f for f in files if f.exists()]
    models = [pbsensor.read_product(f).model for f in files]
    # the demo both ways
    res = _interleaved(demos + models, repeat=int(os.environ.get("PBSENSOR_BENCH_REPEAT", "7")))
    d, dn = res[0], res[len(demos) - 1]
    print(
        "  every fixture, its default model (same run, interleaved; time per point vs the "
        + ("demo's numpy path, and [vs its compiled kernels]):" if jit else "demo):")
    )
    missed = []
    for f, m, (loc, prj, err) in zip(files, models, res[len(demos) :]):
        corr = "corrections on" if m.corrections.any else "no corrections"
        also = (f"[{d[0] / loc:4.2f}x]", f"[{d[1] / prj:4.2f}x]") if jit else ("", "")
        print(
            f"  {f.name:22s} {corr:15s} localize {dn[0] / loc:4.2f}x {also[0]:7s}  "
            f"project {dn[1] / prj:4.2f}x {also[1]:7s}  round trip {err:.1e} px"
        )
        # the target like for like: against the demo on the same path (d: compiled
        # with numba, else numpy)
        for what, ratio in (("localize", d[0] / loc), ("project", d[1] / prj)):
            if ratio > 2.0:
                missed.append(f"{f.name} {what} {ratio:.2f}x")
    path = "compiled kernels" if jit else "numpy path"
    if missed:
        print(f"  target <= 2x of the demo ({path}, like for like) MISSED: " + ", ".join(missed))
    else:
        print(f"  target <= 2x of the demo ({path}, like for like): met on every fixture")
    return not missed


if __name__ == "__main__":
    if sys.argv[1:] != ["real"]:
        main()
    # exit status 1 when a product misses the 2x target (``bench_real_products``)
    sys.exit(0 if bench_real_products() else 1)
