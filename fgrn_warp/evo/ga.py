"""The steady-state GA with lifespan limits (docs/experiments.md), for one run.

Functions over a ranked population that change none of their arguments (a new
population is a new list of new individuals); every random draw comes from the run's own
`numpy.random.Generator`, so a run depends only on its seed and on the velocities it
is given. Ties are broken by position (stable sorts): among equal velocities a
surviving parent ranks before a child, and an earlier child before a later one.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from fgrn_warp.config import GAParams
from fgrn_warp.fgrn.genome import Genome, crossover, mutate, random_genome


@dataclass
class Individual:
    genome: Genome
    velocity: float  # m/s; 0 when invalid
    valid: bool
    reason: str | None  # why it is invalid, else None
    born: int  # the generation that made it (0 = initial population)
    age: int = 0  # generations survived as a parent


def initial_genomes(rng: np.random.Generator, ga: GAParams, n_environmental: int) -> list[Genome]:
    """The P genomes of generation 0 (docs/model.md §7)."""
    return [random_genome(rng, n_environmental) for _ in range(ga.population)]


def rank(individuals: list[Individual]) -> list[Individual]:
    """Best first; a stable sort, so ties keep their order."""
    order = np.argsort(-np.array([ind.velocity for ind in individuals], dtype=np.float64), kind="stable")
    return [individuals[i] for i in order]


def parent_pool_size(ga: GAParams, population_size: int) -> int:
    """How many of the best individuals are eligible parents (8 of 20 for Table 1)."""
    return max(1, min(population_size, math.floor(ga.parent_fraction * population_size + 0.5)))


def select_parent(population: list[Individual], rng: np.random.Generator, ga: GAParams) -> Individual:
    """Uniform from the best 40 %, or with probability 1 % uniform from everyone."""
    if rng.random() < ga.parent_from_all_rate:
        return population[int(rng.integers(len(population)))]
    return population[int(rng.integers(parent_pool_size(ga, len(population))))]


def make_children(population: list[Individual], rng: np.random.Generator, ga: GAParams) -> list[Genome]:
    """The K children of a generation from a ranked population (docs/model.md §7):
    crossover with probability 40 % else a copy of parent 1, then mutation."""
    children = []
    for _ in range(ga.children):
        if rng.random() < ga.crossover_rate:
            parent1 = select_parent(population, rng, ga)
            parent2 = select_parent(population, rng, ga)
            child = crossover(parent1.genome, parent2.genome, rng)
        else:
            child = select_parent(population, rng, ga).genome.copy()
        children.append(mutate(child, rng, ga.mutation_rate))
    return children


def next_population(population: list[Individual], children: list[Individual], ga: GAParams) -> list[Individual]:
    """Every parent ages by one and dies at the lifespan; the best P − K survivors and
    the K children form the next ranked population. Survivors keep their velocity
    (docs/experiments.md: the simulation is deterministic; bit for bit on the CPU, while on a
    GPU MuJoCo-Warp is not, see docs/champions.md), so nothing is re-evaluated."""
    aged = [replace(parent, age=parent.age + 1) for parent in population]
    survivors = [p for p in aged if p.age < ga.lifespan][: ga.population - ga.children]
    return rank(survivors + children)


@dataclass(frozen=True)
class GenerationStats:
    """One row of generations.csv: a run's population after a generation."""

    generation: int
    run: int
    best: float  # best velocity in the population
    mean: float
    std: float
    best_ever: float  # best velocity evaluated so far in the run
    evaluated: int  # evaluations in this generation
    invalid: int  # of them, invalid
    invalid_reasons: str  # "reason: count; …" of those, in order of first appearance
    evaluations: int  # evaluations so far in the run
    evaluations_per_s: float  # of the whole batch (all runs), wall clock

    COLUMNS = (
        "generation",
        "run",
        "best",
        "mean",
        "std",
        "best_ever",
        "evaluated",
        "invalid",
        "invalid_reasons",
        "evaluations",
        "evaluations_per_s",
    )

    def to_row(self) -> dict:
        return {c: getattr(self, c) for c in self.COLUMNS}


def population_stats(population: list[Individual]) -> tuple[float, float, float]:
    """Best, mean and standard deviation (ddof 0) of the population's velocities."""
    v = np.array([ind.velocity for ind in population], dtype=np.float64)
    return float(v.max()), float(v.mean()), float(v.std())


def invalid_summary(individuals: list[Individual]) -> tuple[int, str]:
    """How many are invalid, and why: "launched: 2; non-finite velocity: 1"."""
    reasons = Counter(ind.reason or "unknown" for ind in individuals if not ind.valid)
    return sum(reasons.values()), "; ".join(f"{reason}: {n}" for reason, n in reasons.items())
