"""Per-kernel time of one FGRN tick on a device (diagnostic for the kernel benchmark)."""
import sys, time
import numpy as np
import warp as wp
sys.path.insert(0, "benchmarks")
from bench_kernels import make_batch
from fgrn_warp.fgrn import kernels as K

dev = sys.argv[1] if len(sys.argv) > 1 else "cuda:0"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 100000
wp.init()
genomes, owner, inputs = make_batch(n)
batch = K.GenomeBatch.from_genomes(genomes, device=dev)
cells = K.CellState.create(batch, owner)
x = wp.array(inputs, dtype=wp.float64, device=dev)
for _ in range(3):
    K.tick(batch, cells, x)
wp.synchronize_device(dev)
acc = {}
orig = wp.launch
def launch(k, *a, **kw):
    wp.synchronize_device(dev); t0 = time.perf_counter(); orig(k, *a, **kw); wp.synchronize_device(dev)
    acc[k.key] = acc.get(k.key, 0.0) + time.perf_counter() - t0
K.wp.launch = launch
for _ in range(10):
    K.tick(batch, cells, x)
for k, v in acc.items():
    print(f"{k:28s} {v / 10 * 1e3:8.3f} ms")
