"""The 13 probes of issue 46, each a hostile input or fault that gave a traceback, a
huge line or a corrupted run: now one `error:` line naming the file (or folder, or
flag) and the limit, exit status 2, before any simulation, with nothing written and
nothing lost."""

from __future__ import annotations

import errno
import gzip
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from evolving import run_to_end

from fgrn_warp import evaluators, folders
from fgrn_warp.cli import main
from fgrn_warp.config import EXPERIMENTS_DIR, load_experiment
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.state import state_digest
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import MAX_GENES
from fgrn_warp.fields import SHOWN
from fgrn_warp.files import MAX_ALIAS_NODES, MAX_BYTES, MAX_DEPTH, MAX_YAML_CHARS
from fgrn_warp.folders import LOCK
from fgrn_warp.robot.morphology import ROBOTS_DIR

SMALL = {"runs": 2, "ga.population": 6, "ga.children": 4, "ga.generations": 4}
CHAMPION = "assets/champions/two_wheeler.json"


def one_error(capsys, argv, *needles, limit: int = 400) -> str:
    """`main(argv)` gives exit status 2 and one `error:` line (at most `limit` characters)
    naming every needle; no traceback (one would rise out of `main` here)."""
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert len(lines[0]) <= limit, f"{len(lines[0])} characters: {lines[0][:300]}"
    for needle in needles:
        assert needle in err, err
    return lines[0]


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def synthetic_run(out: Path, stop_after: int | None = 1) -> Path:
    config = load_experiment("crawler", values=SMALL)
    return run_to_end(start_evolution(config, out, SyntheticEvaluator()), stop_after=stop_after).folder


@pytest.fixture
def synthetic(monkeypatch):
    """Commands build the synthetic evaluator (no physics)."""
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None, device=None: SyntheticEvaluator())


@pytest.fixture
def no_simulation(monkeypatch):
    """A command that would build an evaluator fails the test: it was to be refused first."""

    def refuse(*args, **kwargs):
        raise AssertionError("the command went on to simulate")

    monkeypatch.setattr(evaluators, "make_evaluator", refuse)


def edit_state(folder: Path, change) -> None:
    """checkpoint.json.gz changed and its digest made again, as if fgrn_warp had written it."""
    path, data = rf.RunFolder(folder).checkpoint()
    change(data)
    data["digest"] = state_digest(data)
    rf.atomic_write_json(path, data, indent=None)


def unpacked(folder: Path) -> Path:
    """The folder's checkpoint as fgrn_warp 0.2.0 wrote it, plain (checkpoint.json), to edit as text."""
    path, data = rf.RunFolder(folder).checkpoint()
    rf.atomic_write_json(folder / rf.PLAIN_CHECKPOINT, data, indent=None)
    path.unlink()
    return folder / rf.PLAIN_CHECKPOINT


# ---- 1. deep nesting ------------------------------------------------------------------------


def test_1_a_robot_config_or_failed_modules_nested_1000_deep(tmp_path, capsys, no_simulation):
    deep = "[" * 1000 + "]" * 1000
    robot = tmp_path / "d.yaml"
    robot.write_text(f"name: d\nmodules: {deep}\n")
    one_error(capsys, ["robot", "show", str(robot)], str(robot), f"nested more than {MAX_DEPTH} deep")
    config = tmp_path / "c.yaml"
    config.write_text(f"name: c\nrobot: two_wheeler\nga: {deep}\n")
    one_error(capsys, ["evolve", str(config), "--out", str(tmp_path / "runs")], str(config), "nested more than")
    config.write_text(
        (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text().replace("failed_modules: []", f"failed_modules: {deep}")
    )
    one_error(capsys, ["evolve", str(config), "--out", str(tmp_path / "runs")], str(config), "nested more than")
    assert not (tmp_path / "runs").exists()


def test_1_a_genome_nested_100000_deep(tmp_path, capsys):
    genome = tmp_path / "g.json"
    genome.write_text("[" * 100_000 + "]" * 100_000)
    one_error(capsys, ["evaluate", str(genome), "--robot", "two_wheeler"], str(genome), f"nested more than {MAX_DEPTH}")


# ---- 2. huge values in error messages --------------------------------------------------------


def anchor_bomb(levels: int) -> str:
    """A list of `levels` lists, each of 9 aliases of the one before: 9**levels strings."""
    items = ["&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    items += [f"&a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def with_description(value: str) -> str:
    """The two-wheeler's robot file, its description `value` (YAML)."""
    text = (ROBOTS_DIR / "two_wheeler.yaml").read_text()
    return re.sub(r"^description: .*$", lambda _: f"description: {value}", text, count=1, flags=re.M)


@pytest.mark.parametrize("levels", [6, 10])
def test_2_an_anchor_bomb_in_a_description(tmp_path, capsys, levels):
    robot = tmp_path / "bomb.yaml"
    robot.write_text(with_description(anchor_bomb(levels)))
    began = time.monotonic()
    one_error(capsys, ["robot", "show", str(robot)], str(robot), f"more than {MAX_ALIAS_NODES} nodes")
    assert time.monotonic() - began < 10


def test_2_a_bad_value_is_shown_in_80_characters(tmp_path, capsys):
    """A bad value within the limits (a 5 500-node anchor expansion, a 2 000 000-element
    promoter) is named, and shown in at most `SHOWN` characters."""
    robot = tmp_path / "lists.yaml"
    robot.write_text(with_description("[&b [" + ", ".join(["x" * 50] * 10) + "], " + ", ".join(["*b"] * 500) + "]"))
    line = one_error(capsys, ["robot", "show", str(robot)], str(robot), "description")
    assert len(line) < len(str(robot)) + 200
    genome = json.loads(Path(CHAMPION).read_text())["genome"]
    genome["genes"][0]["promoter"] = [0.5] * 2_000_000
    path = tmp_path / "long.json"
    path.write_text(json.dumps(genome))
    line = one_error(capsys, ["evaluate", str(path), "--robot", "two_wheeler"], "gene 0: field 'promoter'")
    assert len(line.partition(", got ")[2]) <= SHOWN


def test_2_files_over_the_size_limits(tmp_path, capsys, no_simulation):
    robot = tmp_path / "big.yaml"
    robot.write_text((ROBOTS_DIR / "two_wheeler.yaml").read_text() + "# " + "x" * MAX_YAML_CHARS + "\n")
    one_error(capsys, ["robot", "show", str(robot)], str(robot), f"over the limit of {MAX_YAML_CHARS}")
    genome = tmp_path / "big.json"
    genome.write_text(" " * MAX_BYTES + Path(CHAMPION).read_text())
    one_error(capsys, ["evaluate", str(genome), "--robot", "two_wheeler"], str(genome), f"limit of {MAX_BYTES} bytes")
    one_error(capsys, ["robot", "show", "/dev/zero"], "/dev/zero: the robot file is over the limit")  # no size to stat


def test_2_a_gzipd_checkpoint_that_unpacks_past_the_limit(tmp_path, capsys, synthetic, monkeypatch):
    """A small .gz may unpack to gigabytes: the limit is on what it unpacks to, and
    reading stops one byte past it."""
    folder = synthetic_run(tmp_path)
    monkeypatch.setattr(rf, "MAX_RECORD_BYTES", 2**20)
    (folder / rf.CHECKPOINT).write_bytes(gzip.compress(b" " * (2**24)))  # 16 KB that unpack to 16 MB
    before = snapshot(folder)
    one_error(capsys, ["resume", str(folder)], str(folder / rf.CHECKPOINT), f"over the limit of {2**20} bytes")
    assert snapshot(folder) == before


# ---- 3. genome size -------------------------------------------------------------------------


def test_3_a_genome_over_the_gene_limit_is_refused_at_load(tmp_path, capsys):
    genome = json.loads(Path(CHAMPION).read_text())["genome"]
    genome["genes"] = [genome["genes"][0]] * (MAX_GENES + 1)
    path = tmp_path / "long.json"
    path.write_text(json.dumps(genome))
    one_error(capsys, ["evaluate", str(path), "--robot", "two_wheeler"], str(path), f"limit of {MAX_GENES} genes")


# ---- 4. a config section that is no mapping ---------------------------------------------------


@pytest.mark.parametrize("ga", ["5", "popul", "[1, 2]"])
def test_4_ga_not_a_mapping_with_pop(tmp_path, capsys, no_simulation, ga):
    config = tmp_path / "ga.yaml"
    text = (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text()
    head = text[: text.index("\nga:")]
    config.write_text(f"{head}\nga: {ga}\n")
    one_error(capsys, ["evolve", str(config), "--pop", "4", "--out", str(tmp_path / "runs")], str(config), "'ga'")
    assert not (tmp_path / "runs").exists()


# ---- 5. --out unusable; 6. a read-only run folder ---------------------------------------------


def test_5_out_is_a_file_or_under_one(tmp_path, capsys, no_simulation):
    file = tmp_path / "file"
    file.write_text("x")
    one_error(capsys, ["evolve", "two_wheeler", "--out", str(file)], f"--out {file}", "not a folder")
    one_error(capsys, ["evolve", "two_wheeler", "--out", str(file / "runs")], f"--out {file / 'runs'}", "is a file")
    assert file.read_text() == "x"


@pytest.fixture
def shared_tmp():
    """A folder another user may enter (tmp_path is root's alone)."""
    folder = Path(tempfile.mkdtemp(prefix="fgrn-warp-test-"))
    folder.chmod(0o755)
    yield folder
    for place in [folder, *folder.rglob("*")]:
        if place.is_dir():
            place.chmod(0o755)
    shutil.rmtree(folder)


def unprivileged(argv, cwd: Path) -> subprocess.CompletedProcess:
    """The command line in a subprocess of a user for whom a folder of mode 0o555 is
    read-only: this one, or as root (who writes anything) user nobody."""
    prefix = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"] if os.geteuid() == 0 else []
    if prefix and shutil.which("setpriv") is None:
        pytest.fail("as root these tests need setpriv (util-linux) to run a command as nobody")
    env = {**os.environ, "HOME": str(cwd)}
    command = [*prefix, sys.executable, "-m", "fgrn_warp", *map(str, argv)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300, env=env)


def assert_one_error(result: subprocess.CompletedProcess, *needles) -> None:
    lines = result.stderr.splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for needle in needles:
        assert needle in result.stderr, result.stderr


def test_5_out_read_only_or_under_a_read_only_parent(shared_tmp):
    locked = shared_tmp / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    assert_one_error(
        unprivileged(["evolve", "two_wheeler", "--out", locked], shared_tmp), f"--out {locked}", "writable"
    )
    below = locked / "runs"
    assert_one_error(unprivileged(["evolve", "two_wheeler", "--out", below], shared_tmp), f"--out {below}", "writable")
    assert not any(locked.iterdir())


def test_6_resume_of_a_read_only_run_folder_is_refused_before_simulating(shared_tmp):
    folder = synthetic_run(shared_tmp / "runs")
    for place in [folder, *folder.rglob("*")]:
        place.chmod(0o555 if place.is_dir() else 0o444)
    before = snapshot(folder)
    began = time.monotonic()
    assert_one_error(unprivileged(["resume", folder], shared_tmp), str(folder), "writable")
    assert time.monotonic() - began < 60  # refused at once, not after a generation
    assert snapshot(folder) == before


def test_6_a_run_folder_with_a_read_only_run_subfolder(shared_tmp):
    folder = synthetic_run(shared_tmp / "runs")
    for place in [folder, *folder.rglob("*")]:  # writable by anyone, but for run-01
        place.chmod(0o777 if place.is_dir() else 0o666)
    (folder / "run-01").chmod(0o555)
    before = snapshot(folder)
    assert_one_error(unprivileged(["resume", folder], shared_tmp), str(folder / "run-01"), "writable")
    assert snapshot(folder) == before


# ---- 7. disk full ----------------------------------------------------------------------------


def test_7_a_disk_that_fills_mid_run_leaves_no_temp_file_and_the_checkpoint_whole(
    tmp_path, capsys, monkeypatch, synthetic
):
    folder = synthetic_run(tmp_path)
    before = (folder / rf.CHECKPOINT).read_bytes()

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(folders, "_probe", lambda place, error, name: None)  # the disk fills after the check
    monkeypatch.setattr(os, "fsync", full)
    line = one_error(
        capsys, ["resume", str(folder), "--quiet"], "checkpoint.json", "free space", f"resume {folder}", limit=600
    )
    assert "No space left on device" in line
    assert (folder / rf.CHECKPOINT).read_bytes() == before
    assert not list(folder.rglob("*.tmp")) and not (folder / LOCK).exists()


def test_7_a_full_disk_before_the_run_is_found_by_the_probe(tmp_path, capsys, monkeypatch, synthetic):
    folder = synthetic_run(tmp_path)
    before = snapshot(folder)
    real_write = os.write

    def full(fd, data):
        if len(data) >= 4096:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", full)
    one_error(capsys, ["resume", str(folder), "--quiet"], str(folder), "free space on its disk")
    assert snapshot(folder) == before
    assert not list(folder.glob(".fgrn-warp-probe-*"))


def test_7_a_disk_too_full_for_the_lock_leaves_no_lock_file(tmp_path, capsys, monkeypatch, synthetic):
    folder = synthetic_run(tmp_path)
    before = snapshot(folder)

    def full(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "write", full)
    one_error(capsys, ["resume", str(folder), "--quiet"], f"{folder}: cannot write there", "free space on its disk")
    assert snapshot(folder) == before and not (folder / LOCK).exists()


# ---- 8.–10. checkpoints that are intact but not meaningful ----------------------------------


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_8_a_non_finite_number_in_the_checkpoint(tmp_path, capsys, synthetic, number):
    folder = synthetic_run(tmp_path)
    path = unpacked(folder)
    text = path.read_text()
    key = '"velocity": '
    start = text.index(key) + len(key)
    end = min(text.index(c, start) for c in ",}" if c in text[start:])
    path.write_text(text[:start] + number + text[end:])
    before = snapshot(folder)
    one_error(capsys, ["resume", str(folder)], str(path), "field 'velocity' must be a finite number")
    assert snapshot(folder) == before


def test_8_a_nan_where_no_field_check_looks(tmp_path, capsys, synthetic):
    folder = synthetic_run(tmp_path)
    path = folder / rf.CHECKPOINT
    data = rf.RunFolder(folder).checkpoint()[1]
    data["provenance"]["odd"] = float("nan")
    path.write_bytes(gzip.compress(json.dumps(data).encode()))
    before = snapshot(folder)
    one_error(capsys, ["resume", str(folder)], str(path), "holds a number that is not finite")
    assert snapshot(folder) == before


def test_9_an_empty_population(tmp_path, capsys, synthetic):
    folder = synthetic_run(tmp_path)
    edit_state(folder, lambda d: d["runs"][0].update(population=[]))
    before = snapshot(folder)
    one_error(capsys, ["resume", str(folder)], "checkpoint.json", "'runs[0].population'", "holds 0 individuals")
    assert snapshot(folder) == before


def test_10_a_generation_beyond_the_configured_generations(tmp_path, capsys, synthetic):
    folder = synthetic_run(tmp_path)
    edit_state(folder, lambda d: d.update(generation=9))
    before = snapshot(folder)
    one_error(capsys, ["resume", str(folder)], "checkpoint.json", "'generation' is 9, past the 4 generations")
    assert snapshot(folder) == before and not (folder / "summary.md").exists()


def test_10_a_generation_the_history_does_not_hold(tmp_path, capsys, synthetic):
    folder = synthetic_run(tmp_path)
    edit_state(folder, lambda d: d.update(generation=3))
    one_error(capsys, ["resume", str(folder)], "checkpoint.json", "field 'history' holds 4 rows")


@pytest.mark.parametrize(
    "change, needle",
    [
        (
            lambda d: d["runs"][1]["population"][0].update(age=99),
            "'runs[1].population[0].age' is 99, outside the lifespan",
        ),
        (lambda d: d["runs"][0]["population"][0].update(born=5), "'runs[0].population[0].born' is 5"),
        (lambda d: d["runs"].pop(), "field 'runs' must hold runs 0..1"),
        (lambda d: d["runs"][0].update(best=None), "'runs[0].best' is missing"),
        (lambda d: d["history"].reverse(), "one row per generation and run, in order"),
        (lambda d: d["runs"][0].update(invalid=10**6), "'runs[0].invalid' is 1000000"),
    ],
)
def test_10_other_invariants(tmp_path, capsys, synthetic, change, needle):
    folder = synthetic_run(tmp_path)
    edit_state(folder, change)
    one_error(capsys, ["resume", str(folder)], "checkpoint.json", needle)


# ---- 11. one writer per run folder -------------------------------------------------------------


HOLDER = """import sys
from fgrn_warp.folders import hold
with hold(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.read()
"""


def test_11_a_second_writer_is_refused_and_a_stale_lock_does_not_block(tmp_path, capsys, synthetic):
    folder = synthetic_run(tmp_path)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        before = snapshot(folder)
        for argv in (
            ["resume", str(folder)],
            ["resume", str(folder), "--generations", "6"],
            ["reevaluate", str(folder)],
        ):
            one_error(capsys, argv, str(folder.resolve()), f"pid {holder.pid}")
        one_error(capsys, ["robustness", str(folder)], f"pid {holder.pid}")
        assert snapshot(folder) == before
    finally:
        holder.kill()  # SIGKILL: its lock file stays, its lock goes with it
        holder.wait()
    assert (folder / LOCK).read_text() == f"{holder.pid}\n"
    assert main(["resume", str(folder), "--quiet"]) == 0
    assert (folder / "summary.md").is_file() and not (folder / LOCK).exists()


# ---- 12. argparse's own errors --------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["evolve", "two_wheeler", "--workers", "0"], "argument --workers: must be a positive integer"),
        (["evolve", "two_wheeler", "--trial-seconds", "-5"], "argument --trial-seconds"),
        (["evaluate", CHAMPION, "--seconds", "nan"], "argument --seconds"),
        (["evaluate", CHAMPION, "--seconds", "1e9"], "≤ 3600"),
        (["robustness", "x", "--at-s", "-5"], "argument --at-s"),
        (["evolve", "two_wheeler", "--stop-after", "-1"], "argument --stop-after"),
        (["evolve", "two_wheeler", "--generations", "0"], "argument --generations"),
        (["resume", "x", "--generations", "-2"], "argument --generations"),
        (["trace", CHAMPION, "--inputs", "1", "--ticks", "0"], "argument --ticks"),
        (["trace", CHAMPION, "--inputs", "1", "--ticks", "1e9"], "argument --ticks"),
        (["evolve", "two_wheeler", "--seed", "-1"], "argument --seed"),
        (["evolve"], "required: ROBOT_OR_CONFIG"),
        (["nonsense"], "invalid choice"),
        (["evolve", "two_wheeler", "--workers", "9" * 500], "argument --workers: must be at most 100000"),
    ],
)
def test_12_argparse_errors_are_one_line(tmp_path, capsys, no_simulation, argv, needle):
    out = ["--out", str(tmp_path / "runs")] if argv[:1] == ["evolve"] and len(argv) > 1 else []
    line = one_error(capsys, [*argv, *out], needle)
    assert "usage:" not in line and "--help" in line
    assert not (tmp_path / "runs").exists()


def test_12_help_still_shows_the_usage(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["evolve", "--help"])
    assert stop.value.code == 0 and capsys.readouterr().out.startswith("usage:")


# ---- 13. --workers past the useful count ----------------------------------------------------


def test_13_workers_capped_at_the_largest_batch_and_recorded(tmp_path, capsys):
    from fgrn_warp.evaluation import default_workers
    from fgrn_warp.evaluators import close_evaluators, make_evaluator
    from fgrn_warp.workers import PoolEvaluator

    config = load_experiment("two_wheeler", values={"runs": 1, "ga.population": 2, "ga.children": 1})
    useful = min(2, default_workers("cpu"))  # one per genome of generation 0, one per core
    if useful < 2:
        pytest.fail("this test needs a machine of two cores or more")
    evaluator = make_evaluator(config, 10_000)
    assert isinstance(evaluator, PoolEvaluator) and evaluator.workers == 2
    assert "note: --workers 10000: 2 worker processes run" in capsys.readouterr().err
    folder = start_evolution(config, tmp_path, evaluator).folder
    session = json.loads((folder / "manifest.json").read_text())["sessions"][0]
    assert session["device"].endswith(", 2 worker processes")
    assert session["note"].startswith("--workers 10000: 2 worker processes run")
    close_evaluators([evaluator])
    evaluator = make_evaluator(config, 2)
    assert evaluator.workers == 2 and evaluator.note is None
    close_evaluators([evaluator])
