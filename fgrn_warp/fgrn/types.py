"""The FGRN's two containers, in the style of mujoco_warp's `Model` and `Data`.

Cells belong to a batch of genomes of different lengths, held padded (structure of
arrays with a per-genome gene count):

- `GenomeBatch` (the model): what is fixed for a generation: gene tables, rasters,
  receptor masks, merge keys, and the rules each genome runs under (`FgrnOptions`, per
  genome, so one batch can hold genomes of several experiments);
- `CellState` (the data): what changes every tick: concentrations, outputs, commands.

Both are plain dataclasses of `wp.array`s; the kernels that fill and advance them, and
the host functions that launch those (`put_genomes`, `load_genomes`, `tick`), are in
`fgrn_warp.fgrn.kernels`. Here are also the constants both sides read: the gene types
as the kernels see them, the merge keys' layout and the CPU layout's chunks of pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from fgrn_warp.fgrn.genome import MAX_GENES, GeneType, Genome
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fgrn.reference import ITERATIONS, SIDE

# The gene types as the kernels read them (a Warp kernel cannot read an enum member).
REGULATORY = wp.constant(int(GeneType.REGULATORY))
BEHAVIOURAL = wp.constant(int(GeneType.BEHAVIOURAL))
RECEPTOR = wp.constant(int(GeneType.RECEPTOR))
ENVIRONMENTAL = wp.constant(int(GeneType.ENVIRONMENTAL))
PADDING = -1  # gene type of the unused slots of a padded genome
KEY_SHIFT = 65536  # merge key = value * KEY_SHIFT + priority (fgrn_warp.fgrn.kernels)
CHUNK = 16  # pixels per vector in the CPU merge (rows of keys are padded to a multiple)
key_chunk = wp.types.vector(length=CHUNK, dtype=wp.int32)
conc_chunk = wp.types.vector(length=CHUNK, dtype=wp.float64)


def padded_pixels(side: int) -> int:
    """Pixels of a row of merge keys: S*S rounded up to whole chunks (the pad is 0)."""
    return -(-side * side // CHUNK) * CHUNK


def chunks(rows: wp.array) -> wp.array:
    """A zero-copy view of an int32 or float64 (..., K) array as (..., K / CHUNK) vectors."""
    dtype = key_chunk if rows.dtype == wp.int32 else conc_chunk
    return wp.array(
        ptr=rows.ptr, dtype=dtype, shape=(*rows.shape[:-1], rows.shape[-1] // CHUNK), device=rows.device, copy=False
    )


@dataclass
class GenomeBatch:
    """Gene tables of G genomes padded to L genes, and their rasters (device arrays)."""

    n_genomes: int
    max_genes: int
    side: int
    iterations: int
    gene_count: wp.array  # int32 (G,)
    gene_type: wp.array  # int32 (G, L), PADDING beyond gene_count
    env_rank: wp.array  # int32 (G, L): k for the k-th environmental gene, else -1
    affinity: wp.array  # float64 (G, L)
    conc_threshold: wp.array  # float64 (G, L)
    windows: wp.array  # vec3d (G, L, 2): promoter, coding
    rasters: wp.array  # uint8 (G, L, 2, S*S): promoter, coding pixels
    promoter_size: wp.array  # int32 (G, L): |M|, the non-black promoter pixels
    receptor_mask: wp.array  # uint8 (G, S*S): 1 where the receptor merge is non-black
    coding_key: wp.array  # int32 (G, L, padded_pixels): merge key of each coding pixel (0: never merged)
    promoter_row: wp.array  # int32 (G, L, padded_pixels): promoter pixels, pad 0
    behavioural_gate: wp.array  # int32 (G,): 1 where a behavioural gene also needs C̄ ≥ CT (option)
    command_threshold: wp.array  # float64 (G,): θ of each genome (option)

    @classmethod
    def allocate(
        cls,
        genomes: list[Genome],
        device=None,
        side: int = SIDE,
        iterations: int = ITERATIONS,
        max_genes: int | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> GenomeBatch:
        """The genomes' gene tables packed into padded arrays on `device`, the derived
        tables (rasters, masks, keys) zero: `fgrn_warp.fgrn.kernels.put_genomes` fills them.

        `max_genes` pads every genome to at least that many gene slots (padding is
        inert), so batches of different genomes can share the same array shapes.
        `options` are the rules the genomes run under: one `FgrnOptions` for all, one
        per genome, or None for the project's defaults."""
        options = _options_of(genomes, options)
        g_count, length = len(genomes), max(max(len(g) for g in genomes), max_genes or 0)
        if length > MAX_GENES:
            raise ValueError(f"a GenomeBatch holds genomes of at most {MAX_GENES} genes, got {length}")
        tables = _gene_tables(genomes, options, length)
        return cls(
            n_genomes=g_count,
            max_genes=length,
            side=side,
            iterations=iterations,
            **{name: wp.array(tables[name], dtype=dtype, device=device) for name, dtype in _GENE_TABLES.items()},
            rasters=wp.zeros((g_count, length, 2, side * side), dtype=wp.uint8, device=device),
            promoter_size=wp.zeros((g_count, length), dtype=wp.int32, device=device),
            receptor_mask=wp.zeros((g_count, side * side), dtype=wp.uint8, device=device),
            coding_key=wp.zeros((g_count, length, padded_pixels(side)), dtype=wp.int32, device=device),
            promoter_row=wp.zeros((g_count, length, padded_pixels(side)), dtype=wp.int32, device=device),
        )

    @property
    def device(self):
        return self.gene_type.device

    def arrays(self) -> tuple[wp.array, ...]:
        return (
            self.gene_count,
            self.gene_type,
            self.env_rank,
            self.affinity,
            self.conc_threshold,
            self.windows,
            self.rasters,
            self.promoter_size,
            self.receptor_mask,
            self.coding_key,
            self.promoter_row,
            self.behavioural_gate,
            self.command_threshold,
        )

    def assign(self, genomes: list[Genome], options: FgrnOptions | list[FgrnOptions] | None = None) -> None:
        """Put `genomes` (as many as the batch holds, none longer than `max_genes`) in
        this batch's gene tables, in place, the derived tables zeroed
        (`fgrn_warp.fgrn.kernels.load_genomes` fills them again).

        No device memory is allocated or freed. Warp frees device memory on CUDA's
        legacy default stream, which waits for every other stream of the device, so a
        temporary batch freed here would queue this trial behind the trials of every
        other episode in flight (docs/benchmarks.md, "Robots side by side")."""
        if len(genomes) != self.n_genomes:
            raise ValueError(f"a GenomeBatch of {self.n_genomes} genomes cannot load {len(genomes)}")
        longest = max(len(g) for g in genomes)
        if longest > self.max_genes:
            raise ValueError(f"a GenomeBatch of {self.max_genes} gene slots cannot load a genome of {longest} genes")
        tables = _gene_tables(genomes, _options_of(genomes, options), self.max_genes)
        for name in _GENE_TABLES:
            getattr(self, name).assign(tables[name])
        for derived in (self.rasters, self.promoter_size, self.receptor_mask, self.coding_key, self.promoter_row):
            derived.zero_()


# The host-built tables of a GenomeBatch and their Warp types (the kernels derive the rest).
_GENE_TABLES = {
    "gene_count": wp.int32,
    "gene_type": wp.int32,
    "env_rank": wp.int32,
    "affinity": wp.float64,
    "conc_threshold": wp.float64,
    "windows": wp.vec3d,
    "behavioural_gate": wp.int32,
    "command_threshold": wp.float64,
}


def _options_of(genomes: list[Genome], options) -> list[FgrnOptions]:
    """One FgrnOptions per genome, from one for all, one each or None (the defaults)."""
    if not genomes:
        raise ValueError("a GenomeBatch needs at least one genome")
    if options is None or isinstance(options, FgrnOptions):
        options = [options or FgrnOptions()] * len(genomes)
    if len(options) != len(genomes):
        raise ValueError(f"a GenomeBatch of {len(genomes)} genomes needs as many options, got {len(options)}")
    return list(options)


def _gene_tables(genomes: list[Genome], options: list[FgrnOptions], length: int) -> dict[str, np.ndarray]:
    """The genomes' gene tables padded to `length` slots, as host arrays (`_GENE_TABLES`)."""
    g_count = len(genomes)
    types = np.full((g_count, length), PADDING, np.int32)
    env_rank = np.full((g_count, length), -1, np.int32)
    affinity = np.zeros((g_count, length))
    conc = np.zeros((g_count, length))
    windows = np.zeros((g_count, length, 2, 3))
    for k, g in enumerate(genomes):
        n = len(g)
        types[k, :n] = g.types
        env = g.types == ENVIRONMENTAL
        env_rank[k, :n][env] = np.arange(int(env.sum()))
        affinity[k, :n] = g.affinity
        conc[k, :n] = g.conc_threshold
        windows[k, :n, 0] = g.promoter
        windows[k, :n, 1] = g.coding
    return {
        "gene_count": np.array([len(g) for g in genomes], np.int32),
        "gene_type": types,
        "env_rank": env_rank,
        "affinity": affinity,
        "conc_threshold": conc,
        "windows": windows,
        "behavioural_gate": np.array([int(o.behavioural_ct_check) for o in options], np.int32),
        "command_threshold": np.array([o.command_threshold for o in options], np.float64),
    }


@dataclass
class CellState:
    """Per-cell state of C cells; cell c runs genome `cell_genome[c]`."""

    n_cells: int
    cell_genome: wp.array  # int32 (C,)
    ticks: wp.array  # int32 (C,): cycles run since birth
    conc: wp.array  # float64 (C, L): regulatory concentrations c_g
    behaviour: wp.array  # float64 (C, L): behavioural outputs o_b
    output: wp.array  # float64 (C,): cell output o
    command: wp.array  # int32 (C,): +1 rotate right, -1 rotate left, 0 stop
    source: wp.array  # float64 (C, L): this tick's concentration of each present protein (0: absent), in QUANTUM
    cyto_value: wp.array  # int32 (C, padded_pixels): this tick's cytoplasm pixels (pad 0)
    cyto_conc: wp.array  # float64 (C, padded_pixels): and their concentrations (pad 0)
    cyto_key: wp.array  # int32 (C, padded_pixels): scratch of the per-cell layout: merge keys

    @classmethod
    def create(cls, genomes: GenomeBatch, cell_genome) -> CellState:
        """Cells at birth (all concentrations and outputs 0) for the given genome indices."""
        device = genomes.device
        cell_genome = np.asarray(cell_genome, np.int32).reshape(-1)
        if cell_genome.size and (cell_genome.min() < 0 or cell_genome.max() >= genomes.n_genomes):
            raise ValueError(f"cell_genome indices must lie in [0, {genomes.n_genomes})")
        n, length = cell_genome.shape[0], genomes.max_genes
        return cls(
            n_cells=n,
            cell_genome=wp.array(cell_genome, dtype=wp.int32, device=device),
            ticks=wp.zeros(n, dtype=wp.int32, device=device),
            conc=wp.zeros((n, length), dtype=wp.float64, device=device),
            behaviour=wp.zeros((n, length), dtype=wp.float64, device=device),
            output=wp.zeros(n, dtype=wp.float64, device=device),
            command=wp.zeros(n, dtype=wp.int32, device=device),
            source=wp.zeros((n, length), dtype=wp.float64, device=device),
            cyto_value=wp.zeros((n, padded_pixels(genomes.side)), dtype=wp.int32, device=device),
            cyto_conc=wp.zeros((n, padded_pixels(genomes.side)), dtype=wp.float64, device=device),
            cyto_key=wp.zeros((n, padded_pixels(genomes.side)), dtype=wp.int32, device=device),
        )

    def reset(self):
        """Back to birth, without reallocating (safe inside a captured graph's buffers)."""
        for a in (self.ticks, self.conc, self.behaviour, self.output, self.command):
            a.zero_()

    def regulatory(self, genomes: GenomeBatch) -> list[np.ndarray]:
        """Host copy of each cell's regulatory concentrations in genome order."""
        types = genomes.gene_type.numpy()
        conc = self.conc.numpy()
        owner = self.cell_genome.numpy()
        return [conc[c][types[owner[c]] == REGULATORY] for c in range(self.n_cells)]
