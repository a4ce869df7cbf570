"""Hostile files, made by Hypothesis from valid ones (issue 46): a robot, an experiment
config, a genome and a run folder's checkpoint, truncated, with bytes flipped, a value
of another type, nested deep or made huge. Each time the contract holds: the command
either takes the file (and goes on to simulate, which the test stops) or gives exit
status 2 and one `error:` line, never a traceback; it writes nothing, and the file it
read is as it was. About a minute in all (`EXAMPLES` each)."""

from __future__ import annotations

import copy
import gzip
import json
import os
from pathlib import Path

import pytest
import yaml
from evolving import run_to_end
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from fgrn_warp import evaluators
from fgrn_warp.cli import main
from fgrn_warp.config import EXPERIMENTS_DIR, load_experiment
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.state import state_digest
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.robot.morphology import ROBOTS_DIR
from fgrn_warp.sim import episode

EXAMPLES = 120
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,  # writes nothing beside the tests
    derandomize=True,  # the same examples in CI every time
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
)
CHAMPION = Path("assets/champions/two_wheeler.json").resolve()
DEEP = "__deep__"  # where a mutation nests a value (written into the text after dumping)
HUGE = "__huge__"


class Simulates(BaseException):
    """The command took its input and went on to build an evaluator: the test stops it there."""


def simulates(*args, **kwargs):
    raise Simulates


# ---- mutations -------------------------------------------------------------------------------


def paths(value, here=()):
    """Every place in a parsed document: a tuple of keys and indices."""
    yield here
    if isinstance(value, dict):
        for key, item in value.items():
            yield from paths(item, (*here, key))
    elif isinstance(value, list):
        for k, item in enumerate(value):
            yield from paths(item, (*here, k))


def replaced(document, place, new):
    if not place:
        return new
    head, *rest = place
    copy = dict(document) if isinstance(document, dict) else list(document)
    copy[head] = replaced(document[head], tuple(rest), new)
    return copy


SWAPS = [None, 0, -1, 7, 2**70, 1e308, -0.5, True, "", "x", "ℵ" * 3, [], {}, [1, "a"], {"k": 1}]


@st.composite
def mutated(draw, text: str, kind: str) -> str:
    """`text` (YAML or JSON) changed one way: truncated, bytes flipped, a value swapped
    for one of another type, removed, nested deep or made huge."""
    how = draw(st.sampled_from(["truncate", "flip", "swap", "drop", "nest", "huge"]))
    if how == "truncate":
        return text[: draw(st.integers(0, len(text) - 1))]
    if how == "flip":
        data = bytearray(text.encode())
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        return data.decode("utf-8", "replace")
    document = yaml.safe_load(text) if kind == "yaml" else json.loads(text)
    places = list(paths(document))
    place = places[draw(st.integers(0, len(places) - 1))]
    if how == "drop" and place:
        parent = copy.deepcopy(document)
        node = parent
        for key in place[:-1]:
            node = node[key]
        del node[place[-1]]
        return dump(parent, kind)
    new = {"swap": draw(st.sampled_from(SWAPS)), "nest": DEEP, "huge": HUGE, "drop": None}[how]
    out = dump(replaced(document, place, new), kind)
    if how == "nest":
        depth = draw(st.sampled_from([40, 65, 1000, 20_000]))
        out = out.replace(quoted(DEEP, kind), "[" * depth + "]" * depth, 1)
    if how == "huge":
        count = draw(st.sampled_from([1000, 30_000] if kind == "yaml" else [1000, 100_000, 2_000_000]))
        out = out.replace(quoted(HUGE, kind), "[" + ", ".join(["0.5"] * count) + "]", 1)
    return out


def dump(document, kind: str) -> str:
    return yaml.safe_dump(document, sort_keys=False) if kind == "yaml" else json.dumps(document)


def quoted(marker: str, kind: str) -> str:
    return marker if kind == "yaml" else json.dumps(marker)


# ---- the contract ----------------------------------------------------------------------------


def holds(capsys, argv, source: Path, watched: Path) -> None:
    """`main(argv)` exits 0 or 2 with one `error:` line, or goes on to simulate; `watched`
    (the folder the command runs in, or the run folder) is as it was, `source` too."""
    before = {p: p.read_bytes() for p in watched.rglob("*") if p.is_file()}
    text = source.read_bytes()
    try:
        status = main([str(a) for a in argv])
    except Simulates:
        status = None
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    event(f"exit status {status}")  # --hypothesis-show-statistics: how many were refused
    assert "Traceback" not in err
    if status == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and len(lines[0]) < 1000, err[:2000]
    else:
        assert status in (0, None), err
    assert source.read_bytes() == text
    assert {p: p.read_bytes() for p in watched.rglob("*") if p.is_file()} == before


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """The command runs in an empty folder, and stops where it would build an evaluator."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(evaluators, "make_evaluator", simulates)
    monkeypatch.setattr(episode, "EpisodeEvaluator", simulates)
    return tmp_path


ROBOT = (ROBOTS_DIR / "two_wheeler.yaml").read_text()
CONFIG = (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text()
GENOME = json.dumps(json.loads(CHAMPION.read_text())["genome"], indent=1)


@FUZZ
@given(st.data())
def test_a_hostile_robot_file(scratch, capsys, data):
    path = scratch / "inputs" / "robot.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(data.draw(mutated(ROBOT, "yaml")))
    holds(capsys, ["robot", "show", path], path, scratch)


@FUZZ
@given(st.data())
def test_a_hostile_config_file(scratch, capsys, data):
    path = scratch / "inputs" / "config.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(data.draw(mutated(CONFIG, "yaml")))
    holds(capsys, ["evolve", path, "--out", scratch / "runs", "--pop", "4"], path, scratch)


@FUZZ
@given(st.data())
def test_a_hostile_genome_file(scratch, capsys, data):
    path = scratch / "inputs" / "genome.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(data.draw(mutated(GENOME, "json")))
    holds(capsys, ["evaluate", path, "--robot", "two_wheeler"], path, scratch)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    config = load_experiment("crawler", values={"runs": 2, "ga.population": 4, "ga.children": 2, "ga.generations": 4})
    folder = start_evolution(config, tmp_path_factory.mktemp("fuzz"), SyntheticEvaluator())
    return run_to_end(folder, stop_after=1).folder


def signed_state(text: str) -> str:
    """`text` with the digest of the state it holds, where it holds one."""
    try:
        state = json.loads(text)
        if isinstance(state, dict):
            return json.dumps({**state, "digest": state_digest(state)})
    except (ValueError, RecursionError):  # not JSON, too deep, or not finite: written as it is
        pass
    return text


@FUZZ
@given(st.data(), st.booleans())
def test_a_hostile_checkpoint(run_folder, scratch, capsys, data, signed):
    """`signed`: the digest made again over the change, as if fgrn_warp had written it."""
    path = run_folder / rf.CHECKPOINT
    packed = path.read_bytes()
    good = gzip.decompress(packed).decode()
    body = json.dumps({k: v for k, v in json.loads(good).items() if k != "digest"})
    try:
        changed = data.draw(mutated(body if signed else good, "json"))
        if signed:
            changed = signed_state(changed)
        path.write_bytes(gzip.compress(changed.encode()))
        holds(capsys, ["resume", run_folder, "--quiet"], path, run_folder)
    finally:
        path.write_bytes(packed)
    assert not list(run_folder.glob(".fgrn-warp*"))
    assert os.listdir(scratch) == []
