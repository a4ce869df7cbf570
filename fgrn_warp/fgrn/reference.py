"""NumPy reference of the FGRN model (docs/model.md §1–§5), one cell at a time.

Short and obviously right: it is the oracle the Warp kernels are tested against and
the baseline the kernel benchmark compares with. Speed is not a goal here.
"""

from __future__ import annotations

import numpy as np

from fgrn_warp.fgrn.genome import BEHAVIOURAL, ENVIRONMENTAL, RECEPTOR, REGULATORY, Genome
from fgrn_warp.fgrn.options import FgrnOptions

SIDE = 15  # S: raster side
ITERATIONS = 127  # N: Mandelbrot iteration limit
PRESENT = 2e-5  # δ: a protein is present above this concentration
MAX_CONC = 200.0


def rasterise(window, side: int = SIDE, iterations: int = ITERATIONS) -> np.ndarray:
    """The protein's `side × side` pixels, row-major (row = imaginary axis), as int32.

    docs/model.md §1 vectorised over the pixels: the same float64 operations in the same
    order as the scalar loop, so every pixel is bit-identical to it."""
    x, y, z = (float(v) for v in window)
    j, i = np.divmod(np.arange(side * side), side)
    cx = x - z / 2 + i * z / (side - 1)
    cy = y - z / 2 + j * z / (side - 1)
    zx, zy = cx.copy(), cy.copy()  # starts at z1 = c
    n = np.zeros(side * side, np.int32)
    for _ in range(iterations):
        running = zx * zx + zy * zy < 4
        if not running.any():
            break
        zx, zy = np.where(running, zx * zx - zy * zy + cx, zx), np.where(running, 2 * zx * zy + cy, zy)
        n += running
    return (iterations - n).astype(np.int32)


def merge(values: list[np.ndarray], concs: list[np.ndarray]):
    """The paler pixel wins; ties go to the earlier protein; black (0) never wins.

    Returns (values, concentrations) of the merged protein; all-black pixels get 0, 0."""
    out_v = np.zeros(SIDE * SIDE, np.int32)
    out_c = np.zeros(SIDE * SIDE, np.float64)
    for v, c in zip(values, concs):
        wins = v > out_v  # strictly paler: an equal later protein loses, black never wins
        out_v = np.where(wins, v, out_v)
        out_c = np.where(wins, c, out_c)
    return out_v, out_c


class ReferenceCell:
    """One FGRN cell of a genome, stepped one developmental cycle at a time."""

    def __init__(
        self,
        genome: Genome,
        side: int = SIDE,
        iterations: int = ITERATIONS,
        rasters=None,
        options: FgrnOptions | None = None,
    ):
        """`rasters`, when given, is (promoter, coding) pixels per gene, already checked;
        `options` are the rules that are options (default: the project's)."""
        self.genome = genome
        self.options = FgrnOptions() if options is None else options
        if rasters is None:
            rasters = [
                [rasterise(w, side, iterations) for w in genome.promoter],
                [rasterise(w, side, iterations) for w in genome.coding],
            ]
        self.promoter, self.coding = (
            [np.asarray(r, np.int32) for r in rasters[0]],
            [np.asarray(r, np.int32) for r in rasters[1]],
        )
        n = len(genome)
        self.conc = np.zeros(n)  # c_g of regulatory genes (others unused)
        self.behaviour = np.zeros(n)  # o_b of behavioural genes
        self.ticks = 0

    def tick(self, inputs) -> tuple[float, int]:
        """Run one cycle with the given input vector; return (output, command)."""
        g = self.genome
        types = g.types
        if self.ticks > 0:
            self.conc = np.maximum(0.8 * self.conc - 0.2, 0.0)
        self.ticks += 1

        env = [i for i in range(len(g)) if types[i] == ENVIRONMENTAL]
        env_conc = [MAX_CONC * float(inputs[k]) if k < len(inputs) else MAX_CONC for k in range(len(env))]
        present_env = [(i, c) for i, c in zip(env, env_conc) if c > PRESENT]
        e_v, e_c = merge(
            [self.coding[i] for i, _ in present_env],
            [np.full(SIDE * SIDE, c) for _, c in present_env],
        )
        receptors = [i for i in range(len(g)) if types[i] == RECEPTOR]
        mask, _ = merge([self.coding[i] for i in receptors], [np.zeros(SIDE * SIDE)] * len(receptors))
        # With no receptor gene the mask is all black, so nothing of E enters.
        e_v = np.where(mask > 0, e_v, 0)
        e_c = np.where(mask > 0, e_c, 0.0)

        regulatory = [i for i in range(len(g)) if types[i] == REGULATORY and self.conc[i] > PRESENT]
        cyto_v, cyto_c = merge(
            [self.coding[i] for i in regulatory] + [e_v],
            [np.full(SIDE * SIDE, self.conc[i]) for i in regulatory] + [e_c],
        )

        new_conc = self.conc.copy()
        for i in range(len(g)):
            if types[i] not in (REGULATORY, BEHAVIOURAL):
                continue
            promoter = self.promoter[i]
            m = promoter > 0
            distance = int(np.abs(cyto_v[m] - promoter[m]).sum())
            mean_conc = float(cyto_c[m].mean()) if m.any() else 0.0
            at, ct = g.affinity[i], g.conc_threshold[i]
            binds = distance < abs(at) if at < 0 else distance > at
            # A regulatory gene always needs C̄ ≥ CT; a behavioural one only with the gate on.
            gated = types[i] == REGULATORY or self.options.behavioural_ct_check
            if not binds or (gated and mean_conc < ct):
                continue
            if types[i] == REGULATORY:
                gain = mean_conc * np.tanh((mean_conc - ct) / 30.0) / 2.0
                new_conc[i] = min(max(self.conc[i] + gain, 0.0), MAX_CONC)
            else:
                self.behaviour[i] = (1.0 if at > 0 else -1.0) * (mean_conc - ct)
        self.conc = new_conc

        output = float(np.clip(self.behaviour[types == BEHAVIOURAL].sum(), -MAX_CONC, MAX_CONC))
        return output, command_of(output, self.options.command_threshold)

    def regulatory(self) -> list[float]:
        """Regulatory concentrations in genome order."""
        return [float(c) for c, t in zip(self.conc, self.genome.types) if t == REGULATORY]


def command_of(output: float, threshold: float) -> int:
    """+1 rotate right, -1 rotate left, 0 stop: `u = output / 200` against ±θ (docs/model.md §5.9)."""
    u = output / MAX_CONC
    return 1 if u > threshold else (-1 if u < -threshold else 0)


def neighbour_signal(output: float) -> float:
    """What a cell's output `o` is to the module mated to it (docs/model.md §6): (1 + o/200)/2 in [0, 1]."""
    return (1.0 + output / MAX_CONC) / 2.0


def neighbour_inputs(outputs, neighbour, silent=None) -> np.ndarray:
    """One robot's neighbour inputs (docs/model.md §6), (M, K): connector k of module m
    hears the last output of the module `neighbour[m, k]` mated there, as
    `neighbour_signal`; 0 where nothing is mated (-1) or that module is `silent` (failed)."""
    neighbour = np.asarray(neighbour)
    silent = np.zeros(len(outputs), bool) if silent is None else np.asarray(silent, bool)
    out = np.zeros(neighbour.shape, np.float64)
    for m, k in np.ndindex(*neighbour.shape):
        other = neighbour[m, k]
        if other >= 0 and not silent[other]:
            out[m, k] = neighbour_signal(float(outputs[other]))
    return out


def robot_ticks(genome: Genome, inputs, neighbour, ticks: int, options: FgrnOptions | None = None, silent=None):
    """The cells of one robot that talk (docs/model.md §6), one `ReferenceCell` per module:
    each tick every cell's inputs are its row of `inputs` (M, n) followed by its
    neighbour inputs from the outputs of the tick before (0 at birth). Returns the
    (outputs, commands) of every tick, each (M,)."""
    inputs = np.asarray(inputs, np.float64)
    cells = [ReferenceCell(genome, options=options) for _ in range(inputs.shape[0])]
    outputs = np.zeros(len(cells))
    history = []
    for _ in range(ticks):
        heard = neighbour_inputs(outputs, neighbour, silent)
        ticked = [cell.tick(np.concatenate([inputs[m], heard[m]])) for m, cell in enumerate(cells)]
        outputs = np.array([o for o, _ in ticked])
        history.append((outputs, np.array([c for _, c in ticked], np.int32)))
    return history
