"""The FGRN model (FGRN.md §1–§5) as Warp kernels over a batch of cells.

Cells belong to a batch of genomes of different lengths, held padded (structure of
arrays with a per-genome gene count). Two containers, in the style of mujoco_warp:

- `GenomeBatch`: what is fixed for a generation (gene tables, rasters, receptor masks);
- `CellState`: what changes every tick (concentrations, outputs, commands).

`rasterise_genomes` fills the rasters once per batch; `tick(genomes, cells, inputs)`
runs one developmental cycle of every cell. Every kernel writes only its own elements
and sums in a fixed order: no atomics, so results are deterministic by construction.
Protein pixels use float64 arithmetic so CPU and CUDA rasters are identical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from fgrn_warp.fgrn.genome import BEHAVIOURAL, ENVIRONMENTAL, RECEPTOR, REGULATORY, Genome
from fgrn_warp.fgrn.reference import ITERATIONS, MAX_CONC, PRESENT, SIDE

PADDING = -1  # gene type of the unused slots of a padded genome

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

    @classmethod
    def from_genomes(
        cls,
        genomes: list[Genome],
        device=None,
        side: int = SIDE,
        iterations: int = ITERATIONS,
        max_genes: int | None = None,
    ) -> "GenomeBatch":
        """Pack genomes into padded arrays on `device` and rasterise every protein once.

        `max_genes` pads every genome to at least that many gene slots (padding is
        inert), so batches of different genomes can share the same array shapes."""
        if not genomes:
            raise ValueError("a GenomeBatch needs at least one genome")
        g_count, length = len(genomes), max(max(len(g) for g in genomes), max_genes or 0)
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
        batch = cls(
            n_genomes=g_count,
            max_genes=length,
            side=side,
            iterations=iterations,
            gene_count=wp.array(np.array([len(g) for g in genomes], np.int32), dtype=wp.int32, device=device),
            gene_type=wp.array(types, dtype=wp.int32, device=device),
            env_rank=wp.array(env_rank, dtype=wp.int32, device=device),
            affinity=wp.array(affinity, dtype=wp.float64, device=device),
            conc_threshold=wp.array(conc, dtype=wp.float64, device=device),
            windows=wp.array(windows, dtype=wp.vec3d, device=device),
            rasters=wp.zeros((g_count, length, 2, side * side), dtype=wp.uint8, device=device),
            promoter_size=wp.zeros((g_count, length), dtype=wp.int32, device=device),
            receptor_mask=wp.zeros((g_count, side * side), dtype=wp.uint8, device=device),
        )
        rasterise_genomes(batch)
        return batch

    @property
    def device(self):
        return self.gene_type.device

    def arrays(self) -> tuple[wp.array, ...]:
        return (self.gene_count, self.gene_type, self.env_rank, self.affinity, self.conc_threshold,
                self.windows, self.rasters, self.promoter_size, self.receptor_mask)

    def assign(self, other: "GenomeBatch") -> None:
        """Copy `other` (same shapes) into this batch's arrays, so that work captured on
        them (a CUDA graph) runs the new genomes."""
        if (other.n_genomes, other.max_genes, other.side) != (self.n_genomes, self.max_genes, self.side):
            raise ValueError("GenomeBatch.assign needs a batch of the same shape")
        for dst, src in zip(self.arrays(), other.arrays()):
            wp.copy(dst, src)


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
    # int32, not uint8: byte stores alias everything in C, which slows the CPU loops.
    cyto_value: wp.array  # int32 (C, S*S): this tick's cytoplasm pixels
    cyto_conc: wp.array  # float64 (C, S*S): and their concentrations
    env_value: wp.array  # int32 (C, S*S): scratch of the per-cell layout: merged environment
    env_conc: wp.array  # float64 (C, S*S)

    @classmethod
    def create(cls, genomes: GenomeBatch, cell_genome) -> "CellState":
        """Cells at birth (all concentrations and outputs 0) for the given genome indices."""
        device = genomes.device
        cell_genome = np.asarray(cell_genome, np.int32).reshape(-1)
        if cell_genome.size and (cell_genome.min() < 0 or cell_genome.max() >= genomes.n_genomes):
            raise ValueError(f"cell_genome indices must lie in [0, {genomes.n_genomes})")
        n, length, pixels = cell_genome.shape[0], genomes.max_genes, genomes.side * genomes.side
        return cls(
            n_cells=n,
            cell_genome=wp.array(cell_genome, dtype=wp.int32, device=device),
            ticks=wp.zeros(n, dtype=wp.int32, device=device),
            conc=wp.zeros((n, length), dtype=wp.float64, device=device),
            behaviour=wp.zeros((n, length), dtype=wp.float64, device=device),
            output=wp.zeros(n, dtype=wp.float64, device=device),
            command=wp.zeros(n, dtype=wp.int32, device=device),
            cyto_value=wp.zeros((n, pixels), dtype=wp.int32, device=device),
            cyto_conc=wp.zeros((n, pixels), dtype=wp.float64, device=device),
            env_value=wp.zeros((n, pixels), dtype=wp.int32, device=device),
            env_conc=wp.zeros((n, pixels), dtype=wp.float64, device=device),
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
    # One thread per genome: the receptor mask (FGRN.md §5.3) and the promoter sizes |M|.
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
def _env_conc(inputs: wp.array2d(dtype=wp.float64), c: int, rank: int) -> wp.float64:
    # The k-th environmental gene is bound to input k; beyond the inputs it stays at 200.
    if rank < inputs.shape[1]:
        return wp.float64(MAX_CONC) * inputs[c, rank]
    return wp.float64(MAX_CONC)


@wp.kernel
def _decay(ticks: wp.array(dtype=wp.int32), conc: wp.array2d(dtype=wp.float64)):
    c, l = wp.tid()
    if ticks[c] > 0:
        conc[c, l] = wp.max(wp.float64(0.8) * conc[c, l] - wp.float64(0.2), wp.float64(0.0))


@wp.kernel
def _cytoplasm_per_pixel(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    env_rank: wp.array2d(dtype=wp.int32),
    rasters: wp.array4d(dtype=wp.uint8),
    receptor_mask: wp.array2d(dtype=wp.uint8),
    conc: wp.array2d(dtype=wp.float64),
    inputs: wp.array2d(dtype=wp.float64),
    cyto_value: wp.array2d(dtype=wp.int32),
    cyto_conc: wp.array2d(dtype=wp.float64),
):
    # GPU layout: one thread per (cell, pixel), the merges in registers. Merge rule:
    # strictly paler wins, so ties keep the earlier protein and black (0) never wins.
    c, p = wp.tid()
    g = cell_genome[c]
    present = wp.float64(PRESENT)
    e_v = int(0)
    e_c = wp.float64(0.0)
    r_v = int(0)
    r_c = wp.float64(0.0)
    for l in range(gene_count[g]):
        t = gene_type[g, l]
        if t == ENVIRONMENTAL:
            ce = _env_conc(inputs, c, env_rank[g, l])
            if ce > present:
                v = int(rasters[g, l, 1, p])
                if v > e_v:
                    e_v = v
                    e_c = ce
        elif t == REGULATORY:
            cg = conc[c, l]
            if cg > present:
                v = int(rasters[g, l, 1, p])
                if v > r_v:
                    r_v = v
                    r_c = cg
    # The masked environment comes last: it wins only where strictly paler.
    if receptor_mask[g, p] > wp.uint8(0) and e_v > r_v:
        r_v = e_v
        r_c = e_c
    cyto_value[c, p] = r_v
    cyto_conc[c, p] = r_c


@wp.kernel
def _cytoplasm_per_cell(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    env_rank: wp.array2d(dtype=wp.int32),
    rasters: wp.array(dtype=wp.uint8),
    receptor_mask: wp.array(dtype=wp.uint8),
    conc: wp.array2d(dtype=wp.float64),
    inputs: wp.array2d(dtype=wp.float64),
    pixels: int,
    cyto_value: wp.array(dtype=wp.int32),
    cyto_conc: wp.array(dtype=wp.float64),
    env_value: wp.array(dtype=wp.int32),
    env_conc: wp.array(dtype=wp.float64),
):
    # CPU layout: one thread per cell, gene by gene over the whole raster, so absent
    # proteins are skipped once per cell and a Warp thread's fixed cost is paid once.
    # The same merge as _cytoplasm_per_pixel, as one integer max per pixel and gene:
    # key = value * 2^16 + (2^16 - 1 - gene), so the paler protein wins and, at equal
    # value, the earlier one; a black pixel's key (value 0) loses to any non-black one,
    # and its concentration is 0 at the end. The winner's concentration is looked up
    # once per pixel at the end. Flat arrays keep the inner loops to one add per index.
    c = wp.tid()
    g = cell_genome[c]
    row = c * pixels
    present = wp.float64(PRESENT)
    for p in range(pixels):
        cyto_value[row + p] = 0
        env_value[row + p] = 0
    for l in range(gene_count[g]):
        t = gene_type[g, l]
        coding = ((g * gene_type.shape[1] + l) * 2 + 1) * pixels
        tag = 65535 - l
        if t == ENVIRONMENTAL:
            if _env_conc(inputs, c, env_rank[g, l]) > present:
                for p in range(pixels):
                    env_value[row + p] = wp.max(int(rasters[coding + p]) * 65536 + tag, env_value[row + p])
        elif t == REGULATORY:
            if conc[c, l] > present:
                for p in range(pixels):
                    cyto_value[row + p] = wp.max(int(rasters[coding + p]) * 65536 + tag, cyto_value[row + p])
    mask = g * pixels
    for p in range(pixels):
        rk = cyto_value[row + p]
        ek = env_value[row + p]
        rv = rk // 65536
        ev = (ek // 65536) * int(receptor_mask[mask + p])  # the mask is 0 or 1
        value = rv
        cc = wp.float64(0.0)
        if ev > rv:
            value = ev
            le = 65535 - ek % 65536
            cc = _env_conc(inputs, c, env_rank[g, le])
        elif rv > 0:
            cc = conc[c, 65535 - rk % 65536]
        cyto_value[row + p] = value
        cyto_conc[row + p] = cc


@wp.kernel
def _promoter_match(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    affinity: wp.array2d(dtype=wp.float64),
    conc_threshold: wp.array2d(dtype=wp.float64),
    rasters: wp.array4d(dtype=wp.uint8),
    promoter_size: wp.array2d(dtype=wp.int32),
    cyto_value: wp.array2d(dtype=wp.int32),
    cyto_conc: wp.array2d(dtype=wp.float64),
    conc: wp.array2d(dtype=wp.float64),
    behaviour: wp.array2d(dtype=wp.float64),
):
    # One thread per (cell, gene): matching, activation and production (FGRN.md §5.4–7).
    # Each thread writes only its own gene, after the cytoplasm was built from the
    # concentrations before production, so the update is synchronous.
    c, l = wp.tid()
    g = cell_genome[c]
    if l >= gene_count[g]:
        return
    t = gene_type[g, l]
    if t != REGULATORY and t != BEHAVIOURAL:
        return
    distance = int(0)
    total = wp.float64(0.0)
    for p in range(cyto_value.shape[1]):
        pv = int(rasters[g, l, 0, p])
        if pv > 0:
            distance += wp.abs(cyto_value[c, p] - pv)
            total += cyto_conc[c, p]
    size = promoter_size[g, l]
    mean = wp.float64(0.0)
    if size > 0:
        mean = total / wp.float64(size)
    at = affinity[g, l]
    ct = conc_threshold[g, l]
    binds = False
    if at < wp.float64(0.0):
        binds = wp.float64(distance) < -at
    else:
        binds = wp.float64(distance) > at
    if not binds or mean < ct:
        return
    if t == REGULATORY:
        gain = mean * wp.tanh((mean - ct) / wp.float64(30.0)) / wp.float64(2.0)
        conc[c, l] = wp.clamp(conc[c, l] + gain, wp.float64(0.0), wp.float64(MAX_CONC))
    else:
        sign = wp.float64(-1.0)
        if at > wp.float64(0.0):
            sign = wp.float64(1.0)
        behaviour[c, l] = sign * (mean - ct)


@wp.kernel
def _cell_output(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    behaviour: wp.array2d(dtype=wp.float64),
    ticks: wp.array(dtype=wp.int32),
    output: wp.array(dtype=wp.float64),
    command: wp.array(dtype=wp.int32),
):
    c = wp.tid()
    g = cell_genome[c]
    total = wp.float64(0.0)
    for l in range(gene_count[g]):
        if gene_type[g, l] == BEHAVIOURAL:
            total += behaviour[c, l]
    o = wp.clamp(total, wp.float64(-MAX_CONC), wp.float64(MAX_CONC))
    output[c] = o
    u = o / wp.float64(MAX_CONC)
    cmd = int(0)
    if u > wp.float64(1.0) / wp.float64(3.0):
        cmd = 1
    elif u < wp.float64(-1.0) / wp.float64(3.0):
        cmd = -1
    command[c] = cmd
    ticks[c] = ticks[c] + 1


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


def tick(genomes: GenomeBatch, cells: CellState, inputs: wp.array, per_pixel: bool | None = None):
    """One developmental cycle of every cell (FGRN.md §5), all on the device.

    `inputs` is a float64 array (C, n_inputs) with values in [0, 1]. Afterwards
    `cells.output` and `cells.command` hold this tick's results. `per_pixel` picks the
    cytoplasm layout (default: per pixel on CUDA, per cell on the CPU); both give the
    same result."""
    device = genomes.device
    n, length, pixels = cells.n_cells, genomes.max_genes, genomes.side * genomes.side
    wp.launch(_decay, dim=(n, length), inputs=[cells.ticks], outputs=[cells.conc], device=device)
    if per_pixel is None:
        per_pixel = wp.get_device(device).is_cuda
    if per_pixel:
        wp.launch(
            _cytoplasm_per_pixel,
            dim=(n, pixels),
            inputs=[cells.cell_genome, genomes.gene_count, genomes.gene_type, genomes.env_rank, genomes.rasters,
                    genomes.receptor_mask, cells.conc, inputs],
            outputs=[cells.cyto_value, cells.cyto_conc],
            device=device,
        )
    else:
        wp.launch(
            _cytoplasm_per_cell,
            dim=n,
            inputs=[cells.cell_genome, genomes.gene_count, genomes.gene_type, genomes.env_rank,
                    genomes.rasters.flatten(), genomes.receptor_mask.flatten(), cells.conc, inputs, pixels],
            outputs=[cells.cyto_value.flatten(), cells.cyto_conc.flatten(), cells.env_value.flatten(),
                     cells.env_conc.flatten()],
            device=device,
        )
    wp.launch(
        _promoter_match,
        dim=(n, length),
        inputs=[
            cells.cell_genome,
            genomes.gene_count,
            genomes.gene_type,
            genomes.affinity,
            genomes.conc_threshold,
            genomes.rasters,
            genomes.promoter_size,
            cells.cyto_value,
            cells.cyto_conc,
        ],
        outputs=[cells.conc, cells.behaviour],
        device=device,
    )
    wp.launch(
        _cell_output,
        dim=n,
        inputs=[cells.cell_genome, genomes.gene_count, genomes.gene_type, cells.behaviour],
        outputs=[cells.ticks, cells.output, cells.command],
        device=device,
    )


def bytes_per_cell_tick(genomes: GenomeBatch, n_inputs: int) -> int:
    """Bytes one cell-tick reads and writes in global memory, counting each genome
    table read once per cell (an upper bound: cells of one genome share it in cache)."""
    length, pixels = genomes.max_genes, genomes.side * genomes.side
    decay = length * 8 * 2 + 4
    cytoplasm = length * (4 + 4 + 8 + pixels) + n_inputs * 8 + pixels * (1 + 1 + 8)
    match = length * (4 + 8 + 8 + 4 + 8 + 8) + length * pixels  # tables, conc, promoters
    match += pixels * (1 + 8) * length  # each matched gene rereads the cytoplasm
    output = length * (4 + 8) + 4 + 4 + 8 + 4
    return decay + cytoplasm + match + output
