"""The FGRN model (docs/model.md §1–§5) as Warp kernels over a batch of cells, and the
host functions that launch them: `put_genomes` packs genomes into a `GenomeBatch` and
rasterises every protein once (`load_genomes` does so in place), and
`tick(genomes, cells, inputs)` runs one developmental cycle of every cell. The
containers are in `fgrn_warp.fgrn.types`.

Every kernel writes only its own elements and sums in a fixed order: no atomics, so
results are deterministic by construction. Protein pixels use float64 arithmetic so
CPU and CUDA rasters are identical.

Kernel parameters come as mujoco_warp writes them, in three groups: `# Model:` the
`GenomeBatch` arrays (and sizes), read only, named as its fields (`# Model out:` in the
kernels that derive its tables); `# Data in:` the `CellState` arrays and inputs the
kernel reads, `<field>_in`; `# Data out:` those it writes, `<field>_out`. An array a
kernel both reads and writes (the concentrations `conc`, the tick count, the
cytoplasm scratch) comes twice, `conc_in` for the reads and `conc_out` for the writes,
the same array at the launch; each thread reads and writes only its own elements of
it. No kernel writes an `_in` parameter or a model parameter
(tests/test_fgrn_kernels.py checks the source).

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

import warp as wp

from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fgrn.reference import ITERATIONS, MAX_CONC, PRESENT, SIDE
from fgrn_warp.fgrn.types import (
    BEHAVIOURAL,
    CHUNK,
    ENVIRONMENTAL,
    KEY_SHIFT,
    RECEPTOR,
    REGULATORY,
    CellState,
    GenomeBatch,
    chunks,
    conc_chunk,
    key_chunk,
    padded_pixels,
)

ENV_PRIORITY = 32767  # environmental gene l has priority 32767 - l, regulatory 65535 - l
QUANTUM = 2.0**-36  # cytoplasm concentrations are multiples of this (see the module docstring)
BLOCK_DIM = 32  # threads per cell in the CUDA layout (fastest of 32..256 on an H100: benchmarks/gpu/layouts.py)

# Forward-only kernels; O3 lets the CPU compiler vectorise the pixel loops.
wp.set_module_options({"enable_backward": False, "optimization_level": 3})


# ---- rasterising a batch of genomes ---------------------------------------------------------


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
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    windows: wp.array3d(dtype=wp.vec3d),
    side: int,
    iterations: int,
    # Model out:
    rasters_out: wp.array4d(dtype=wp.uint8),
):
    g, l, k = wp.tid()
    if l >= gene_count[g]:
        return
    pixels = side * side
    which = k // pixels
    p = k - which * pixels
    value = _mandelbrot_pixel(windows[g, l, which], p % side, p // side, side, iterations)
    rasters_out[g, l, which, p] = wp.uint8(value)


@wp.kernel
def _genome_tables(
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    rasters: wp.array4d(dtype=wp.uint8),
    # Model out:
    promoter_size_out: wp.array2d(dtype=wp.int32),
    receptor_mask_out: wp.array2d(dtype=wp.uint8),
):
    # One thread per genome: the receptor mask (docs/model.md §5.3) and the promoter sizes |M|.
    g = wp.tid()
    pixels = rasters.shape[3]
    for p in range(pixels):
        receptor_mask_out[g, p] = wp.uint8(0)
    for l in range(gene_count[g]):
        size = int(0)
        for p in range(pixels):
            if rasters[g, l, 0, p] > wp.uint8(0):
                size += 1
            if gene_type[g, l] == RECEPTOR and rasters[g, l, 1, p] > wp.uint8(0):
                receptor_mask_out[g, p] = wp.uint8(1)
        promoter_size_out[g, l] = size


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
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    rasters: wp.array4d(dtype=wp.uint8),
    receptor_mask: wp.array2d(dtype=wp.uint8),
    # Model out:
    coding_key_out: wp.array3d(dtype=wp.int32),
    promoter_row_out: wp.array3d(dtype=wp.int32),
):
    g, l, p = wp.tid()
    if p >= rasters.shape[3]:
        coding_key_out[g, l, p] = 0  # the pad of the rows
        promoter_row_out[g, l, p] = 0
        return
    promoter_row_out[g, l, p] = int(rasters[g, l, 0, p])
    t = gene_type[g, l]
    key = int(0)
    if l < gene_count[g] and (t == REGULATORY or t == ENVIRONMENTAL):
        value = int(rasters[g, l, 1, p])
        if t == ENVIRONMENTAL:
            value = value * int(receptor_mask[g, p])  # E is black where the mask is
        key = value * KEY_SHIFT + merge_priority(t, l)
    coding_key_out[g, l, p] = key


# ---- one tick: sources, merge, matching, output ----------------------------------------------


@wp.func
def _env_conc(inputs_in: wp.array2d(dtype=wp.float64), c: int, rank: int) -> wp.float64:
    # The k-th environmental gene is bound to input k; beyond the inputs it stays at 200.
    if rank < inputs_in.shape[1]:
        return wp.float64(MAX_CONC) * inputs_in[c, rank]
    return wp.float64(MAX_CONC)


@wp.kernel
def _sources(
    # Model:
    gene_type: wp.array2d(dtype=wp.int32),
    env_rank: wp.array2d(dtype=wp.int32),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    ticks_in: wp.array(dtype=wp.int32),
    inputs_in: wp.array2d(dtype=wp.float64),
    conc_in: wp.array2d(dtype=wp.float64),
    # Data out:
    conc_out: wp.array2d(dtype=wp.float64),
    source_out: wp.array2d(dtype=wp.float64),
):
    # Decay (docs/model.md §5.1) and this tick's protein concentrations (§5.2): c_g for a
    # regulatory gene, c_e for an environmental one, rounded down to QUANTUM; 0 for an
    # absent protein and for the other types (never merged).
    c, l = wp.tid()
    g = cell_genome_in[c]
    cg = conc_in[c, l]
    if ticks_in[c] > 0:
        cg = wp.max(wp.float64(0.8) * cg - wp.float64(0.2), wp.float64(0.0))
        conc_out[c, l] = cg
    t = gene_type[g, l]
    s = wp.float64(0.0)
    if t == REGULATORY:
        s = cg
    elif t == ENVIRONMENTAL:
        s = _env_conc(inputs_in, c, env_rank[g, l])
    if s > wp.float64(PRESENT):
        s = wp.floor(s / wp.float64(QUANTUM)) * wp.float64(QUANTUM)
    else:
        s = wp.float64(0.0)
    source_out[c, l] = s


@wp.kernel
def _cytoplasm_per_cell(
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    coding_key: wp.array3d(dtype=key_chunk),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    source_in: wp.array2d(dtype=wp.float64),
    cyto_key_in: wp.array2d(dtype=key_chunk),
    # Data out:
    cyto_key_out: wp.array2d(dtype=key_chunk),
    cyto_value_out: wp.array2d(dtype=key_chunk),
    cyto_conc_out: wp.array2d(dtype=conc_chunk),
):
    # CPU layout: one thread per cell, protein by protein over the whole raster, so an
    # absent protein is skipped once per cell and a Warp thread's fixed cost is paid
    # once; the max runs on CHUNK pixels at a time, which the C compiler vectorises.
    # `cyto_key` is this cell's scratch row: written, then read back, by this thread.
    c = wp.tid()
    g = cell_genome_in[c]
    n_chunks = cyto_key_in.shape[1]
    for q in range(n_chunks):
        cyto_key_out[c, q] = key_chunk()
    for l in range(gene_count[g]):
        if source_in[c, l] > wp.float64(0.0):  # present
            for q in range(n_chunks):
                cyto_key_out[c, q] = wp.max(cyto_key_in[c, q], coding_key[g, l, q])
    for q in range(n_chunks):  # the pad stays 0: its keys are 0
        keys = cyto_key_in[c, q]
        values = keys / KEY_SHIFT  # keys are >= 0
        concs = conc_chunk()
        for k in range(wp.static(CHUNK)):
            if values[k] > 0:
                concs[k] = source_in[c, merge_winner(keys[k])]
        cyto_value_out[c, q] = values
        cyto_conc_out[c, q] = concs


@wp.func
def _express(
    c: int,
    l: int,
    g: int,
    t: int,
    distance: int,
    total: wp.float64,
    # Model:
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    promoter_size: wp.array2d(dtype=wp.int32),
    behavioural_gate: wp.array(dtype=wp.int32),
    # Data in:
    conc_in: wp.array2d(dtype=wp.float64),
    # Data out:
    conc_out: wp.array2d(dtype=wp.float64),
    behaviour_out: wp.array2d(dtype=wp.float64),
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
            conc_out[c, l] = wp.clamp(conc_in[c, l] + gain, wp.float64(0.0), wp.float64(MAX_CONC))
        else:
            sign = wp.float64(-1.0)
            if a > wp.float64(0.0):
                sign = wp.float64(1.0)
            behaviour_out[c, l] = sign * (mean - ct)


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
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    command_threshold: wp.array(dtype=wp.float64),
    # Data in:
    behaviour_in: wp.array2d(dtype=wp.float64),
    ticks_in: wp.array(dtype=wp.int32),
    # Data out:
    ticks_out: wp.array(dtype=wp.int32),
    output_out: wp.array(dtype=wp.float64),
    command_out: wp.array(dtype=wp.int32),
):
    # The cell's output and command (docs/model.md §5.8–9), once its genes are expressed;
    # `command_threshold[g]` is genome g's option θ.
    total = wp.float64(0.0)
    for l in range(gene_count[g]):
        if gene_type[g, l] == BEHAVIOURAL:
            total += behaviour_in[c, l]
    o = wp.clamp(total, wp.float64(-MAX_CONC), wp.float64(MAX_CONC))
    output_out[c] = o
    u = o / wp.float64(MAX_CONC)
    cmd = int(0)
    theta = command_threshold[g]
    if u > theta:
        cmd = 1
    elif u < -theta:
        cmd = -1
    command_out[c] = cmd
    ticks_out[c] = ticks_in[c] + 1


# The matching (docs/model.md §5.4–7) of every regulatory and behavioural gene against the
# cytoplasm built from the concentrations before production, so the update is
# synchronous. D is an integer sum and the concentrations are multiples of QUANTUM, so
# both sums are exact in any order and the two layouts agree bit for bit.


@wp.kernel
def _cell_block(
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    coding_key: wp.array3d(dtype=wp.int32),
    promoter_row: wp.array3d(dtype=wp.int32),
    promoter_size: wp.array2d(dtype=wp.int32),
    behavioural_gate: wp.array(dtype=wp.int32),
    command_threshold: wp.array(dtype=wp.float64),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    source_in: wp.array2d(dtype=wp.float64),
    cyto_value_in: wp.array2d(dtype=wp.int32),
    cyto_conc_in: wp.array2d(dtype=wp.float64),
    conc_in: wp.array2d(dtype=wp.float64),
    behaviour_in: wp.array2d(dtype=wp.float64),
    ticks_in: wp.array(dtype=wp.int32),
    # Data out:
    cyto_value_out: wp.array2d(dtype=wp.int32),
    cyto_conc_out: wp.array2d(dtype=wp.float64),
    conc_out: wp.array2d(dtype=wp.float64),
    behaviour_out: wp.array2d(dtype=wp.float64),
    ticks_out: wp.array(dtype=wp.int32),
    output_out: wp.array(dtype=wp.float64),
    command_out: wp.array(dtype=wp.int32),
):
    # CUDA layout: one block per cell (`wp.launch_tiled`); thread `lane` merges and
    # matches pixels lane, lane + block_dim, … (coalesced rows), a block reduction sums
    # each gene's D and concentrations, and lane 0 expresses the gene. On the CPU a
    # block is one thread, which takes every pixel.
    c, lane = wp.tid()
    g = cell_genome_in[c]
    n_genes = gene_count[g]
    pixels = coding_key.shape[2]
    width = wp.block_dim()
    for p in range(lane, pixels, width):
        key = int(0)
        for l in range(n_genes):
            if source_in[c, l] > wp.float64(0.0):  # present
                key = wp.max(key, coding_key[g, l, p])
        value = key >> 16  # key // KEY_SHIFT
        cc = wp.float64(0.0)
        if value > 0:
            cc = source_in[c, merge_winner(key)]
        cyto_value_out[c, p] = value  # read back below by this same thread only
        cyto_conc_out[c, p] = cc
    for l in range(n_genes):
        t = _matched_type(gene_count, gene_type, g, l)
        if t >= 0:  # the same branch for the whole block, as the reduction needs
            distance = int(0)
            total = wp.float64(0.0)
            for p in range(lane, pixels, width):
                pv = promoter_row[g, l, p]
                if pv > 0:
                    distance += wp.abs(cyto_value_in[c, p] - pv)
                    total += cyto_conc_in[c, p]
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
                    conc_in,
                    conc_out,
                    behaviour_out,
                )
    if lane == 0:
        _output_and_command(
            c,
            g,
            gene_count,
            gene_type,
            command_threshold,
            behaviour_in,
            ticks_in,
            ticks_out,
            output_out,
            command_out,
        )


@wp.kernel
def _promoter_match_chunks(
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    promoter_row: wp.array3d(dtype=key_chunk),
    promoter_size: wp.array2d(dtype=wp.int32),
    behavioural_gate: wp.array(dtype=wp.int32),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    cyto_value_in: wp.array2d(dtype=key_chunk),
    cyto_conc_in: wp.array2d(dtype=conc_chunk),
    conc_in: wp.array2d(dtype=wp.float64),
    # Data out:
    conc_out: wp.array2d(dtype=wp.float64),
    behaviour_out: wp.array2d(dtype=wp.float64),
):
    # CPU layout: one thread per (cell, gene), CHUNK pixels at a time as vectors, which
    # the C compiler vectorises; CHUNK partial sums, so no chain of dependent float64
    # adds bounds the loop. The pad pixels have promoter 0, so the mask drops them.
    c, l = wp.tid()
    g = cell_genome_in[c]
    t = _matched_type(gene_count, gene_type, g, l)
    if t < 0:
        return
    distance = int(0)
    lanes = conc_chunk()
    one = key_chunk(1)
    for q in range(cyto_value_in.shape[1]):
        pv = promoter_row[g, l, q]
        mask = wp.min(pv, one)  # 1 on M (non-black promoter pixels), else 0
        distance += wp.dot(wp.abs(cyto_value_in[c, q] - pv), mask)
        lanes += wp.cw_mul(cyto_conc_in[c, q], conc_chunk(mask))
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
        conc_in,
        conc_out,
        behaviour_out,
    )


@wp.kernel
def _cell_output(
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    command_threshold: wp.array(dtype=wp.float64),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    behaviour_in: wp.array2d(dtype=wp.float64),
    ticks_in: wp.array(dtype=wp.int32),
    # Data out:
    ticks_out: wp.array(dtype=wp.int32),
    output_out: wp.array(dtype=wp.float64),
    command_out: wp.array(dtype=wp.int32),
):
    c = wp.tid()
    _output_and_command(
        c,
        cell_genome_in[c],
        gene_count,
        gene_type,
        command_threshold,
        behaviour_in,
        ticks_in,
        ticks_out,
        output_out,
        command_out,
    )


# ---- cells that talk (docs/model.md §6) ------------------------------------------------------


@wp.func
def neighbour_signal(output: wp.float64) -> wp.float64:
    """What a cell's output o is to the module mated to it: (1 + o/200)/2 (reference.neighbour_signal)."""
    return (wp.float64(1.0) + output / wp.float64(MAX_CONC)) / wp.float64(2.0)


@wp.kernel
def _neighbour_inputs(
    # Model:
    neighbour: wp.array2d(dtype=wp.int32),
    column: int,
    # Data in:
    output_in: wp.array(dtype=wp.float64),
    silent_in: wp.array2d(dtype=wp.int32),
    # Data out:
    inputs_out: wp.array2d(dtype=wp.float64),
):
    # Cell c = r * M + m is module m of robot r; its input column + k is what it hears at
    # connector k: the output (of the last tick) of the module mated there, 0 where none
    # is or that module is silent (failed).
    c, k = wp.tid()
    n_modules = neighbour.shape[0]
    r = c // n_modules
    other = neighbour[c - r * n_modules, k]
    heard = wp.float64(0.0)
    if other >= 0:
        if silent_in[r, other] == 0:
            heard = neighbour_signal(output_in[r * n_modules + other])
    inputs_out[c, column + k] = heard


# ---- host functions ----------------------------------------------------------------------


def put_genomes(
    genomes: list[Genome],
    device=None,
    side: int = SIDE,
    iterations: int = ITERATIONS,
    max_genes: int | None = None,
    options: FgrnOptions | list[FgrnOptions] | None = None,
) -> GenomeBatch:
    """The genomes packed into a `GenomeBatch` on `device`, every protein rasterised once
    (the arguments are `GenomeBatch.allocate`'s)."""
    batch = GenomeBatch.allocate(genomes, device, side, iterations, max_genes, options)
    rasterise_genomes(batch)
    return batch


def load_genomes(
    batch: GenomeBatch, genomes: list[Genome], options: FgrnOptions | list[FgrnOptions] | None = None
) -> None:
    """Put `genomes` in `batch` and rasterise them, in place (`GenomeBatch.assign`): work
    captured on the batch's arrays (a CUDA graph) then runs the new genomes, and no
    device memory is allocated or freed."""
    batch.assign(genomes, options)
    rasterise_genomes(batch)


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
        inputs=[genomes.gene_type, genomes.env_rank, cells.cell_genome, cells.ticks, inputs, cells.conc],
        outputs=[cells.conc, cells.source],
        device=genomes.device,
    )


def tick(
    genomes: GenomeBatch, cells: CellState, inputs: wp.array, per_block: bool | None = None, block_dim: int = BLOCK_DIM
):
    """One developmental cycle of every cell (docs/model.md §5), all on the device.

    `inputs` is a float64 array (C, n_inputs) with values in [0, 1]; each cell runs
    under its genome's options (`put_genomes(options=…)`). Afterwards `cells.output`
    and `cells.command` hold this tick's results. `per_block` picks the layout
    (default: per block on CUDA, per thread on the CPU): a block of `block_dim` threads
    per cell that share its pixels, or one thread per cell for the merge and one per
    (cell, gene) for the matching, on vectors of CHUNK pixels. Both give the same bits."""
    device = genomes.device
    n, length = cells.n_cells, genomes.max_genes
    if per_block is None:
        per_block = wp.get_device(device).is_cuda
    sources(genomes, cells, inputs)
    if per_block:
        wp.launch_tiled(
            _cell_block,
            dim=n,
            inputs=[
                genomes.gene_count,
                genomes.gene_type,
                genomes.affinity,
                genomes.conc_threshold,
                genomes.coding_key,
                genomes.promoter_row,
                genomes.promoter_size,
                genomes.behavioural_gate,
                genomes.command_threshold,
                cells.cell_genome,
                cells.source,
                cells.cyto_value,
                cells.cyto_conc,
                cells.conc,
                cells.behaviour,
                cells.ticks,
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
    cyto_key = chunks(cells.cyto_key)
    wp.launch(
        _cytoplasm_per_cell,
        dim=n,
        inputs=[genomes.gene_count, chunks(genomes.coding_key), cells.cell_genome, cells.source, cyto_key],
        outputs=[cyto_key, chunks(cells.cyto_value), chunks(cells.cyto_conc)],
        device=device,
    )
    wp.launch(
        _promoter_match_chunks,
        dim=(n, length),
        inputs=[
            genomes.gene_count,
            genomes.gene_type,
            genomes.affinity,
            genomes.conc_threshold,
            chunks(genomes.promoter_row),
            genomes.promoter_size,
            genomes.behavioural_gate,
            cells.cell_genome,
            chunks(cells.cyto_value),
            chunks(cells.cyto_conc),
            cells.conc,
        ],
        outputs=[cells.conc, cells.behaviour],
        device=device,
    )
    wp.launch(
        _cell_output,
        dim=n,
        inputs=[
            genomes.gene_count,
            genomes.gene_type,
            genomes.command_threshold,
            cells.cell_genome,
            cells.behaviour,
            cells.ticks,
        ],
        outputs=[cells.ticks, cells.output, cells.command],
        device=device,
    )


def neighbour_inputs(cells: CellState, neighbour: wp.array, silent: wp.array, column: int, inputs: wp.array) -> None:
    """Before a tick: each cell's neighbour inputs (docs/model.md §6) into `inputs`
    (float64 (C, n_inputs)) from `column` on, from the outputs of the tick before.
    The cells are robots of M modules in a row (cell r·M + m); `neighbour` (M, K) int32
    is the module mated at each connector (-1: none); `silent` (R, M) int32, nonzero
    where a module sends nothing (failed). `reference.neighbour_inputs` is the rule."""
    wp.launch(
        _neighbour_inputs,
        dim=(cells.n_cells, neighbour.shape[1]),
        inputs=[neighbour, int(column), cells.output, silent],
        outputs=[inputs],
        device=inputs.device,
    )
