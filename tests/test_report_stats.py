"""Table 3 with power: the paired recovery test (`fgrn_warp.report.stats`), checked against
counts done by hand and by brute force, and the per-run recovery table."""

import itertools

import numpy as np
import pytest

from fgrn_warp.experiments.record import Classification, RunAblation, recovery_rows, table3_values
from fgrn_warp.report.records import FailureRecord
from fgrn_warp.report.stats import paired_test, signed_rank_p
from fgrn_warp.report.tables import spread, table3_recovery


def brute_force_p(d: np.ndarray) -> float:
    """Every sign assignment of the ranks, counted one by one."""
    magnitude = np.abs(d)
    ranks = np.array([np.mean(1 + np.flatnonzero(np.sort(magnitude) == m)) for m in magnitude])
    w = ranks[d > 0].sum()
    centre = ranks.sum() / 2
    sums = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product((0, 1), repeat=d.size)]
    return sum(abs(s - centre) >= abs(w - centre) - 1e-9 for s in sums) / len(sums)


def test_the_signed_rank_p_of_small_cases_done_by_hand():
    assert signed_rank_p(np.array([1.0, 2, 3, 4, 5])) == (15.0, 2 / 32)  # all up: only the two extremes
    assert signed_rank_p(np.array([1.0, -2, 3, 4, 5])) == (13.0, 6 / 32)
    assert signed_rank_p(np.array([1.0, 1, -1, 2])) == (8.0, 0.5)  # tied ranks 2, 2, 2 and 4
    assert signed_rank_p(np.array([])) == (0.0, 1.0)


@pytest.mark.parametrize("seed", range(6))
def test_the_signed_rank_p_is_the_brute_force_count(seed):
    rng = np.random.default_rng(seed)
    d = np.round(rng.normal(0.3, 1.0, size=rng.integers(1, 11)), 1)  # rounding makes ties
    d = d[d != 0]
    assert signed_rank_p(d)[1] == pytest.approx(brute_force_p(d), abs=1e-12)


def test_paired_test_counts_rises_falls_and_ties():
    earlier = [0.025, 0.025, 0.025, 0.030, 0.020]
    later = [0.040, 0.025 * (1 + 5e-4), 0.024, 0.045, 0.041]  # the second within 0.1 %: unchanged
    test = paired_test(earlier, later)
    assert (test.n, test.rose, test.fell, test.same, test.df) == (5, 3, 1, 1, 4)
    d = np.subtract(later, earlier)
    assert test.t == pytest.approx(d.mean() / (d.std(ddof=1) / np.sqrt(5)))
    assert test.p == pytest.approx(brute_force_p(d[[0, 2, 3, 4]]))
    assert "3 of 5 rose, 1 fell, 1 unchanged" in test.sentence()


def test_nothing_changed_is_no_evidence():
    test = paired_test([0.0254] * 21, [0.0254] * 21)
    assert (test.rose, test.fell, test.same, test.p) == (0, 0, 21, 1.0) and np.isnan(test.t)
    assert "undefined" in test.sentence()
    with pytest.raises(ValueError, match="one of each per pair"):
        paired_test([1.0, 2.0], [1.0])


def _state(continued: bool = True) -> dict:
    def run(k, intact, frozen_fl1, label="mainly arms"):
        c = Classification(label, 0.001, 0.01, "fl1")
        frozen = {"fl1": frozen_fl1, "fl2": intact}
        return RunAblation("runs/src", k, intact, intact, frozen, {}, c).to_dict()

    ablation = [run(0, 0.040, 0.025), run(1, 0.042, 0.020), run(2, 0.030, 0.029, "mainly shoulders")]
    results = {
        "continued": [
            {"source": "runs/src", "source_run": 1, "run": 0, "arm": "fl1", "broken": 0.030, "repaired": 0.041},
            {"source": "runs/src", "source_run": 0, "run": 1, "arm": "fl1", "broken": 0.025, "repaired": 0.040},
        ],
        "scratch": {"best": [0.03, 0.04, 0.05]},
    }
    selected = [{"folder": "runs/src", "run": 0, "arm": "fl1"}, {"folder": "runs/src", "run": 1, "arm": "fl1"}]
    return {"ablation": ablation, "selected": selected, "results": results if continued else None, "complete": True}


def test_each_continued_run_meets_the_run_it_continues():
    rows = recovery_rows(_state())
    assert [(r["run"], r["after failure"], r["after continuation"]) for r in rows] == [
        (1, 0.020, 0.030),
        (0, 0.025, 0.025),
    ]
    assert [r["ratio"] for r in rows] == [pytest.approx(1.5), pytest.approx(1.0)]
    assert recovery_rows(_state(continued=False)) == []
    values = table3_values(_state())
    assert values["after failure (selected)"] == [0.025, 0.020] and values["from scratch, broken (all runs)"] == [
        0.03,
        0.04,
        0.05,
    ]


def test_the_recovery_table_has_a_row_a_run_and_the_paired_test(tmp_path):
    record = FailureRecord(tmp_path / "experiment2-x", _state(), [], None, [])
    table = table3_recovery([], [record])
    assert [row[0] for row in table.rows] == ["paper (means)", "src run 1", "src run 0", "mean ± sd (2)"]
    assert table.rows[0][-1] == "1.69" and table.rows[1][-1] == "1.500" and table.rows[-1][-1] == "1.250 ± 0.354"
    assert "1 of 2 rose, 0 fell, 1 unchanged" in table.notes[0]
    unfinished = FailureRecord(tmp_path / "experiment2-y", {**_state(), "complete": False}, [], None, [])
    assert table3_recovery([], [unfinished]) is None


def test_a_column_shows_its_spread_where_several_runs_give_it():
    assert spread(0.03, [0.02, 0.04]) == "0.0300 ± 0.0141 (2)"
    assert spread(0.03, [0.03]) == "0.0300"
    assert spread(0.05, [0.02, 0.04]) == "0.0500"  # a number known so far, not these runs' mean
    assert spread(None, []) == "–"
