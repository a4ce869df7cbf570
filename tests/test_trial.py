"""The trial (fgrn_warp/sim/trial.py) and the one validator of settings dataclasses
(fgrn_warp/fields.py); no physics."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import pytest

from fgrn_warp.errors import ConfigError, FgrnError, RunFolderError
from fgrn_warp.fields import check_fields
from fgrn_warp.sim.trial import Trial, TrialSteps, decisions_for, run_trial


class Colour(enum.StrEnum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class Settings:
    count: int = field(default=1, metadata={"ge": 1, "le": 6})
    rate: float = field(default=0.5, metadata={"gt": 0, "lt": 1})
    on: bool = False
    mode: str = field(default="a", metadata={"choices": ("a", "b")})
    colour: Colour = Colour.RED
    limit: float | None = None


def test_check_fields_converts_and_keeps_only_what_was_given():
    values = check_fields(Settings, {"count": 2, "rate": 1 / 4, "colour": "blue", "limit": 3}, "f.yaml")
    assert values == {"count": 2, "rate": 0.25, "colour": Colour.BLUE, "limit": 3.0}
    assert type(values["limit"]) is float and values["colour"] is Colour.BLUE
    assert check_fields(Settings, None, "f.yaml") == {}
    assert check_fields(Settings, {"limit": None}, "f.yaml")["limit"] is None


@pytest.mark.parametrize(
    "data, message",
    [
        ({"cont": 2}, r"f.yaml: unknown field\(s\) \['s.cont'\] in section 's'; allowed: colour, count, limit"),
        ({"count": 2.0}, "f.yaml: field 's.count' must be an integer, got 2.0"),
        ({"count": True}, "field 's.count' must be an integer, got True"),
        ({"count": 7}, "field 's.count' must be in \\[1, 6\\], got 7"),
        ({"rate": 1}, "field 's.rate' must be in \\(0, 1\\), got 1.0"),
        ({"rate": float("nan")}, "field 's.rate' must be a finite number"),
        ({"on": "yes"}, "field 's.on' must be true or false, got 'yes'"),
        ({"mode": "c"}, "field 's.mode' must be one of 'a', 'b', got 'c'"),
        ({"colour": "green"}, "field 's.colour' must be one of 'red', 'blue', got 'green'"),
        ({"limit": "x"}, "field 's.limit' must be a finite number"),
        ([1], "f.yaml: field 's' must be a mapping, got list"),
    ],
)
def test_check_fields_names_the_file_the_field_and_what_it_expects(data, message):
    with pytest.raises(ConfigError, match=message) as err:
        check_fields(Settings, data, "f.yaml", section="s")
    assert isinstance(err.value, FgrnError)


def test_check_fields_raises_the_callers_error():
    with pytest.raises(RunFolderError, match=r"^f: unknown field\(s\) \['x'\]; allowed"):
        check_fields(Settings, {"x": 1}, "f", error=RunFolderError)


def _even(n: int) -> str | None:
    return None if n % 2 == 0 else "must be even"


def _number(text):
    if text != "one":
        raise ValueError(f"must be 'one', got {text!r}")
    return 1


@dataclass(frozen=True, kw_only=True)
class Item:
    """A file's item: required fields, lists, a mapping, a check and a parse hook."""

    name: str
    at: tuple[int, int, int]
    tags: list[str] = field(default_factory=list)
    extra: dict | None = None
    anything: Any = None
    pair: tuple[float, ...] = ()
    even: int = field(default=0, metadata={"check": _even})
    count: int = field(default=1, metadata={"parse": _number})


def test_check_fields_reads_items_of_a_file():
    values = check_fields(Item, {"name": "a", "at": [1, 2, 3], "tags": ["x"], "pair": [1, 2.5], "count": "one"}, "f")
    assert values == {"name": "a", "at": (1, 2, 3), "tags": ["x"], "pair": (1.0, 2.5), "count": 1}
    assert check_fields(Item, {"name": "a", "at": [0, 0, 0], "extra": {"k": 1}, "anything": [None]}, "")["extra"] == {
        "k": 1
    }


@pytest.mark.parametrize(
    "data, message",
    [
        ({"at": [0, 0, 0]}, "^f: missing field 'name'$"),
        ({"name": "a", "at": [0, 0]}, r"^f: field 'at' must be a list of 3, got \[0, 0\]$"),
        ({"name": "a", "at": [0, 0, 0.5]}, r"^f: field 'at\[2\]' must be an integer, got 0.5$"),
        ({"name": "a", "at": "0,0,0"}, "field 'at' must be a list, got '0,0,0'"),
        ({"name": "a", "at": [0, 0, 0], "tags": [1]}, r"field 'tags\[0\]' must be a string, got 1"),
        ({"name": "a", "at": [0, 0, 0], "extra": [1]}, r"field 'extra' must be a mapping, got \[1\]"),
        ({"name": "a", "at": [0, 0, 0], "pair": [1, "x"]}, r"field 'pair\[1\]' must be a finite number, got 'x'"),
        ({"name": "a", "at": [0, 0, 0], "even": 3}, "^f: field 'even' must be even, got 3$"),
        ({"name": "a", "at": [0, 0, 0], "count": 2}, "^f: field 'count' must be 'one', got 2$"),
    ],
)
def test_check_fields_names_the_item_of_a_list_and_what_a_hook_says(data, message):
    with pytest.raises(ConfigError, match=message):
        check_fields(Item, data, "f")


def test_the_papers_trial_in_seconds_and_in_steps():
    trial = Trial.from_dict(None)
    assert trial == Trial() and trial.to_dict() == {
        "settle_s": 1.0,
        "control_period_s": 1.5,
        "decisions": 34,
        "duration_s": 50.0,
    }
    assert trial.last_period_s == pytest.approx(0.5) and decisions_for(50.0, 1.5) == 34
    steps = trial.steps(300)
    assert steps == TrialSteps(dt=0.005, settle=200, period=300, decisions=34, last=100)
    assert steps.total == 200 + 33 * 300 + 100
    assert Trial.lasting(3.0) == Trial(decisions=2, duration_s=3.0)
    assert Trial.from_dict({"control_period_s": 2, "decisions": 25}).control_period_s == 2.0


class _Worlds:
    """What run_trial sees of RobotWorlds, logging the calls."""

    def __init__(self):
        self.log = []

    def apply_commands(self):
        self.log.append("apply")

    def run_steps(self, n):
        self.log.append(n)


def test_run_trial_settles_then_decides_commands_and_steps_each_period():
    worlds, stages = _Worlds(), []
    steps = TrialSteps(dt=0.01, settle=5, period=10, decisions=3, last=4)

    def stage(name, fn):
        stages.append(name)
        fn()

    run_trial(
        worlds,
        steps,
        decide=lambda: worlds.log.append("decide"),
        finish=lambda: worlds.log.append("finish"),
        on_period=lambda d: worlds.log.append(f"d{d}"),
        stage=stage,
    )
    assert stages == ["settle", "period", "period", "last"]
    period = ["decide", "apply"]
    assert worlds.log == [5, "d0", *period, 10, "d1", *period, 10, "d2", *period, 4, "finish"]
    worlds.log.clear()
    run_trial(worlds, steps, run_steps=lambda n: worlds.log.append(-n))  # a recorder's own stepping
    assert worlds.log == [-5, "apply", -10, "apply", -10, "apply", -4]
