"""GCPs for trying `pbsensor refine` on a real product: ground points from the
product's own vendor RPC (e.g. the RPB block of a WorldView ISD), image points shifted
by a known offset.

    python examples/real_products/gcps_from_rpc.py PRODUCT.XML -o gcps.csv --shift 3,-2

The physical model of the product agrees with its RPC to well under a pixel, so the
shift is what the refinement has to find: `pbsensor refine --scene PRODUCT.XML --gcp
gcps.csv -o refined.json` brings the residuals from about |shift| to a fraction of a
pixel.  The file is written to a temporary and renamed (nothing half-written).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

import pbsensor
from pbsensor.errors import PbsensorError
from pbsensor.io.rpc_files import read_rpc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("product", help="product metadata file holding a vendor RPC")
    ap.add_argument("-o", "--output", required=True, help="GCP CSV to write")
    ap.add_argument("--shift", default="3,-2", help="image shift 'rows,cols' (px)")
    ap.add_argument("-n", type=int, default=16, help="number of GCPs (default 16)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    try:
        d_row, d_col = (float(v) for v in a.shift.split(","))
        scene = pbsensor.load_scene(a.product)
        rpc = read_rpc(a.product)
    except (PbsensorError, ValueError) as exc:
        print(f"gcps_from_rpc: {exc}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(a.seed)
    row = rng.uniform(0.08, 0.92, a.n) * (scene.n_rows - 1)
    col = rng.uniform(0.08, 0.92, a.n) * (scene.n_cols - 1)
    h = rpc.height_off + rng.uniform(-0.5, 0.5, a.n) * rpc.height_scale
    lon, lat = rpc.localize(row, col, h)
    out = os.path.abspath(a.output)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(out), prefix=".gcps-", suffix=".csv")
    with os.fdopen(fd, "w") as f:
        f.write("id,row,col,lon,lat,h\n")
        for k in range(a.n):
            f.write(
                f"G{k + 1},{row[k] + d_row:.4f},{col[k] + d_col:.4f},"
                f"{lon[k]:.9f},{lat[k]:.9f},{h[k]:.3f}\n"
            )
    os.replace(tmp, out)
    print(f"{a.n} GCPs written to {a.output} (image shift {d_row:+g}, {d_col:+g} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
