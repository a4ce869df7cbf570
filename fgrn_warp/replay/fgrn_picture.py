"""Inside the FGRN (PNG): the genome's proteins as images, and per module over time
which genes were active and the regulatory concentrations.

The cells are re-run with the NumPy reference (`fgrn_warp.fgrn.reference.ReferenceCell`),
driven by each module's own inputs at each decision as the episode recorded them (the
sensors' too, docs/model.md §6), one tick per decision, exactly as the episode's cells
were; the commands it gives are checked against the episode's. Inputs that change
during the trial (tilt every step, neighbours) are drawn beside the regulatory
concentrations, as the environmental proteins' concentrations (200 × input).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgrn_warp.fgrn.genome import BEHAVIOURAL, ENVIRONMENTAL, RECEPTOR, REGULATORY, TYPE_NAMES, Genome
from fgrn_warp.fgrn.reference import ITERATIONS, MAX_CONC, SIDE, ReferenceCell
from fgrn_warp.folders import replacing
from fgrn_warp.replay.record import Replay, temporary_beside

DPI = 100
WIDTH = 1200  # px; the height follows the genome length and the module count
GENES_PER_ROW = 10
TYPE_COLOURS = {REGULATORY: "tab:purple", BEHAVIOURAL: "tab:red", RECEPTOR: "tab:green", ENVIRONMENTAL: "tab:blue"}
TYPE_SHORT = {REGULATORY: "reg", BEHAVIOURAL: "beh", RECEPTOR: "rec", ENVIRONMENTAL: "env"}


@dataclass
class CellTrace:
    """One cell's record over `ticks` decisions (from the reference)."""

    active: np.ndarray  # bool (T, L): regulatory gene raised its concentration / behavioural gene bound
    regulatory: np.ndarray  # float (T, R): regulatory concentrations after each tick, genome order
    output: np.ndarray  # float (T,)
    command: np.ndarray  # int (T,)


def trace_cell(genome: Genome, inputs, ticks: int, rasters=None, options=None) -> CellTrace:
    """Tick a reference cell `ticks` times with `inputs`, one vector for every tick or one
    row per tick (T, n), under the FGRN rules `options` (default: the project's).

    ReferenceCell does not report which genes bound, so activity is read off its state:
    a regulatory gene is active when its concentration rose above the decayed value
    (binding always adds a positive amount, docs/model.md §5); a behavioural gene is active when
    it bound, found by ticking a copy whose behavioural outputs start as NaN (a binding
    gene overwrites its own)."""
    cell = ReferenceCell(genome, rasters=rasters, options=options)
    types = genome.types
    regulatory = types == REGULATORY
    behavioural = types == BEHAVIOURAL
    active = np.zeros((ticks, len(genome)), bool)
    conc = np.zeros((ticks, int(regulatory.sum())))
    output = np.zeros(ticks)
    command = np.zeros(ticks, np.int32)
    per_tick = np.broadcast_to(np.asarray(inputs, np.float64), (ticks, np.shape(inputs)[-1]))
    for t in range(ticks):
        inputs = per_tick[t]
        decayed = cell.conc if cell.ticks == 0 else np.maximum(0.8 * cell.conc - 0.2, 0.0)
        probe = copy.copy(cell)
        probe.conc, probe.behaviour = cell.conc.copy(), cell.behaviour.copy()
        probe.behaviour[behavioural] = np.nan
        with np.errstate(invalid="ignore"):
            probe.tick(inputs)
        output[t], command[t] = cell.tick(inputs)
        active[t] = (regulatory & (cell.conc > decayed)) | (behavioural & np.isfinite(probe.behaviour))
        conc[t] = cell.conc[regulatory]
    return CellTrace(active, conc, output, command)


def _gene_label(genome: Genome, g: int) -> str:
    t = int(genome.types[g])
    if t == ENVIRONMENTAL:
        return f"g{g} env in{int(np.count_nonzero(genome.types[:g] == ENVIRONMENTAL))}"
    return f"g{g} {TYPE_SHORT[t]}"


def write_fgrn_picture(replay: Replay, path: Path, width: int = WIDTH) -> Path:
    """Draw the proteins and every module's gene activity and regulatory concentrations
    into `path` (PNG, `width` pixels wide), written whole."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    genome = replay.source.genome
    n_genes = len(genome)
    cell = ReferenceCell(genome)
    rasters = (cell.promoter, cell.coding)
    ticks = replay.commands.shape[0]
    names = replay.module_names
    m = len(names)
    traces = [
        None
        if replay.failed[i]
        else trace_cell(genome, replay.tick_inputs[:, i], ticks, rasters, replay.source.options)
        for i in range(m)
    ]

    gene_rows = -(-n_genes // GENES_PER_ROW)
    module_rows = -(-m // 2)
    protein_h, module_h = 2.3, 1.7  # inches per gene row / module row
    height_in = 0.5 + gene_rows * protein_h + module_rows * module_h + 0.4
    fig = Figure(figsize=(width / DPI, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.suptitle(
        f"{replay.source.label}: {n_genes} genes "
        + ", ".join(f"{genome.count(t)} {TYPE_NAMES[t]}" for t in range(4))
        + f" - proteins (top) and each module's cell over {ticks} decisions",
        fontsize=10,
    )
    top = 1 - 0.5 / height_in
    split = top - gene_rows * protein_h / height_in
    outer_p = fig.add_gridspec(
        2 * gene_rows,
        GENES_PER_ROW,
        left=0.05,
        right=0.99,
        top=top - 0.02,
        bottom=split + 0.01,
        hspace=0.45,
        wspace=0.15,
    )
    for g in range(n_genes):
        row, col = divmod(g, GENES_PER_ROW)
        colour = TYPE_COLOURS[int(genome.types[g])]
        for k, (raster, what) in enumerate(((rasters[0][g], "promoter"), (rasters[1][g], "coding"))):
            ax = fig.add_subplot(outer_p[2 * row + k, col])
            ax.imshow(
                np.asarray(raster).reshape(SIDE, SIDE),
                cmap="gray",
                vmin=0,
                vmax=ITERATIONS,
                origin="lower",
                interpolation="nearest",
            )
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_color(colour)
                spine.set_linewidth(2)
            if k == 0:
                ax.set_title(_gene_label(genome, g), fontsize=7, color=colour)
            if col == 0:
                ax.set_ylabel(what, fontsize=7)

    # Per module: gene activity (regulatory and behavioural genes) and concentrations.
    shown = np.flatnonzero((genome.types == REGULATORY) | (genome.types == BEHAVIOURAL))
    reg = np.flatnonzero(genome.types == REGULATORY)
    outer_m = fig.add_gridspec(
        module_rows,
        4,
        left=0.06,
        right=0.99,
        top=split - 0.035,
        bottom=0.4 / height_in,
        hspace=0.75,
        wspace=0.3,
        width_ratios=(1.0, 1.0, 1.0, 1.0),
    )
    on = ListedColormap([(0.95, 0.95, 0.95), (0.1, 0.1, 0.1)])
    times = np.arange(ticks) * replay.trial.control_period_s
    cmd_names = {1: "R", -1: "L", 0: "."}
    for i, name in enumerate(names):
        row, col = divmod(i, 2)
        ax_a = fig.add_subplot(outer_m[row, 2 * col])
        ax_c = fig.add_subplot(outer_m[row, 2 * col + 1])
        inputs = "".join(f"{v:g}" if v in (0.0, 1.0) else f"[{v:.2f}]" for v in replay.inputs[i])
        if traces[i] is None:
            for ax in (ax_a, ax_c):
                ax.set_facecolor((0.8, 0.8, 0.8))
                ax.set_xticks([])
                ax.set_yticks([])
                ax.text(
                    0.5,
                    0.5,
                    "FAILED\n(its cell has no influence)",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    fontsize=8,
                    color="0.2",
                )
            ax_a.set_title(f"{name}: failed", fontsize=8, loc="left", color="0.3")
            continue
        tr = traces[i]
        agrees = np.array_equal(tr.command, replay.commands[:, i])
        commands = "".join(cmd_names[int(c)] for c in tr.command[:40])
        ax_a.imshow(
            tr.active[:, shown].T,
            aspect="auto",
            cmap=on,
            vmin=0,
            vmax=1,
            interpolation="nearest",
            extent=(
                -0.5 * replay.trial.control_period_s,
                times[-1] + 0.5 * replay.trial.control_period_s,
                len(shown) - 0.5,
                -0.5,
            ),
        )
        ax_a.set_yticks(range(len(shown)), [_gene_label(genome, g) for g in shown], fontsize=6)
        ax_a.tick_params(axis="x", labelsize=6)
        ax_a.set_title(
            f"{name}  inputs {inputs}  {commands}" + ("" if agrees else "  (reference != episode!)"),
            fontsize=7,
            loc="left",
        )
        for k, g in enumerate(reg):
            ax_c.plot(times, tr.regulatory[:, k], lw=1.0, label=f"g{g}")
        sensed = replay.tick_inputs[:, i]
        for k in np.flatnonzero(np.ptp(sensed, axis=0) > 0):  # the sensors, as environmental concentrations
            ax_c.plot(times, MAX_CONC * sensed[:, k], lw=0.8, ls="--", label=replay.input_names[k])
        if not len(reg):
            ax_c.text(0.5, 0.5, "no regulatory genes", ha="center", va="center", transform=ax_c.transAxes, fontsize=7)
        ax_c.set_xlim(times[0] - 0.5 * replay.trial.control_period_s, times[-1] + 0.5 * replay.trial.control_period_s)
        ax_c.set_ylim(-5, MAX_CONC * 1.05)
        ax_c.tick_params(labelsize=6)
        ax_c.set_title("regulatory concentrations; dashed: sensors × 200", fontsize=7)
        if len(reg) or np.ptp(sensed, axis=0).any():
            ax_c.legend(fontsize=5, ncol=4, loc="upper right", frameon=False)
        if row == module_rows - 1:
            ax_a.set_xlabel("gene activity (dark = active) over time (s)", fontsize=6)
            ax_c.set_xlabel("time (s)", fontsize=6)
    with replacing(path, temporary_beside(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path
