"""Random genomes for kernel-vs-reference tests, wider than Table 1 on purpose."""

import numpy as np

from fgrn_warp.fgrn import genome as G

ALL_BLACK = (-0.1, 0.0, 0.05)  # a window well inside the main cardioid


def wild_genome(rng: np.random.Generator, length: int) -> G.Genome:
    """Any types in any order, windows anywhere (negative z too), some all-black
    promoters, affinities of both signs and all sizes."""
    types = rng.integers(0, 4, length)

    def windows():
        w = np.column_stack(
            [rng.uniform(-2.0, 0.8, length), rng.uniform(-1.2, 1.2, length), rng.uniform(-1.5, 1.5, length)]
        )
        pre = rng.random(length) < 0.5
        w[pre] = G.PRE_EVOLVED_WINDOWS[rng.integers(0, 10, int(pre.sum()))]
        black = rng.random(length) < 0.05
        w[black] = ALL_BLACK
        return w

    affinity = np.where(rng.random(length) < 0.5, rng.uniform(-10000, 10000, length), rng.uniform(-3000, 3000, length))
    conc = np.where(rng.random(length) < 0.3, rng.uniform(0, 5, length), rng.uniform(0, 200, length))
    return G.Genome(types, windows(), windows(), affinity, conc)


def edge_genomes(rng: np.random.Generator) -> list[G.Genome]:
    """The edge cases the kernels must get right, each a whole genome."""
    base = G.random_genome(rng)
    no_receptor = base.copy()
    no_receptor.types[no_receptor.types == G.RECEPTOR] = G.REGULATORY
    no_behaviour = base.copy()
    no_behaviour.types[no_behaviour.types == G.BEHAVIOURAL] = G.RECEPTOR
    black_promoters = base.copy()
    black_promoters.promoter[:] = ALL_BLACK
    empty = base.copy()  # no receptor, nothing regulatory present at birth: empty cytoplasm
    empty.types[:] = np.where(np.arange(len(empty)) % 2 == 0, G.BEHAVIOURAL, G.ENVIRONMENTAL)
    mirrored = base.copy()
    mirrored.promoter[:, 2] *= -1
    mirrored.coding[:, 2] *= -1
    single = G.Genome([G.BEHAVIOURAL], [G.PRE_EVOLVED_WINDOWS[0]], [G.PRE_EVOLVED_WINDOWS[1]], [-9000.0], [0.0])
    long = wild_genome(rng, 64)
    return [base, no_receptor, no_behaviour, black_promoters, empty, mirrored, single, long]
