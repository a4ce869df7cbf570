"""The crawler's shoulder-phase gaits of benchmarks/gaits.py (docs/fidelity.md, "the
shoulders' phase"): the commands each module gets, decision by decision (no physics)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gaits():
    spec = importlib.util.spec_from_file_location("bench_gaits", ROOT / "benchmarks" / "gaits.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def commands(gait, decisions=4):
    return {m: [gait.command(m, d) for d in range(decisions)] for m in ("Spline", "fa1", "fa2", "fl1", "fl2")}


def test_fa1_starts_one_or_two_decisions_late_and_the_rest_at_once(gaits):
    by_name = {g.name: g for g in gaits.PHASE_GAITS["crawler_both_arms_down"]}
    assert len(by_name) == 9 and {g.name for g in gaits.PHASE_GAITS["crawler"]} == set(by_name)
    assert commands(by_name["shoulders_in_phase"]) == {
        "Spline": [0] * 4, "fa1": [1] * 4, "fa2": [-1] * 4, "fl1": [0] * 4, "fl2": [0] * 4
    }  # fmt: skip
    assert commands(by_name["spine_shoulders_fa1_90_late"]) == {
        "Spline": [1] * 4, "fa1": [0, 1, 1, 1], "fa2": [-1] * 4, "fl1": [0] * 4, "fl2": [0] * 4
    }  # fmt: skip
    assert commands(by_name["every_module_fa1_180_late"]) == {
        "Spline": [1] * 4, "fa1": [0, 0, 1, 1], "fa2": [-1] * 4, "fl1": [1] * 4, "fl2": [-1] * 4
    }  # fmt: skip


def test_the_fidelity_tables_rows_are_not_changed_by_them(gaits):
    names = [g.name for g in gaits.GAITS["crawler"]]
    assert not set(names) & {g.name for g in gaits.PHASE_GAITS["crawler"]}
    assert names[:3] == ["shoulder_spin", "shoulders_only", "arms_alone"]
