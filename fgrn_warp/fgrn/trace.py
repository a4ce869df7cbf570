"""Run single cells for a number of ticks: the kernels or the NumPy reference."""

from __future__ import annotations

import numpy as np
import warp as wp

from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fgrn.reference import ReferenceCell


def trace_cells(
    genomes: list[Genome],
    inputs: np.ndarray,
    ticks: int,
    device: str = "cpu",
    options: FgrnOptions | None = None,
    per_block: bool | None = None,
) -> list[list[dict]]:
    """One cell per genome, each with its row of `inputs`, through the Warp kernels,
    under `options` (default: the project's) and the layout `per_block` (default: the
    device's).

    Returns per cell a list of ticks: {"output", "command", "regulatory"}."""
    from fgrn_warp.fgrn.kernels import put_genomes, tick
    from fgrn_warp.fgrn.types import CellState

    batch = put_genomes(genomes, device=device, options=options)
    cells = CellState.create(batch, np.arange(len(genomes)))
    cell_inputs = wp.array(np.asarray(inputs, np.float64).reshape(len(genomes), -1), dtype=wp.float64, device=device)
    traces: list[list[dict]] = [[] for _ in genomes]
    for _ in range(ticks):
        tick(batch, cells, cell_inputs, per_block=per_block)
        outputs, commands = cells.output.numpy(), cells.command.numpy()
        for c, regulatory in enumerate(cells.regulatory(batch)):
            traces[c].append(
                {"output": float(outputs[c]), "command": int(commands[c]), "regulatory": [float(v) for v in regulatory]}
            )
    return traces


def trace_reference(genome: Genome, inputs, ticks: int, options: FgrnOptions | None = None) -> list[dict]:
    """The same record as `trace_cells` for one cell, from the NumPy reference."""
    cell = ReferenceCell(genome, options=options)
    out = []
    for _ in range(ticks):
        output, command = cell.tick(inputs)
        out.append({"output": output, "command": command, "regulatory": cell.regulatory()})
    return out
