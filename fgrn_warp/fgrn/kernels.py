"""The FGRN model (docs/model.md §1–§5) as Warp kernels over a batch of cells.

Cells belong to a batch of genomes of different lengths, held padded (structure of
arrays with a per-genome gene count). Two containers, in the style of mujoco_warp:

- `GenomeBatch`: what is fixed for a generation (gene tables, rasters, receptor masks,
  and the rules each genome runs under: `FgrnOptions`, per genome, so one batch can
  hold genomes of several experiments);
- `CellState`: what changes every tick (concentrations, outputs, commands).

`rasterise_genomes` fills the rasters once per batch; `tick(genomes, cells, inputs)`
runs one developmental cycle of every cell. Every kernel writes only its own elements
and sums in a fixed order: no atomics, so results are deterministic by construction.
Protein pixels use float64 arithmetic so CPU and CUDA rasters are identical.

The merge (docs/model.md §5.3) is one integer max per pixel and protein: every coding pixel
of a regulatory or environmental gene is precomputed per genome as a *merge key*
`value · 2^16 + priority`, so the paler protein wins and, at equal value, the
priority decides: regulatory genes before environmental ones (the masked `E` comes
last, so it wins only where strictly paler), earlier genes before later ones. An
environmental key is 0 where the receptor mask is black. A cytoplasm pixel is the key
of its winner; its concentration is the winner's (`CellState.source`), or 0 where
the winning value is black.

Concentrations enter the cytoplasm rounded down to a multiple of `QUANTUM` = 2^-36
(at most 1.5e-11 below the exact value): a sum of up to 2^16 / 200 = 327 such pixels
(a raster has 225) is then exact in float64, so the mean over the promoter's pixels
has the same bits whatever the order of the sum: one thread's vectors on the CPU or a
block's reduction on CUDA.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from fgrn_warp.fgrn.genome import GeneType, Genome
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fgrn.reference import ITERATIONS, MAX_CONC, PRESENT, SIDE

# The gene types as the kernels read them (a Warp kernel cannot read an enum member).
REGULATORY = wp.constant(int(GeneType.REGULATORY))
BEHAVIOURAL = wp.constant(int(GeneType.BEHAVIOURAL))
RECEPTOR = wp.constant(int(GeneType.RECEPTOR))
ENVIRONMENTAL = wp.constant(int(GeneType.ENVIRONMENTAL))
PADDING = -1  # gene type of the unused slots of a padded genome
KEY_SHIFT = 65536  # merge key = value * KEY_SHIFT + priority (see the module docstring)
ENV_PRIORITY = 32767  # environmental gene l has priority 32767 - l, regulatory 65535 - l
MAX_GENES = 32767  # longest genome the merge keys can order
QUANTUM = 2.0**-36  # cytoplasm concentrations are multiples of this (see the module docstring)
BLOCK_DIM = 32  # threads per cell in the CUDA layout (fastest of 32..256 on an H100: benchmarks/gpu/layouts.py)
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


# Forward-only kernels; O3 lets the CPU compiler vectorise the pixel loops.
wp.set_module_options({"enable_backward": False, "optimization_level": 3})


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
    def from_genomes(
        cls,
        genomes: list[Genome],
        device=None,
        side: int = SIDE,
        iterations: int = ITERATIONS,
        max_genes: int | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> GenomeBatch:
        """Pack genomes into padded arrays on `device` and rasterise every protein once.

        `max_genes` pads every genome to at least that many gene slots (padding is
        inert), so batches of different genomes can share the same array shapes.
        `options` are the rules the genomes run under: one `FgrnOptions` for all, one
        per genome, or None for the project's defaults."""
        options = _options_of(genomes, options)
        g_count, length = len(genomes), max(max(len(g) for g in genomes), max_genes or 0)
        if length > MAX_GENES:
            raise ValueError(f"a GenomeBatch holds genomes of at most {MAX_GENES} genes, got {length}")
        tables = _gene_tables(genomes, options, length)
        batch = cls(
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
        rasterise_genomes(batch)
        return batch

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

    def load(self, genomes: list[Genome], options: FgrnOptions | list[FgrnOptions] | None = None) -> None:
        """Put `genomes` (as many as the batch holds, none longer than `max_genes`) in
        this batch's arrays and rasterise them, in place: work captured on the arrays (a
        CUDA graph) then runs the new genomes.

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
        rasterise_genomes(self)


# The host-built tables of a GenomeBatch and their Warp types (rasterise_genomes
# derives the rest on the device).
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


# ---- kernels -----------------------------------------------------------------------------


@wp.func
def _mandelbrot_pixel(window: wp.vec3d, i: int, j: int, side: int, iterations: int) -> int:
    x = window[0]
    y = window[1]
    z = window[2]
    # Same operation order as the reference, so the float64 pixels agree bit for bit.
    half = z / wp.float64(2.0)
    cx = x - half + wp.float64(i) * z / wp.float64(side - 1)
    cy = y - half + wp.float64(j) * z / wp.float64(side - 1)
    zx = wp.float64(cx)
    zy = wp.float64(cy)
    n = int(0)
    while zx * zx + zy * zy < wp.float64(4.0) and n < iterations:
        t = zx * zx - zy * zy + cx
        zy = wp.float64(2.0) * zx * zy + cy
        zx = t
        n += 1
    return iterations - n


@wp.kernel
def _rasterise(
    gene_count: wp.array(dtype=wp.int32),
    windows: wp.array3d(dtype=wp.vec3d),
    side: int,
    iterations: int,
    rasters: wp.array4d(dtype=wp.uint8),
):
    g, l, k = wp.tid()
    if l >= gene_count[g]:
        return
    pixels = side * side
    which = k // pixels
    p = k - which * pixels
    value = _mandelbrot_pixel(windows[g, l, which], p % side, p // side, side, iterations)
    rasters[g, l, which, p] = wp.uint8(value)


@wp.kernel
def _genome_tables(
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    rasters: wp.array4d(dtype=wp.uint8),
    promoter_size: wp.array2d(dtype=wp.int32),
    receptor_mask: wp.array2d(dtype=wp.uint8),
):
    # One thread per genome: the receptor mask (docs/model.md §5.3) and the promoter sizes |M|.
    g = wp.tid()
    pixels = rasters.shape[3]
    for p in range(pixels):
        receptor_mask[g, p] = wp.uint8(0)
    for l in range(gene_count[g]):
        size = int(0)
        for p in range(pixels):
            if rasters[g, l, 0, p] > wp.uint8(0):
                size += 1
            if gene_type[g, l] == RECEPTOR and rasters[g, l, 1, p] > wp.uint8(0):
                receptor_mask[g, p] = wp.uint8(1)
        promoter_size[g, l] = size


@wp.func
def merge_priority(gene_type: int, l: int) -> int:
    """Tie-break of the merge: regulatory before environmental, earlier before later."""
    if gene_type == ENVIRONMENTAL:
        return ENV_PRIORITY - l
    return 2 * ENV_PRIORITY + 1 - l


@wp.func
def merge_winner(key: int) -> int:
    """The gene index behind a merge key."""
    priority = key & (KEY_SHIFT - 1)
    return wp.where(priority > ENV_PRIORITY, 2 * ENV_PRIORITY + 1 - priority, ENV_PRIORITY - priority)


@wp.kernel
def _coding_keys(
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    rasters: wp.array4d(dtype=wp.uint8),
    receptor_mask: wp.array2d(dtype=wp.uint8),
    coding_key: wp.array3d(dtype=wp.int32),
    promoter_row: wp.array3d(dtype=wp.int32),
):
    g, l, p = wp.tid()
    if p >= rasters.shape[3]:
        coding_key[g, l, p] = 0  # the pad of the rows
        promoter_row[g, l, p] = 0
        return
    promoter_row[g, l, p] = int(rasters[g, l, 0, p])
    t = gene_type[g, l]
    key = int(0)
    if l < gene_count[g] and (t == REGULATORY or t == ENVIRONMENTAL):
        value = int(rasters[g, l, 1, p])
        if t == ENVIRONMENTAL:
            value = value * int(receptor_mask[g, p])  # E is black where the mask is
        key = value * KEY_SHIFT + merge_priority(t, l)
    coding_key[g, l, p] = key


@wp.func
def _env_conc(inputs: wp.array2d(dtype=wp.float64), c: int, rank: int) -> wp.float64:
    # The k-th environmental gene is bound to input k; beyond the inputs it stays at 200.
    if rank < inputs.shape[1]:
        return wp.float64(MAX_CONC) * inputs[c, rank]
    return wp.float64(MAX_CONC)


@wp.kernel
def _sources(
    cell_genome: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    env_rank: wp.array2d(dtype=wp.int32),
    ticks: wp.array(dtype=wp.int32),
    inputs: wp.array2d(dtype=wp.float64),
    conc: wp.array2d(dtype=wp.float64),
    source: wp.array2d(dtype=wp.float64),
):
    # Decay (docs/model.md §5.1) and this tick's protein concentrations (§5.2): c_g for a
    # regulatory gene, c_e for an environmental one, rounded down to QUANTUM; 0 for an
    # absent protein and for the other types (never merged).
    c, l = wp.tid()
    g = cell_genome[c]
    cg = conc[c, l]
    if ticks[c] > 0:
        cg = wp.max(wp.float64(0.8) * cg - wp.float64(0.2), wp.float64(0.0))
        conc[c, l] = cg
    t = gene_type[g, l]
    s = wp.float64(0.0)
    if t == REGULATORY:
        s = cg
    elif t == ENVIRONMENTAL:
        s = _env_conc(inputs, c, env_rank[g, l])
    if s > wp.float64(PRESENT):
        s = wp.floor(s / wp.float64(QUANTUM)) * wp.float64(QUANTUM)
    else:
        s = wp.float64(0.0)
    source[c, l] = s


@wp.kernel
def _cytoplasm_per_cell(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    coding_key: wp.array3d(dtype=key_chunk),
    source: wp.array2d(dtype=wp.float64),
    cyto_key: wp.array2d(dtype=key_chunk),
    cyto_value: wp.array2d(dtype=key_chunk),
    cyto_conc: wp.array2d(dtype=conc_chunk),
):
    # CPU layout: one thread per cell, protein by protein over the whole raster, so an
    # absent protein is skipped once per cell and a Warp thread's fixed cost is paid
    # once; the max runs on CHUNK pixels at a time, which the C compiler vectorises.
    c = wp.tid()
    g = cell_genome[c]
    n_chunks = cyto_key.shape[1]
    for q in range(n_chunks):
        cyto_key[c, q] = key_chunk()
    for l in range(gene_count[g]):
        if source[c, l] > wp.float64(0.0):  # present
            for q in range(n_chunks):
                cyto_key[c, q] = wp.max(cyto_key[c, q], coding_key[g, l, q])
    for q in range(n_chunks):  # the pad stays 0: its keys are 0
        keys = cyto_key[c, q]
        values = keys / KEY_SHIFT  # keys are >= 0
        concs = conc_chunk()
        for k in range(wp.static(CHUNK)):
            if values[k] > 0:
                concs[k] = source[c, merge_winner(keys[k])]
        cyto_value[c, q] = values
        cyto_conc[c, q] = concs


@wp.func
def _express(
    c: int,
    l: int,
    g: int,
    t: int,
    distance: int,
    total: wp.float64,
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    promoter_size: wp.array2d(dtype=wp.int32),
    behavioural_gate: wp.array(dtype=wp.int32),
    conc: wp.array2d(dtype=wp.float64),
    behaviour: wp.array2d(dtype=wp.float64),
):
    # Activation and production of gene l of cell c (docs/model.md §5.5–7) from D and Σ c.
    # A regulatory gene is active when it binds and C̄ ≥ CT; a behavioural gene when it
    # binds, and also needs C̄ ≥ CT only where genome g's `behavioural_gate` (option
    # behavioural_ct_check) is set.
    size = promoter_size[g, l]
    mean = wp.float64(0.0)
    if size > 0:
        mean = total / wp.float64(size)
    a = affinity[g, l]
    ct = conc_threshold[g, l]
    binds = False
    if a < wp.float64(0.0):
        binds = wp.float64(distance) < -a
    else:
        binds = wp.float64(distance) > a
    gated = t == REGULATORY or behavioural_gate[g] != 0
    if binds and (mean >= ct or not gated):
        if t == REGULATORY:
            gain = mean * wp.tanh((mean - ct) / wp.float64(30.0)) / wp.float64(2.0)
            conc[c, l] = wp.clamp(conc[c, l] + gain, wp.float64(0.0), wp.float64(MAX_CONC))
        else:
            sign = wp.float64(-1.0)
            if a > wp.float64(0.0):
                sign = wp.float64(1.0)
            behaviour[c, l] = sign * (mean - ct)


@wp.func
def _matched_type(gene_count: wp.array(dtype=wp.int32), gene_type: wp.array2d(dtype=wp.int32), g: int, l: int) -> int:
    """Gene l's type if genome g has it and it is matched (regulatory or behavioural), else -1."""
    if l >= gene_count[g]:
        return -1
    t = gene_type[g, l]
    if t != REGULATORY and t != BEHAVIOURAL:
        return -1
    return t


@wp.func
def _lane_sum(lanes: conc_chunk) -> wp.float64:
    total = wp.float64(0.0)
    for k in range(wp.static(CHUNK)):
        total += lanes[k]
    return total


@wp.func
def _output_and_command(
    c: int,
    g: int,
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    behaviour: wp.array2d(dtype=wp.float64),
    threshold: wp.array(dtype=wp.float64),
    ticks: wp.array(dtype=wp.int32),
    output: wp.array(dtype=wp.float64),
    command: wp.array(dtype=wp.int32),
):
    # The cell's output and command (docs/model.md §5.8–9), once its genes are expressed;
    # `threshold[g]` is genome g's option command_threshold θ.
    total = wp.float64(0.0)
    for l in range(gene_count[g]):
        if gene_type[g, l] == BEHAVIOURAL:
            total += behaviour[c, l]
    o = wp.clamp(total, wp.float64(-MAX_CONC), wp.float64(MAX_CONC))
    output[c] = o
    u = o / wp.float64(MAX_CONC)
    cmd = int(0)
    theta = threshold[g]
    if u > theta:
        cmd = 1
    elif u < -theta:
        cmd = -1
    command[c] = cmd
    ticks[c] = ticks[c] + 1


# The matching (docs/model.md §5.4–7) of every regulatory and behavioural gene against the
# cytoplasm built from the concentrations before production, so the update is
# synchronous. D is an integer sum and the concentrations are multiples of QUANTUM, so
# both sums are exact in any order and the two layouts agree bit for bit.


@wp.kernel
def _cell_block(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    coding_key: wp.array3d(dtype=wp.int32),
    promoter_row: wp.array3d(dtype=wp.int32),
    promoter_size: wp.array2d(dtype=wp.int32),
    source: wp.array2d(dtype=wp.float64),
    behavioural_gate: wp.array(dtype=wp.int32),
    threshold: wp.array(dtype=wp.float64),
    cyto_value: wp.array2d(dtype=wp.int32),
    cyto_conc: wp.array2d(dtype=wp.float64),
    conc: wp.array2d(dtype=wp.float64),
    behaviour: wp.array2d(dtype=wp.float64),
    ticks: wp.array(dtype=wp.int32),
    output: wp.array(dtype=wp.float64),
    command: wp.array(dtype=wp.int32),
):
    # CUDA layout: one block per cell (`wp.launch_tiled`); thread `lane` merges and
    # matches pixels lane, lane + block_dim, … (coalesced rows), a block reduction sums
    # each gene's D and concentrations, and lane 0 expresses the gene. On the CPU a
    # block is one thread, which takes every pixel.
    c, lane = wp.tid()
    g = cell_genome[c]
    n_genes = gene_count[g]
    pixels = coding_key.shape[2]
    width = wp.block_dim()
    for p in range(lane, pixels, width):
        key = int(0)
        for l in range(n_genes):
            if source[c, l] > wp.float64(0.0):  # present
                key = wp.max(key, coding_key[g, l, p])
        value = key >> 16  # key // KEY_SHIFT
        cc = wp.float64(0.0)
        if value > 0:
            cc = source[c, merge_winner(key)]
        cyto_value[c, p] = value  # read back below by this same thread only
        cyto_conc[c, p] = cc
    for l in range(n_genes):
        t = _matched_type(gene_count, gene_type, g, l)
        if t >= 0:  # the same branch for the whole block, as the reduction needs
            distance = int(0)
            total = wp.float64(0.0)
            for p in range(lane, pixels, width):
                pv = promoter_row[g, l, p]
                if pv > 0:
                    distance += wp.abs(cyto_value[c, p] - pv)
                    total += cyto_conc[c, p]
            sums = wp.tile_sum(wp.tile(wp.vec2d(wp.float64(distance), total), preserve_type=True))[0]
            if lane == 0:
                _express(
                    c,
                    l,
                    g,
                    t,
                    int(sums[0]),
                    sums[1],
                    affinity,
                    conc_threshold,
                    promoter_size,
                    behavioural_gate,
                    conc,
                    behaviour,
                )
    if lane == 0:
        _output_and_command(c, g, gene_count, gene_type, behaviour, threshold, ticks, output, command)


@wp.kernel
def _promoter_match_chunks(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    promoter_row: wp.array3d(dtype=key_chunk),
    promoter_size: wp.array2d(dtype=wp.int32),
    cyto_value: wp.array2d(dtype=key_chunk),
    cyto_conc: wp.array2d(dtype=conc_chunk),
    behavioural_gate: wp.array(dtype=wp.int32),
    conc: wp.array2d(dtype=wp.float64),
    behaviour: wp.array2d(dtype=wp.float64),
):
    # CPU layout: one thread per (cell, gene), CHUNK pixels at a time as vectors, which
    # the C compiler vectorises; CHUNK partial sums, so no chain of dependent float64
    # adds bounds the loop. The pad pixels have promoter 0, so the mask drops them.
    c, l = wp.tid()
    g = cell_genome[c]
    t = _matched_type(gene_count, gene_type, g, l)
    if t < 0:
        return
    distance = int(0)
    lanes = conc_chunk()
    one = key_chunk(1)
    for q in range(cyto_value.shape[1]):
        pv = promoter_row[g, l, q]
        mask = wp.min(pv, one)  # 1 on M (non-black promoter pixels), else 0
        distance += wp.dot(wp.abs(cyto_value[c, q] - pv), mask)
        lanes += wp.cw_mul(cyto_conc[c, q], conc_chunk(mask))
    _express(
        c,
        l,
        g,
        t,
        distance,
        _lane_sum(lanes),
        affinity,
        conc_threshold,
        promoter_size,
        behavioural_gate,
        conc,
        behaviour,
    )


@wp.kernel
def _cell_output(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    behaviour: wp.array2d(dtype=wp.float64),
    threshold: wp.array(dtype=wp.float64),
    ticks: wp.array(dtype=wp.int32),
    output: wp.array(dtype=wp.float64),
    command: wp.array(dtype=wp.int32),
):
    c = wp.tid()
    _output_and_command(c, cell_genome[c], gene_count, gene_type, behaviour, threshold, ticks, output, command)


# ---- host functions ----------------------------------------------------------------------


def rasterise_genomes(genomes: GenomeBatch):
    """Rasterise every protein of the batch and derive the per-genome tables."""
    g, length, pixels = genomes.n_genomes, genomes.max_genes, genomes.side * genomes.side
    wp.launch(
        _rasterise,
        dim=(g, length, 2 * pixels),
        inputs=[genomes.gene_count, genomes.windows, genomes.side, genomes.iterations],
        outputs=[genomes.rasters],
        device=genomes.device,
    )
    wp.launch(
        _genome_tables,
        dim=g,
        inputs=[genomes.gene_count, genomes.gene_type, genomes.rasters],
        outputs=[genomes.promoter_size, genomes.receptor_mask],
        device=genomes.device,
    )
    wp.launch(
        _coding_keys,
        dim=(g, length, padded_pixels(genomes.side)),
        inputs=[genomes.gene_count, genomes.gene_type, genomes.rasters, genomes.receptor_mask],
        outputs=[genomes.coding_key, genomes.promoter_row],
        device=genomes.device,
    )


def sources(genomes: GenomeBatch, cells: CellState, inputs: wp.array):
    """The first stage of `tick` alone: decay and this tick's protein concentrations
    (`cells.source`); `tick` runs it, benchmarks time it on its own."""
    wp.launch(
        _sources,
        dim=(cells.n_cells, genomes.max_genes),
        inputs=[cells.cell_genome, genomes.gene_type, genomes.env_rank, cells.ticks, inputs],
        outputs=[cells.conc, cells.source],
        device=genomes.device,
    )


def tick(
    genomes: GenomeBatch, cells: CellState, inputs: wp.array, per_block: bool | None = None, block_dim: int = BLOCK_DIM
):
    """One developmental cycle of every cell (docs/model.md §5), all on the device.

    `inputs` is a float64 array (C, n_inputs) with values in [0, 1]; each cell runs
    under its genome's options (`GenomeBatch.from_genomes(options=…)`). Afterwards
    `cells.output` and `cells.command` hold this tick's results. `per_block` picks the
    layout (default: per block on CUDA, per thread on the CPU): a block of `block_dim`
    threads per cell that share its pixels, or one thread per cell for the merge and
    one per (cell, gene) for the matching, on vectors of CHUNK pixels. Both give the
    same bits."""
    device = genomes.device
    n, length = cells.n_cells, genomes.max_genes
    if per_block is None:
        per_block = wp.get_device(device).is_cuda
    gate, threshold = genomes.behavioural_gate, genomes.command_threshold
    sources(genomes, cells, inputs)
    if per_block:
        wp.launch_tiled(
            _cell_block,
            dim=n,
            inputs=[
                cells.cell_genome,
                genomes.gene_count,
                genomes.gene_type,
                genomes.affinity,
                genomes.conc_threshold,
                genomes.coding_key,
                genomes.promoter_row,
                genomes.promoter_size,
                cells.source,
                gate,
                threshold,
            ],
            outputs=[
                cells.cyto_value,
                cells.cyto_conc,
                cells.conc,
                cells.behaviour,
                cells.ticks,
                cells.output,
                cells.command,
            ],
            block_dim=block_dim,
            device=device,
        )
        return
    wp.launch(
        _cytoplasm_per_cell,
        dim=n,
        inputs=[cells.cell_genome, genomes.gene_count, chunks(genomes.coding_key), cells.source],
        outputs=[chunks(cells.cyto_key), chunks(cells.cyto_value), chunks(cells.cyto_conc)],
        device=device,
    )
    wp.launch(
        _promoter_match_chunks,
        dim=(n, length),
        inputs=[
            cells.cell_genome,
            genomes.gene_count,
            genomes.gene_type,
            genomes.affinity,
            genomes.conc_threshold,
            chunks(genomes.promoter_row),
            genomes.promoter_size,
            chunks(cells.cyto_value),
            chunks(cells.cyto_conc),
            gate,
        ],
        outputs=[cells.conc, cells.behaviour],
        device=device,
    )
    wp.launch(
        _cell_output,
        dim=n,
        inputs=[cells.cell_genome, genomes.gene_count, genomes.gene_type, cells.behaviour, threshold],
        outputs=[cells.ticks, cells.output, cells.command],
        device=device,
    )
