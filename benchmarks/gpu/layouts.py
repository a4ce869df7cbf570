"""Cell-ticks/s of each layout of the FGRN tick on one device (diagnostic beside the
kernel benchmark): the per-thread layout (the CPU's default) and the per-block layout
(CUDA's default) at several block sizes, and the share of the decay/sources kernel.

    python benchmarks/gpu/layouts.py [DEVICE] [CELLS,CELLS,...] [--out FILE]
"""

import argparse
import json
import sys
from functools import partial
from pathlib import Path

import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench_kernels import graphed, make_batch, timed  # noqa: E402

from fgrn_warp.devices import device_description, init_warp  # noqa: E402
from fgrn_warp.fgrn import kernels as K  # noqa: E402
from fgrn_warp.fgrn import types as T  # noqa: E402

BLOCK_DIMS = (32, 64, 128, 256)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("device", nargs="?", default="cuda:0")
    parser.add_argument("cells", nargs="?", default="10000,100000,1000000")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    device = init_warp(args.device)
    rows = []
    print(device_description(device))
    for n in [int(s) for s in args.cells.split(",")]:
        genomes, owner, inputs = make_batch(n)
        batch = K.put_genomes(genomes, device=device)
        x = wp.array(inputs, dtype=wp.float64, device=device)
        layouts = [("per thread", {"per_block": False})]
        layouts += [(f"per block {b}", {"per_block": True, "block_dim": b}) for b in BLOCK_DIMS]
        for name, layout in layouts:
            cells = T.CellState.create(batch, owner)
            seconds = timed(graphed(partial(K.tick, batch, cells, x, **layout), device), device)
            rows.append({"cells": n, "layout": name, "cell_ticks_per_s": n / seconds, "tick_seconds": seconds})
            print(
                f"{n:>8d} cells  {name:14s} {n / seconds:10.3g} cell-ticks/s  {seconds * 1e3:8.3f} ms/tick", flush=True
            )
        cells = T.CellState.create(batch, owner)
        seconds = timed(graphed(partial(K.sources, batch, cells, x), device), device)
        rows.append({"cells": n, "layout": "_sources only", "tick_seconds": seconds})
        print(f"{n:>8d} cells  {'_sources only':14s} {'':10s}               {seconds * 1e3:8.3f} ms", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"device": device_description(device), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
