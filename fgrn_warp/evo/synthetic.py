"""A fitness landscape without physics: a stand-in evaluator for tests and for dry
runs of the GA and the run-folder machinery.

The velocity is a smooth function of the genome (high affinities and coding windows
near a target score well), so selection and crossover can climb it; a genome without
a behavioural gene is invalid, as a robot that never moves would be useless.
"""

from __future__ import annotations

import numpy as np

from fgrn_warp.evaluation import EvaluationResult
from fgrn_warp.fgrn.genome import BEHAVIOURAL, Genome

TARGET_CODING = np.array([0.3, 0.5, 0.8])
TOP_VELOCITY = 0.06  # m/s, about the two-wheeler's rolling limit


def landscape_velocity(genome: Genome) -> float:
    affinity = np.mean(1.0 / (1.0 + np.exp(-genome.affinity / 4000.0)))
    coding = np.mean(np.exp(-np.sum((genome.coding - TARGET_CODING) ** 2, axis=1)))
    return float(TOP_VELOCITY * (0.5 * affinity + 0.5 * coding))


class SyntheticEvaluator:
    """Deterministic, per genome; counts its batches. `fail_after` batches, it raises
    (an interrupted run, for resume tests)."""

    device_name = "synthetic (no simulator)"

    def __init__(self, fail_after: int | None = None):
        self.fail_after = fail_after
        self.batches = 0
        self.batch_sizes: list[int] = []

    def evaluate(self, genomes: list[Genome], failed=None, options=None) -> EvaluationResult:
        """`failed` modules and `options` (the FGRN rules) do not change this landscape."""
        if self.fail_after is not None and self.batches >= self.fail_after:
            raise RuntimeError(f"synthetic evaluator: interrupted after {self.batches} batches")
        self.batches += 1
        self.batch_sizes.append(len(genomes))
        valid = np.array([g.count(BEHAVIOURAL) > 0 for g in genomes], dtype=bool)
        velocity = np.array([landscape_velocity(g) if ok else 0.0 for g, ok in zip(genomes, valid)])
        reasons = [None if ok else "no behavioural gene" for ok in valid]
        return EvaluationResult(velocity, valid, reasons)
