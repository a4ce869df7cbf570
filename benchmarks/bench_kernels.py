"""Kernel benchmark: rasterisations/s and cell-ticks/s of the FGRN Warp kernels on every
available device, beside the NumPy reference, measured in one run.

    make bench-kernels            # or: python benchmarks/bench_kernels.py [--device cpu]

Cells come 8 to a genome (a quadruped's modules) with Table 1 genomes (19 genes). The
result goes to benchmarks/results/kernels-<device>-<time>.json and a table is printed.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from datetime import UTC, datetime
from functools import partial
from pathlib import Path

import numpy as np
import warp as wp
from episode_hooks import bytes_per_cell_tick  # benchmarks/episode_hooks.py, beside this script

from fgrn_warp.devices import device_description, init_warp
from fgrn_warp.fgrn import genome as G
from fgrn_warp.fgrn import kernels as K
from fgrn_warp.fgrn import types as T
from fgrn_warp.fgrn.reference import ReferenceCell, rasterise

CELLS_PER_GENOME = 8
N_INPUTS = 9
RESULTS = Path(__file__).resolve().parent / "results"


def make_batch(n_cells: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    n_genomes = max(1, n_cells // CELLS_PER_GENOME)
    genomes = [G.random_genome(rng) for _ in range(n_genomes)]
    owner = np.arange(n_cells) % n_genomes
    inputs = rng.integers(0, 2, (n_cells, N_INPUTS)).astype(np.float64)
    inputs[:, 0] = 1.0
    return genomes, owner, inputs


def timed(fn, device, min_seconds=0.5, max_reps=1000):
    """Best-of-blocks seconds per call of `fn` (synchronised on the device)."""
    fn()
    wp.synchronize_device(device)
    reps, best = 1, float("inf")
    start = time.perf_counter()
    while True:
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        wp.synchronize_device(device)
        best = min(best, (time.perf_counter() - t0) / reps)
        if time.perf_counter() - start > min_seconds or reps >= max_reps:
            return best
        reps = min(reps * 2, max_reps)


def graphed(fn, device):
    """`fn` captured once as a CUDA graph and replayed (launch overhead out of the
    timing, as the episode runs its stages); on the CPU `fn` itself."""
    if not wp.get_device(device).is_cuda:
        return fn
    with wp.ScopedCapture(device=device) as capture:
        fn()
    return lambda: wp.capture_launch(capture.graph)


def copy_bandwidth(device) -> float:
    """Achieved device-to-device copy bandwidth in bytes/s (read + write), as the yardstick."""
    n = 1 << 28 if wp.get_device(device).is_cuda else 1 << 25
    a = wp.zeros(n, dtype=wp.uint8, device=device)
    b = wp.zeros(n, dtype=wp.uint8, device=device)
    seconds = timed(lambda: wp.copy(b, a), device, min_seconds=0.3)
    return 2 * n / seconds


def bench_kernels(device: str, sizes: list[int]) -> list[dict]:
    rows = []
    for n in sizes:
        genomes, owner, inputs = make_batch(n)
        batch = K.put_genomes(genomes, device=device)
        proteins = batch.n_genomes * batch.max_genes * 2
        raster_s = timed(partial(K.rasterise_genomes, batch), device, min_seconds=0.3)
        cells = T.CellState.create(batch, owner)
        x = wp.array(inputs, dtype=wp.float64, device=device)
        tick_s = timed(graphed(partial(K.tick, batch, cells, x), device), device, min_seconds=0.5)
        rows.append(
            {
                "device": device,
                "cells": n,
                "genomes": batch.n_genomes,
                "rasterisations_per_s": proteins / raster_s,
                "cell_ticks_per_s": n / tick_s,
                "tick_seconds": tick_s,
                "graph": wp.get_device(device).is_cuda,
                "bytes_per_cell_tick": bytes_per_cell_tick(batch, N_INPUTS, n / batch.n_genomes),
            }
        )
        print(
            f"  {device:7s} {n:>8d} cells: {n / tick_s:12.4g} cell-ticks/s, {proteins / raster_s:10.4g} rasters/s",
            flush=True,
        )
    return rows


def bench_reference(sizes: list[int], measured_up_to: int, passes: int = 3) -> list[dict]:
    """The NumPy reference's rate per size (best of `passes` ticks of all cells; sizes
    beyond `measured_up_to` take the rate measured at that size)."""
    rows, measured = [], {}
    for n in sizes:
        m = min(n, measured_up_to)
        if m not in measured:
            genomes, owner, inputs = make_batch(m)
            windows = np.vstack([g.promoter for g in genomes[:50]] + [g.coding for g in genomes[:50]])
            t0 = time.perf_counter()
            for w in windows:
                rasterise(w)
            raster_rate = len(windows) / (time.perf_counter() - t0)
            # Rasterise each genome once (as the kernels do); its cells share the rasters.
            rasters = {g: (lambda c: (c.promoter, c.coding))(ReferenceCell(genomes[g])) for g in set(owner.tolist())}
            cells = [ReferenceCell(genomes[g], rasters=rasters[g]) for g in owner]
            for c, cell in enumerate(cells):  # first tick (no decay) is not typical
                cell.tick(inputs[c])
            best = float("inf")
            for _ in range(passes):
                t0 = time.perf_counter()
                for c, cell in enumerate(cells):
                    cell.tick(inputs[c])
                best = min(best, time.perf_counter() - t0)
            measured[m] = (m / best, raster_rate)
        rate, raster_rate = measured[m]
        rows.append(
            {
                "device": "numpy",
                "cells": n,
                "measured_cells": m,
                "cell_ticks_per_s": rate,
                "rasterisations_per_s": raster_rate,
                "extrapolated": m < n,
                "passes": passes,
            }
        )
        print(
            f"  numpy   {n:>8d} cells: {rate:12.4g} cell-ticks/s{f' (rate measured on {m} cells)' if m < n else ''}",
            flush=True,
        )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", help="only this Warp device (default: cpu and cuda when present)")
    parser.add_argument("--max-cells", type=int, help="largest batch (default 1e5, 1e6 on a GPU)")
    parser.add_argument(
        "--reference-cells",
        type=int,
        default=10_000,
        help="largest batch the NumPy reference is timed on (default 1e4)",
    )
    parser.add_argument("--out", type=Path, help="result JSON (default under benchmarks/results/)")
    args = parser.parse_args(argv)

    init_warp("cpu")
    devices = [init_warp(args.device)] if args.device else ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
    results = {
        "host": platform.node(),
        "python": sys.version.split()[0],
        "warp": wp.__version__,
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "devices": {},
        "rows": [],
    }
    for device in devices:
        top = args.max_cells or (10**6 if wp.get_device(device).is_cuda else 10**5)
        sizes = [10**k for k in range(2, 7) if 10**k <= top]
        bandwidth = copy_bandwidth(device)
        results["devices"][device] = {"name": device_description(device), "copy_bandwidth_bytes_per_s": bandwidth}
        print(f"{device_description(device)}: copy bandwidth {bandwidth / 1e9:.1f} GB/s", flush=True)
        results["rows"] += bench_kernels(device, sizes)
    sizes = sorted({r["cells"] for r in results["rows"]})
    results["rows"] += bench_reference(sizes, args.reference_cells)

    reference = {r["cells"]: r for r in results["rows"] if r["device"] == "numpy"}
    from rich.console import Console
    from rich.table import Table

    table = Table(title="FGRN kernels: cell-ticks/s (8 cells per genome, 19 genes, 9 inputs)")
    for col in ("device", "cells", "cell-ticks/s", "rasters/s", "vs numpy", "bytes/cell-tick", "of copy bandwidth"):
        table.add_column(col, justify="right")
    for r in results["rows"]:
        ref = reference[r["cells"]]
        if r["device"] == "numpy":
            speedup, frac, nbytes = "1", "", ""
        else:
            r["speedup_vs_numpy"] = r["cell_ticks_per_s"] / ref["cell_ticks_per_s"]
            bw = results["devices"][r["device"]]["copy_bandwidth_bytes_per_s"]
            nb = r["bytes_per_cell_tick"]
            r["bandwidth_fraction"] = {k: r["cell_ticks_per_s"] * v / bw for k, v in nb.items()}
            frac = " / ".join(f"{r['bandwidth_fraction'][k]:.1%}" for k in ("compulsory", "upper_bound"))
            speedup, nbytes = f"{r['speedup_vs_numpy']:.1f}x", f"{nb['compulsory']} / {nb['upper_bound']}"
        name = results["devices"].get(r["device"], {}).get("name", r["device"])
        table.add_row(
            name,
            str(r["cells"]),
            f"{r['cell_ticks_per_s']:.3g}",
            f"{r['rasterisations_per_s']:.3g}",
            speedup,
            nbytes,
            frac,
        )
    Console().print(table)
    print(
        "bytes/cell-tick: compulsory (the cell's state once, the genome tables once per genome) / upper bound\n"
        "(every table read per cell, the cytoplasm reread per gene); 'of copy bandwidth' divides that traffic\n"
        "by the device-to-device copy rate measured in this run."
    )
    out = (
        args.out
        or RESULTS / f"kernels-{'-'.join(d.replace(':', '') for d in devices)}-{datetime.now():%Y%m%d-%H%M%S}.json"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
