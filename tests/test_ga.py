"""The GA of docs/experiments.md on a synthetic fitness landscape: reproducible from its
seed, independent of the batch it shares, and climbing."""

import numpy as np
import pytest
from evolving import run_to_end

from fgrn_warp.config import GAParams, load_experiment
from fgrn_warp.errors import ConfigError
from fgrn_warp.evo.evolution import run_seed_sequence, start_evolution
from fgrn_warp.evo.ga import Individual, make_children, next_population, parent_pool_size, rank, select_parent
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import random_genome

SMALL = {"runs": 2, "ga.population": 10, "ga.children": 8, "ga.generations": 8}


def small_config(**values):
    return load_experiment("quadruped", values={**SMALL, **values})


def deterministic(rows):
    """generations.csv rows without the wall-clock column."""
    return [{k: v for k, v in row.items() if k != "evaluations_per_s"} for row in rows]


def individuals(velocities, born=0, rng=None):
    rng = np.random.default_rng(0) if rng is None else rng
    return [Individual(random_genome(rng), float(v), True, None, born) for v in velocities]


def test_table1_run_is_804_evaluations():
    assert GAParams().evaluations == 804
    assert load_experiment("quadruped").ga.evaluations == 804


def test_evolution_is_reproducible_from_its_seed(tmp_path):
    a = run_to_end(start_evolution(small_config(), tmp_path / "a", SyntheticEvaluator()))
    b = run_to_end(start_evolution(small_config(), tmp_path / "b", SyntheticEvaluator()))
    assert deterministic(a.history) == deterministic(b.history)
    for ra, rb in zip(a.runs, b.runs):
        assert ra.best.genome == rb.best.genome and ra.best.velocity == rb.best.velocity
        assert [i.genome for i in ra.population] == [i.genome for i in rb.population]
    other = run_to_end(start_evolution(small_config(seed=2), tmp_path / "c", SyntheticEvaluator()))
    assert deterministic(other.history) != deterministic(a.history)


def test_evolution_improves_on_its_first_generation(tmp_path):
    evolution = run_to_end(start_evolution(small_config(), tmp_path, SyntheticEvaluator()))
    rows = evolution.history
    for run in range(2):
        first = next(r for r in rows if r["run"] == run and r["generation"] == 0)
        last = next(r for r in rows if r["run"] == run and r["generation"] == 7)
        assert last["best"] > first["best"]
        assert last["mean"] > first["mean"] + 0.5 * first["std"]


def test_all_children_of_all_runs_go_in_one_batch(tmp_path):
    evaluator = SyntheticEvaluator()
    evolution = run_to_end(start_evolution(small_config(), tmp_path, evaluator))
    assert evaluator.batch_sizes == [2 * 10] + [2 * 8] * 7
    assert all(r.evaluations == 10 + 7 * 8 for r in evolution.runs)


def test_a_run_does_not_depend_on_the_runs_beside_it(tmp_path):
    alone = run_to_end(start_evolution(small_config(runs=1), tmp_path / "1", SyntheticEvaluator()))
    among = run_to_end(start_evolution(small_config(runs=3), tmp_path / "3", SyntheticEvaluator()))
    assert deterministic(alone.history) == deterministic([r for r in among.history if r["run"] == 0])
    assert alone.runs[0].best.genome == among.runs[0].best.genome
    # Run i's stream is SeedSequence(seed).spawn(n)[i] for any n.
    spawned = np.random.SeedSequence(1).spawn(4)[2]
    assert np.random.default_rng(spawned).random() == np.random.default_rng(run_seed_sequence(1, 2)).random()


def test_parents_come_from_the_best_40_percent():
    ga = GAParams(parent_from_all_rate=0.0)
    assert parent_pool_size(GAParams(), 20) == 8
    population = individuals(np.linspace(1.0, 0.0, 20))
    rng = np.random.default_rng(3)
    chosen = {id(select_parent(population, rng, ga)) for _ in range(500)}
    assert chosen == {id(p) for p in population[:8]}
    everyone = GAParams(parent_from_all_rate=1.0)
    chosen = {id(select_parent(population, rng, everyone)) for _ in range(2000)}
    assert chosen == {id(p) for p in population}


def test_children_copy_parent1_without_crossover_or_mutation():
    ga = GAParams(crossover_rate=0.0, mutation_rate=0.0, children=16)
    population = individuals(np.linspace(1.0, 0.0, 20))
    children = make_children(population, np.random.default_rng(4), ga)
    assert len(children) == 16
    best8 = [p.genome for p in population[:8]]
    assert all(any(child == g for g in best8) for child in children)


def test_survivors_lifespan_and_ties():
    ga = GAParams(population=6, children=4, lifespan=3)
    parents = rank(individuals([0.5, 0.9, 0.9, 0.1, 0.7, 0.3]))
    assert [p.velocity for p in parents] == [0.9, 0.9, 0.7, 0.5, 0.3, 0.1]
    tie_first, tie_second = parents[0], parents[1]
    parents[2].age = 2  # the 0.7 parent reaches the lifespan now and dies
    children = individuals([0.9, 0.2, 0.8, 0.9], born=1, rng=np.random.default_rng(9))
    nxt = next_population(parents, children, ga)
    assert len(nxt) == 6
    # The best P − K = 2 survivors (ties in rank order), a year older, then the children,
    # ranked stably: at equal velocity, survivors before children and earlier children first.
    assert nxt[0].genome is tie_first.genome and nxt[1].genome is tie_second.genome
    assert nxt[0].age == nxt[1].age == 1
    assert nxt[2] is children[0] and nxt[3] is children[3]
    assert [p.velocity for p in nxt] == [0.9, 0.9, 0.9, 0.9, 0.8, 0.2]
    # Nothing given is changed: the old population keeps its ages.
    assert tie_first.age == 0 and parents[2].age == 2 and children[0].age == 0


def test_invalid_individuals_score_zero_and_are_counted(tmp_path):
    # A genome without a behavioural gene is invalid on the synthetic landscape;
    # crossover makes some when types are swapped between parents.
    config = small_config(**{"ga.crossover_rate": 1.0, "ga.mutation_rate": 0.2, "ga.generations": 6})
    evolution = run_to_end(start_evolution(config, tmp_path, SyntheticEvaluator()))
    invalid = sum(r["invalid"] for r in evolution.history)
    assert invalid > 0
    assert sum(r.invalid for r in evolution.runs) == invalid
    for row in evolution.history:
        assert row["invalid_reasons"] == (f"no behavioural gene: {row['invalid']}" if row["invalid"] else "")
    summary = (evolution.folder / "summary.md").read_text()
    assert f"{invalid} invalid (no behavioural gene: {invalid})" in summary
    for run in evolution.runs:
        for ind in run.population:
            if not ind.valid:
                assert ind.velocity == 0.0 and ind.reason == "no behavioural gene"


def test_one_generation_is_the_initial_population(tmp_path):
    evolution = run_to_end(start_evolution(small_config(**{"ga.generations": 1}), tmp_path, SyntheticEvaluator()))
    assert [r["generation"] for r in evolution.history] == [0, 0]
    assert evolution.complete and (evolution.folder / "summary.md").is_file()


@pytest.mark.parametrize("bad", [{"ga.children": 11}, {"ga.population": 1}])
def test_ga_sizes_are_checked(bad):

    with pytest.raises(ConfigError, match="ga\\."):
        small_config(**bad)
