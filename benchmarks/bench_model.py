"""Benchmark of the core model as ratios to yardsticks measured in the same process.

pbsensor's ``localize`` / ``project`` on the demo scene (1e6 random points) against, on
the real Pléiades RPC in ``$PBSENSOR_SHARED/data/vendor_rpc/rpc_PLEIADES.xml`` (read
there, never copied): GDAL's RPC transformer through osgeo (``gdal.Transformer``,
METHOD=RPC) and through rasterio (``RPCTransformer``), and rpcm (``localization`` /
``projection``).  Every measurement is the best of interleaved rounds (the machine is
shared), with 1 thread and with all cores; the 1 → N thread scaling; and the memory of
streaming 1e8 points through ``localize`` (a fresh process, peak RSS above its start
and tracemalloc's peak).

Targets (ratios only, no absolute speed):
  1 thread   localize >= 2.5x rpcm and >= 5x GDAL; project >= 1.5x rpcm and >= 3x GDAL
  N threads  the same times the scaling target, 0.85 x N (1.7 on 2 cores)
The scaling is printed next to that of plain numpy arithmetic over the same chunks
and pool (no model code): the machine's own ceiling for streaming numpy code, which
on a shared 2-core VM moves with the other tenants (1.6x .. 1.9x); and next to that
of a compute-bound operation (arctan2) on the same pool, which tells the pool's
overhead (both low) from arithmetic units or memory shared by the cores (arctan2
near N, streaming arithmetic lower).  And next to the hard ceiling: the same 1-thread
``localize`` / ``project`` call run by N forked processes at once (no GIL, no shared
buffers), whose aggregate speed-up is the most that any threading of that code can
give on this machine at that moment.
  memory     streaming 1e8 points: < 200 MB above the inputs and outputs
Exit status 1 when a target is missed, 0 otherwise (yardsticks not installed: skipped).

Run:  .venv/bin/python benchmarks/bench_model.py [--n 1000000] [--rounds 5] [--stream 1e8]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import pbsensor
from pbsensor._parallel import resolve_workers, run_chunks
from pbsensor.sensor._compiled import ENV_VAR as JIT_VAR
from pbsensor.sensor._compiled import kernels

HERE = Path(__file__).resolve().parent
_SHARED = (
    [Path(os.environ["PBSENSOR_SHARED"])]
    if os.environ.get("PBSENSOR_SHARED")
    else [HERE.parent.parent / "shared", HERE.parent.parent.parent / "shared"]
)
VENDOR = next(
    (p for p in (s / "data" / "vendor_rpc" / "rpc_PLEIADES.xml" for s in _SHARED) if p.exists()),
    _SHARED[0] / "data" / "vendor_rpc" / "rpc_PLEIADES.xml",
)
SCALING_PER_CORE = 0.85
TARGETS_1T = {  # (operation, yardstick): minimum ratio with one thread
    ("localize", "rpcm"): 2.5,
    ("localize", "GDAL osgeo"): 5.0,
    ("localize", "GDAL rasterio"): 5.0,
    ("project", "rpcm"): 1.5,
    ("project", "GDAL osgeo"): 3.0,
    ("project", "GDAL rasterio"): 3.0,
}
STREAM_LIMIT_MB = 200.0


def yardsticks(rng, n):
    """{name: (localize_fn, project_fn)} on the vendor RPC, for the ones installed."""
    out = {}
    if not VENDOR.exists():
        print(f"  yardsticks skipped: {VENDOR} not found (set PBSENSOR_SHARED)")
        return out, None
    from pbsensor.io.rpc_files import read_rpc
    from pbsensor.sensor.rpc import rpc_to_gdal_metadata

    rpc = read_rpc(VENDOR)
    md = rpc_to_gdal_metadata(rpc)
    line = rng.uniform(0, rpc.extent_rows - 1, n)
    samp = rng.uniform(0, rpc.extent_cols - 1, n)
    z = rpc.height_off + rng.uniform(-0.5, 0.5, n) * rpc.height_scale
    lon, lat = rpc.localize(line, samp, z)
    try:
        import rpcm

        m = rpcm.rpc_from_rpc_file(str(VENDOR))
        out["rpcm"] = (
            lambda: m.localization(samp, line, z),
            lambda: m.projection(lon, lat, z),
        )
    except ImportError as exc:
        print(f"  rpcm yardstick skipped: {exc}")
    try:
        from osgeo import gdal

        gdal.UseExceptions()
        ds = gdal.GetDriverByName("MEM").Create("", rpc.extent_cols, rpc.extent_rows, 1)
        ds.SetMetadata(md, "RPC")
        tr = gdal.Transformer(ds, None, ["METHOD=RPC"])
        pix = np.stack([samp + 0.5, line + 0.5, z], axis=1)
        geo = np.stack([lon, lat, z], axis=1)
        out["GDAL osgeo"] = (
            lambda: tr.TransformPoints(0, pix),
            lambda: tr.TransformPoints(1, geo),
        )
        out["_keep"] = (ds, tr)
    except ImportError as exc:
        print(f"  GDAL (osgeo) yardstick skipped: {exc}")
    try:
        from rasterio.rpc import RPC as RioRPC
        from rasterio.transform import RPCTransformer

        rtr = RPCTransformer(RioRPC.from_gdal(md))
        out["GDAL rasterio"] = (
            lambda: rtr.xy(line, samp, z, offset="center"),
            lambda: rtr.rowcol(lon, lat, z, op=lambda v: v),
        )
        out["_keep_rio"] = (rtr, None)
    except ImportError as exc:
        print(f"  GDAL (rasterio) yardstick skipped: {exc}")
    return out, rpc


def numpy_stream(x, y, out, workers, chunk=1 << 16):
    """The machine's own yardstick for thread scaling: plain numpy element-wise
    arithmetic (products, sums, a square root: the mix of ``localize``) over the same
    chunks and thread pool as the model, no model code.  Its 1 -> N scaling is what
    this machine gives streaming numpy code at that moment (memory bandwidth and
    caches shared by the cores, other tenants of the host)."""

    def kernel(sl, w):
        m = sl.stop - sl.start
        a, b = w[0, :m], w[1, :m]
        xs, ys = x[sl], y[sl]
        np.multiply(xs, ys, out=a)
        a += xs
        np.multiply(a, a, out=b)
        b += ys
        a *= ys
        b += a
        np.sqrt(b, out=out[sl])

    run_chunks(kernel, x.size, chunk, scratch=lambda: np.empty((2, chunk)), workers=workers)


def numpy_arctan2(x, y, out, workers, chunk=1 << 16):
    """The same chunks and pool doing a compute-bound operation (``arctan2``, tens of
    ns per element): the contrast that tells a pool's overhead (both low) from
    shared arithmetic units or memory (arctan2 high, streaming low)."""

    def kernel(sl, _w):
        np.arctan2(x[sl], y[sl], out=out[sl])

    run_chunks(kernel, x.size, chunk, workers=workers)


def process_ceiling(fn, workers, rounds, reps=2):
    """The machine's ceiling for running ``fn`` (a 1-thread call) ``workers`` times at
    once: in each round ``fn`` runs ``reps`` times alone, then ``workers`` forked
    processes (no GIL, no shared buffers: copies of this process) each run it ``reps``
    times, released together.  Returns the aggregate speed-up ``workers * alone /
    wall`` (best alone time and best wall time over the rounds), None without
    ``os.fork``: what independent copies of the same code get from the cores, the most
    any threading of it can give on this machine now."""
    if not hasattr(os, "fork") or workers < 2:
        return None
    best_alone = best_wall = np.inf
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(reps):
            fn()
        best_alone = min(best_alone, time.perf_counter() - t)
        go_r, go_w = os.pipe()
        done = []
        for _ in range(workers):
            rd, wr = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: warm up, wait for the start, work, report, leave
                status = 1
                try:
                    os.close(rd)
                    fn()  # first-touch page faults of a fresh process
                    os.write(wr, b"r")
                    os.read(go_r, 1)
                    for _ in range(reps):
                        fn()
                    os.write(wr, b"k")
                    status = 0
                finally:
                    os._exit(status)
            os.close(wr)
            done.append((pid, rd))
        ready = all(os.read(rd, 1) == b"r" for _, rd in done)
        t = time.perf_counter()
        os.write(go_w, b"x" * workers)
        ok = ready and all(os.read(rd, 1) == b"k" for _, rd in done)
        wall = time.perf_counter() - t
        for pid, rd in done:
            os.waitpid(pid, 0)
            os.close(rd)
        os.close(go_r)
        os.close(go_w)
        if not ok:
            raise RuntimeError("a benchmark child process failed")
        best_wall = min(best_wall, wall)
    return workers * best_alone / best_wall


def best_times(fns, rounds):
    """{name: (best, median)} over ``rounds`` interleaved rounds of every function."""
    times = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    return {k: (min(v), float(np.median(v))) for k, v in times.items()}


_STREAM_CHILD = r"""
import resource, sys, time, tracemalloc
import numpy as np, pbsensor
from pbsensor.gis.stream import localize_blocks
total, block = int(float(sys.argv[1])), 1 << 20
m = pbsensor.load_scene("demo").model
m.localize(np.zeros(4096), np.zeros(4096))
def rss_mb():
    with open("/proc/self/status") as f:
        for ln in f:
            if ln.startswith("VmHWM:"):
                return int(ln.split()[1]) / 1024.0
base = rss_mb()
def blocks():
    rng = np.random.default_rng(0)
    left = total
    while left > 0:
        k = min(block, left); left -= k
        yield rng.uniform(0, 35713, k), rng.uniform(0, 29999, k), rng.uniform(0, 3000, k)
trace = len(sys.argv) > 2
if trace:
    tracemalloc.start()
t = time.perf_counter(); n = 0; lon_sum = 0.0
for lon, lat, st in localize_blocks(m, blocks()):
    n += lon.size; lon_sum += float(lon.sum())
dt = time.perf_counter() - t
peak = tracemalloc.get_traced_memory()[1] / 1e6 if trace else float("nan")
print(n, dt, rss_mb() - base, peak)
"""


def stream_memory(total, trace=False):
    args = [sys.executable, "-c", _STREAM_CHILD, str(total)] + (["trace"] if trace else [])
    r = subprocess.run(args, capture_output=True, text=True, check=True)
    n, dt, rss, peak = r.stdout.split()
    return int(n), float(dt), float(rss), float(peak)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--stream", type=float, default=1e8, help="points streamed (0: skip)")
    args = ap.parse_args(argv)
    n, nw = args.n, resolve_workers(None)
    rng = np.random.default_rng(2015)
    scene = pbsensor.load_scene("demo")
    m = scene.model
    row = rng.uniform(0, scene.n_rows - 1, n)
    col = rng.uniform(0, scene.n_cols - 1, n)
    h = rng.uniform(-500, 9000, n)
    t0 = time.perf_counter()
    jit = kernels()  # numba's compiled kernels (loaded from its cache), if installed
    t_jit = time.perf_counter() - t0
    t0 = time.perf_counter()
    m.localize(row[:1], col[:1], h[:1])  # the row table
    m.project(0.0, 0.0, 0.0)  # the initial-projection polynomial
    setup = time.perf_counter() - t0
    lon, lat = m.localize(row, col, h)

    ys, rpc = yardsticks(np.random.default_rng(7), n)
    fns = {
        ("localize", 1): lambda: m.localize(row, col, h, workers=1),
        ("localize", nw): lambda: m.localize(row, col, h, workers=nw),
        ("project", 1): lambda: m.project(lon, lat, h, workers=1),
        ("project", nw): lambda: m.project(lon, lat, h, workers=nw),
    }
    sx, sy, sout = row / scene.n_rows, col / scene.n_cols, np.empty(n)
    for w in sorted({1, nw}):
        fns[("numpy stream", w)] = lambda w=w: [numpy_stream(sx, sy, sout, w) for _ in range(8)]
        fns[("numpy arctan2", w)] = lambda w=w: numpy_arctan2(sx, sy, sout, w)
    if rpc is not None:  # pbsensor's own RPC on the vendor file, for information
        rz = rpc.height_off + rng.uniform(-0.5, 0.5, n) * rpc.height_scale
        rlon = rpc.long_off + rng.uniform(-0.5, 0.5, n) * rpc.long_scale
        rlat = rpc.lat_off + rng.uniform(-0.5, 0.5, n) * rpc.lat_scale
        fns[("RPC project", 1)] = lambda: rpc.project(rlon, rlat, rz, workers=1)
        fns[("RPC project", nw)] = lambda: rpc.project(rlon, rlat, rz, workers=nw)
    for name, (fl, fp) in ys.items():
        if not name.startswith("_"):
            fns[("localize", name)] = fl
            fns[("project", name)] = fp
    bt = best_times(fns, args.rounds)
    ceiling = {
        op: process_ceiling(fns[(op, 1)], nw, max(3, args.rounds)) for op in ("localize", "project")
    }
    r2, c2, st = m.project(lon, lat, h, return_status=True)
    err = float(np.hypot(r2 - row, c2 - col).max())

    cpu = "unknown CPU"
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    print(
        f"pbsensor {pbsensor.__version__}, numpy {np.__version__}, python "
        f"{sys.version.split()[0]}; {cpu}, {len(os.sched_getaffinity(0))} cores available, "
        f"load average {os.getloadavg()[0]:.2f}; N = {nw} threads"
    )
    print(
        f"demo scene {scene.n_rows} x {scene.n_cols} px, {n:.0e} random points, h in "
        f"[-500, 9000] m; best of {args.rounds} interleaved rounds (median in brackets); "
        f"model set-up {setup * 1e3:.0f} ms (P0 degree {m.initial_projection.degree})"
    )
    if jit is not None:
        import numba

        how = f"numba {numba.__version__} compiled kernels, loaded in {t_jit:.1f} s"
    else:
        how = f"numpy path (no numba, or {JIT_VAR}=0)"
    print(f"  localize / project: {how}")
    print(f"  round trip project(localize(.)): max {err:.1e} px, {int(st.any())} failed")
    missed = []

    def check(label, value, target):
        ok = value >= target
        if not ok:
            missed.append(label)
        return f"{value:6.2f}x  (target >= {target:.2f}x)  {'OK' if ok else 'MISSED'}"

    scal_target = SCALING_PER_CORE * nw if nw > 1 else 1.0
    print("scaling 1 -> N threads (same process, same points):")
    scal = {}
    for op in ("localize", "project"):
        s = bt[(op, 1)][0] / bt[(op, nw)][0]
        scal[op] = s
        if nw > 1:
            print(f"  {op:9s} {check(f'{op} scaling', s, scal_target)}")
        else:
            print(f"  {op:9s} one core available: no scaling measured")
    for op in ("localize", "project"):
        agg = ceiling[op]
        if agg is not None:
            print(
                f"  {op:9s} {nw} independent processes at once, 1 thread each (no GIL, "
                f"nothing shared: the most threads can give here now): {agg:.2f}x "
                f"aggregate; threads reach {scal[op] / agg:.0%} of it"
            )
    for op in ("RPC project",):
        if (op, nw) in bt and nw > 1:
            print(f"  {op:9s} {bt[(op, 1)][0] / bt[(op, nw)][0]:6.2f}x  (for information)")
    if nw > 1:
        ceiling = bt[("numpy stream", 1)][0] / bt[("numpy stream", nw)][0]
        atan = bt[("numpy arctan2", 1)][0] / bt[("numpy arctan2", nw)][0]
        print(
            f"  numpy element-wise arithmetic alone, same chunks and pool (what this "
            f"machine gives streaming numpy code now): {ceiling:.2f}x; numpy arctan2 "
            f"(compute-bound) {atan:.2f}x"
        )
    print("ratios, time of the yardstick / time of pbsensor:")
    for op in ("localize", "project"):
        for name in [k for k in ys if not k.startswith("_")]:
            t_y = bt[(op, name)][0]
            r1 = t_y / bt[(op, 1)][0]
            rn = t_y / bt[(op, nw)][0]
            tgt = TARGETS_1T[(op, name)]
            print(f"  {op:9s} vs {name:14s} 1 thread  {check(f'{op}/{name} 1t', r1, tgt)}")
            if nw > 1:
                tgt_n = tgt * scal_target
                print(f"  {op:9s} vs {name:14s} {nw} threads {check(f'{op}/{name} Nt', rn, tgt_n)}")
    if ("RPC project", 1) in bt and ("project", "rpcm") in bt:
        r_rpc = bt[("project", "rpcm")][0] / bt[("RPC project", 1)][0]
        print(
            "pbsensor's RPC class on the same vendor RPC (for information): project "
            f"{r_rpc:.2f}x rpcm with 1 thread"
        )
    print("absolute times (s, best [median]) for the record, not checked:")
    for k, (b, md) in bt.items():
        print(f"  {k[0]:12s} {str(k[1]):14s} {b:.4f} [{md:.4f}]")

    if args.stream > 0:
        total, dt, rss, _ = stream_memory(args.stream)
        _, _, _, traced = stream_memory(min(args.stream, 1e7), trace=True)
        ok = rss < STREAM_LIMIT_MB
        if not ok:
            missed.append("stream memory")
        print(
            f"streaming {total:.0e} points through localize (localize_blocks, blocks of "
            f"2**20, generated and reduced on the fly): peak RSS +{rss:.0f} MB above the "
            f"start (target < {STREAM_LIMIT_MB:.0f} MB) {'OK' if ok else 'MISSED'}; "
            f"tracemalloc peak {traced:.0f} MB (1e7 points); {dt:.1f} s"
        )
    if missed:
        print(f"MISSED: {', '.join(missed)}")
        return 1
    print("all targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
