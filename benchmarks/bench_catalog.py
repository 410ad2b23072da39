"""Catalog throughput: products per second with 1 and N Dask worker processes.

Builds the STAC catalog of ``--n`` synthetic scenes (the scene JSON of tests/test_catalog.py:
three instruments, varied orbits and attitudes; footprint, view angles, geolocation
summary, and with ``--rpc`` the RPC fit) serially, and on a local Dask cluster of 1 and
N worker processes (cluster start-up excluded: the same client runs a warm-up, then
``--rounds`` timed runs, the best kept).  Checks that every run gives the same Items,
and the scaling from 1 to N workers against 0.85 x N (exit status 1 when missed).

Run:  .venv/bin/python benchmarks/bench_catalog.py [--n 240] [--rounds 3] [--rpc]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from pbsensor._parallel import resolve_workers
from pbsensor.catalog import build_catalog

SCALING_PER_WORKER = 0.85


def scene_doc(i):
    return {
        "pbsensor_scene": 1,
        "name": f"synthetic-{i:03d}",
        "instrument": {"preset": ["pleiades", "worldview2", "cbers2b_hrc"][i % 3]},
        "orbit": {
            "model": "circular",
            "node_lon_deg": -170.0 + 1.7 * (i % 200),
            "initial_position_deg": (37.0 * i) % 360.0,
        },
        "attitude": {
            "guidance": {
                "roll_deg": -20.0 + (i % 41),
                "pitch_deg": -10.0 + (i % 21),
                "heading_deg": (13.0 * i) % 360.0,
            }
        },
        "duration_s": 0.3,
        "start_time": f"2015-07-{1 + i % 28:02d}T10:{i % 60:02d}:00Z",
    }


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=240)
    ap.add_argument("--rpc", action="store_true", help="also fit an RPC per product")
    ap.add_argument("--rounds", type=int, default=3, help="timed runs per cluster (best)")
    args = ap.parse_args(argv)
    from dask.distributed import Client, LocalCluster

    nw = resolve_workers(None)
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for i in range(args.n):
            p = Path(tmp) / f"scene_{i:03d}.json"
            p.write_text(json.dumps(scene_doc(i)))
            paths.append(str(p))
        t = time.perf_counter()
        serial = build_catalog(paths, None, rpc=args.rpc, scheduler="serial")
        t_serial = time.perf_counter() - t
        rates = {}
        for k in sorted({1, nw}):
            with (
                LocalCluster(
                    n_workers=k, threads_per_worker=1, processes=True, dashboard_address=None
                ) as cluster,
                Client(cluster) as client,
            ):
                build_catalog(paths[: 2 * k], None, rpc=args.rpc, client=client)  # warm up
                dt = float("inf")
                for _ in range(args.rounds):  # the best of the rounds (a shared machine)
                    t = time.perf_counter()
                    res = build_catalog(paths, None, rpc=args.rpc, client=client)
                    dt = min(dt, time.perf_counter() - t)
            if res.items != serial.items or res.failures:
                print(f"MISSED: the {k}-worker run differs from the serial run")
                return 1
            rates[k] = args.n / dt
    print(
        f"catalog of {args.n} synthetic scenes ({'with' if args.rpc else 'without'} RPC fit), "
        f"{len(os.sched_getaffinity(0))} cores, load average {os.getloadavg()[0]:.2f}"
    )
    print(f"  serial (this process, no Dask): {args.n / t_serial:7.2f} products/s")
    for k, r in rates.items():
        print(f"  Dask LocalCluster, {k} worker process(es): {r:7.2f} products/s")
    if nw > 1:
        s = rates[nw] / rates[1]
        target = SCALING_PER_WORKER * nw
        ok = s >= target
        print(
            f"  scaling 1 -> {nw} workers: {s:.2f}x (target >= {target:.2f}x) "
            f"{'OK' if ok else 'MISSED'}"
        )
        if not ok:
            print("MISSED: catalog scaling")
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
