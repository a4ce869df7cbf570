"""Hooks for the benchmarks and the tests, kept out of the package (issue 48).

Nothing of the evolution, the replay or any command uses this module. It reaches into
an `Episode` to time its parts apart (`benchmarks/bench_episode.py`) and counts the
FGRN kernels' memory traffic (`benchmarks/bench_kernels.py`):

- `fgrn_off(episode)`: the physics alone, each decision replaying the commands the
  episode's previous trial logged instead of ticking the cells;
- `fgrn_tick(episode)`: one FGRN tick of the cells of the episode's last batch, alone;
- `bytes_per_cell_tick(genomes, …)`: the global-memory bytes of one cell-tick.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import warp as wp

from fgrn_warp.fgrn.kernels import tick
from fgrn_warp.fgrn.types import CellState, GenomeBatch
from fgrn_warp.sim.episode import Episode


@wp.kernel
def _replay_commands(
    command_log: wp.array3d(dtype=wp.int32),
    decision: wp.array(dtype=wp.int32),
    cell_command: wp.array(dtype=wp.int32),
):
    # The cells "decide" what the last coupled trial logged at this decision.
    w, m = wp.tid()
    cell_command[w * command_log.shape[2] + m] = command_log[w, decision[0], m]


@contextmanager
def fgrn_off(episode: Episode) -> Iterator[None]:
    """Within: `episode.run` simulates the motion of its previous trial (same commands,
    same physics) with no FGRN tick. Its captured stages are dropped on the way in and
    out, as they hold the other kind of decision."""

    def replay(genomes: GenomeBatch, cells: CellState) -> None:
        wp.launch(
            _replay_commands,
            dim=(episode.n_worlds, episode.n_modules),
            inputs=[episode.command_log, episode.decision],
            outputs=[cells.command],
            device=episode.device,
        )

    episode._graphs.clear()
    episode._tick = replay  # shadows the method for this episode only
    try:
        yield
    finally:
        del episode._tick
        episode._graphs.clear()


def fgrn_tick(episode: Episode) -> None:
    """One FGRN tick of every cell of the batch the episode's last `run` loaded, nothing
    else (it advances those cells)."""
    if episode._batch is None:
        raise RuntimeError("fgrn_tick needs a batch: call run() first")
    tick(episode._batch, episode._cells, episode.inputs)


def bytes_per_cell_tick(genomes: GenomeBatch, n_inputs: int, cells_per_genome: float = 1.0) -> dict[str, int]:
    """Global-memory bytes of one cell-tick, two ways.

    - `compulsory`: what must move at least: the cell's own state read and written
      once per tick, and the genome tables read once per genome (shared by
      `cells_per_genome` cells);
    - `upper_bound`: every genome table read once per cell, every coding key read as
      if every protein were present, and the cytoplasm (key + winner's
      concentration) reread by every gene's promoter matching."""
    length, pixels = genomes.max_genes, genomes.side * genomes.side
    cell = 4 * 2 + n_inputs * 8  # ticks, inputs
    cell += length * 8 * 2 + length * 8 * 2 + length * 8 * 2  # conc r/w, source w/r, behaviour r/w
    cell += pixels * (4 + 8) * 2 + 8 + 4  # cytoplasm value + concentration w/r, output, command
    tables = length * (4 + 4 + 8 + 8 + 4) + 4  # type, env rank, AT, CT, |M|, count
    tables += length * pixels * (4 + 4)  # coding keys, promoters
    upper = cell + tables + length * pixels * (4 + 8)
    return {"compulsory": int(cell + tables / cells_per_genome), "upper_bound": int(upper)}
