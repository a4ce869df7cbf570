"""Where the time of robots side by side on one GPU goes (issue: concurrent robots).

    python benchmarks/gpu/diag_streams.py --device cuda:0 [--trial-s 6] [--out DIR]
    python benchmarks/gpu/diag_streams.py --device cpu --trial-s 1.5 --batch 4   # a dry run of the script

`bench_side_by_side.py` gives the ratio; this script says why it is what it is, with
CUDA events (device clock) and the host's clock, in one run:

1. A Warp-only probe: three streams, each replaying a captured graph of `--kernels`
   tiny launches (160 threads each, the size of a generation's batch), one after
   another against all at once. If this ratio is ~1 too, the card's front end (its
   rate of kernel launches) is what bounds graphs of small kernels, not our code.
2. The robots' episodes (one `EpisodeEvaluator` each, on its own stream), each way
   timed per robot: how long `start` holds the host, and the interval the trial
   occupies on the device (events recorded on its stream before and after). Ways:
   one after another; side by side as `evolve all` does it; side by side with the
   streams entered without the wait on the device's current stream
   (`ScopedStream(sync_enter=False)`); side by side with one device array made and
   dropped in each `start` (what the episodes did before `GenomeBatch.load`: Warp
   frees on CUDA's legacy default stream, which waits for every other stream).
3. The nodes of each robot's captured "period" graph (kernels per control period).

Prints a table and writes diag-streams-<time>.json to `--out`.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import warp as wp

from fgrn_warp.config import load_experiment, robot_experiment, with_trial_seconds
from fgrn_warp.devices import device_description, init_warp
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.ga import initial_genomes
from fgrn_warp.sim.episode import Episode


@wp.kernel
def _tiny(a: wp.array(dtype=wp.float32)):
    i = wp.tid()
    a[i] = a[i] * 0.999 + 1.0


def _event(device):
    return wp.Event(device, enable_timing=True)


def probe(device, n_streams: int, kernels: int, dim: int) -> dict:
    """Graphs of tiny kernels on several streams: one after another vs all at once."""
    streams = [wp.Stream(device) for _ in range(n_streams)]
    arrays = [wp.zeros(dim, dtype=wp.float32, device=device) for _ in range(n_streams)]
    graphs = []
    for s, a in zip(streams, arrays):
        with wp.ScopedStream(s):
            wp.launch(_tiny, dim=dim, inputs=[a], device=device)  # load the module
            with wp.ScopedCapture(device=device) as cap:
                for _ in range(kernels):
                    wp.launch(_tiny, dim=dim, inputs=[a], device=device)
        graphs.append(cap.graph)
    for s, g in zip(streams, graphs):
        wp.capture_launch(g, stream=s)
    wp.synchronize_device(device)
    t = time.perf_counter()
    for s, g in zip(streams, graphs):
        wp.capture_launch(g, stream=s)
        wp.synchronize_stream(s)
    seq = time.perf_counter() - t
    t = time.perf_counter()
    for s, g in zip(streams, graphs):
        wp.capture_launch(g, stream=s)
    launched = time.perf_counter() - t
    for s in streams:
        wp.synchronize_stream(s)
    tog = time.perf_counter() - t
    return {
        "streams": n_streams,
        "kernels_per_graph": kernels,
        "threads_per_kernel": dim,
        "one_after_another_s": seq,
        "side_by_side_s": tog,
        "side_by_side_launch_s": launched,
        "ratio": tog / seq,
        "us_per_kernel_alone": seq / (n_streams * kernels) * 1e6,
    }


def graph_nodes(graph) -> int | None:
    """Nodes of a captured CUDA graph (driver API), or None where it cannot be read."""
    try:
        lib = ctypes.CDLL("libcuda.so.1")
        n = ctypes.c_size_t(0)
        ptr = graph.graph.value if hasattr(graph.graph, "value") else graph.graph
        if lib.cuGraphGetNodes(ctypes.c_void_p(ptr), None, ctypes.byref(n)) != 0:
            return None
        return int(n.value)
    except Exception:  # noqa: BLE001 - a diagnostic: report what can be read
        return None


def run_way(way: str, evaluators: dict, genomes: dict, device) -> dict:
    """One way of running every robot's batch, timed per robot on both clocks (on a
    CPU, the host's only: a dry run of the script)."""
    cuda = device.is_cuda
    ref = _event(device) if cuda else None
    if cuda:
        device.stream.record_event(ref)
        wp.synchronize_event(ref)
    t0 = time.perf_counter()
    rows, pending = {}, {}
    for robot, ev in evaluators.items():
        begin, end = (_event(device), _event(device)) if cuda else (None, None)
        if cuda:
            ev.stream.record_event(begin)
        t = time.perf_counter()
        job = ev.start(genomes[robot])
        host = time.perf_counter() - t
        if cuda:
            ev.stream.record_event(end)
        rows[robot] = {"host_start_s": host, "host_started_at_s": t - t0}
        pending[robot] = (job, begin, end)
        if way == "one after another":
            job.result()
    for job, _, _ in pending.values():
        job.result()
    wall = time.perf_counter() - t0
    for robot, (_, begin, end) in pending.items():
        elapsed = (lambda e: wp.get_event_elapsed_time(ref, e) / 1e3) if cuda else (lambda e: float("nan"))
        rows[robot]["device_begin_s"] = elapsed(begin)
        rows[robot]["device_end_s"] = elapsed(end)
        rows[robot]["device_busy_s"] = rows[robot]["device_end_s"] - rows[robot]["device_begin_s"]
    return {"way": way, "wall_s": wall, "robots": rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--robots", default="two_wheeler,quadruped,crawler")
    parser.add_argument("--batch", type=int, default=160)
    parser.add_argument("--trial-s", type=float, default=6.0, help="trial length (s); the graphs are per period")
    parser.add_argument("--kernels", type=int, default=20000, help="kernels per graph in the Warp-only probe")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)

    device = wp.get_device(init_warp(args.device))
    cuda = device.is_cuda
    record = {
        "device": device_description(device),
        "mempool": wp.is_mempool_enabled(device) if cuda else None,
        "default_stream_blocking": getattr(device.stream, "is_blocking", None) if cuda else None,
        "verify_cuda": wp.config.verify_cuda,
    }
    print(f"device: {record['device']}; mempool {record['mempool']}; verify_cuda {record['verify_cuda']}")
    if not cuda:
        print("no CUDA device: a dry run (no probe, no device clock)")

    record["probe"] = probe(device, 3, args.kernels, args.batch) if cuda else None
    p = record["probe"] or {}
    if cuda:
        print(
            f"Warp-only probe, 3 graphs x {args.kernels} kernels: one after another {p['one_after_another_s']:.3f} s, "
            f"side by side {p['side_by_side_s']:.3f} s (launch {p['side_by_side_launch_s']:.4f} s), "
            f"ratio {p['ratio']:.2f}; {p['us_per_kernel_alone']:.2f} us a kernel alone"
        )

    robots = args.robots.split(",")
    evaluators, genomes = {}, {}
    for k, robot in enumerate(robots):
        config = with_trial_seconds(
            load_experiment(robot_experiment(robot), values={"device": str(device)}), args.trial_s
        )
        evaluators[robot] = make_evaluator(config, 1)
        rng = np.random.default_rng([0, k])
        batch = []
        while len(batch) < args.batch:
            batch += initial_genomes(rng, config.ga, config.genome.environmental_genes)
        genomes[robot] = batch[: args.batch]
    t = time.perf_counter()
    for robot in robots:
        evaluators[robot].evaluate(genomes[robot])
    print(f"warm-up (compile, capture) {time.perf_counter() - t:.1f} s")
    record["period_graph_nodes"] = {
        robot: graph_nodes(ev.episode(args.batch)._graphs.get("period")) for robot, ev in evaluators.items()
    }
    print(f"nodes of the captured period graph: {record['period_graph_nodes']}")

    ways = []
    for way in ("one after another", "side by side", "one after another", "side by side"):
        ways.append(run_way(way, evaluators, genomes, device))
    original = Episode._on_stream
    Episode._on_stream = lambda self: (
        contextlib.nullcontext() if self.stream is None else wp.ScopedStream(self.stream, sync_enter=False)
    )
    try:
        ways.append(run_way("side by side, sync_enter=False", evaluators, genomes, device))
    finally:
        Episode._on_stream = original
    # What the episodes did before GenomeBatch.load: a device array made and dropped in
    # each start (Warp frees it on the legacy default stream, which waits for all others).
    prepare = Episode._prepare

    def prepare_and_free(self, *args):
        n = prepare(self, *args)
        wp.zeros(1024, dtype=wp.float32, device=self.device)  # freed at once
        return n

    Episode._prepare = prepare_and_free
    try:
        ways.append(run_way("side by side, one device array freed per start", evaluators, genomes, device))
    finally:
        Episode._prepare = prepare
    record["ways"] = ways
    for w in ways:
        print(f"{w['way']}: wall {w['wall_s']:.3f} s")
        for robot, r in w["robots"].items():
            print(
                f"   {robot:12s} host start {r['host_start_s']:7.3f} s (at {r['host_started_at_s']:6.3f})   "
                f"device {r['device_begin_s']:7.3f} .. {r['device_end_s']:7.3f} s  busy {r['device_busy_s']:6.3f} s"
            )
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"diag-streams-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(record, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
