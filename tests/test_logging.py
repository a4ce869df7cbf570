"""The log (fgrn_warp.logs): what a command does on the way, at the level -v/-q choose,
and all of it in each run folder's log.txt, appended by every evolve and resume."""

import pytest

from fgrn_warp import evaluators
from fgrn_warp.cli import main
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.logs import LOG_FILE

TINY = ["--runs", "1", "--pop", "3", "--generations", "3", "--seed", "2", "--quiet"]


@pytest.fixture(autouse=True)
def synthetic(monkeypatch):
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())


def evolve(tmp_path, capsys, *flags, experiments=("quadruped",), extra=()):
    assert main([*flags, "evolve", *experiments, "--out", str(tmp_path), *TINY, *extra]) == 0
    return capsys.readouterr().out


def test_each_run_folder_keeps_its_whole_log_and_the_terminal_its_level(tmp_path, capsys):
    out = evolve(tmp_path / "default", capsys)
    (folder,) = (tmp_path / "default").iterdir()
    assert "quadruped: 1 runs × 3 generations" in out and f"done: {folder / 'summary.md'}" in out
    assert "generation 0/2" not in out  # each generation's line: in log.txt, on the terminal with -v
    log = (folder / LOG_FILE).read_text()
    assert "INFO quadruped: 1 runs × 3 generations" in log and "INFO done: summary.md" in log  # paths relative
    assert str(tmp_path) not in log
    assert [
        line.split(" DEBUG ")[1].split(":")[0]
        for line in log.splitlines()
        if "generation" in line and " DEBUG " in line
    ] == [
        "quadruped generation 0/2",
        "quadruped generation 1/2",
        "quadruped generation 2/2",
    ]
    assert "quadruped generation 0/2: best" in evolve(tmp_path / "verbose", capsys, "-v")
    quiet = evolve(tmp_path / "quiet", capsys, "-q")
    assert "done:" not in quiet and "runs ×" not in quiet
    (folder,) = (tmp_path / "quiet").iterdir()
    assert "INFO done:" in (folder / LOG_FILE).read_text()  # -q quietens the terminal, not the record


def test_resume_appends_to_the_folders_log_and_side_by_side_each_keeps_its_own(tmp_path, capsys):
    evolve(tmp_path / "cut", capsys, extra=["--stop-after", "0"])
    (folder,) = (tmp_path / "cut").iterdir()
    first = (folder / LOG_FILE).read_text()
    assert "stopped after generation 0" in first and "generation 1/2" not in first
    assert main(["resume", str(folder), "--quiet"]) == 0
    log = (folder / LOG_FILE).read_text()
    assert log.startswith(first) and "quadruped generation 2/2" in log and "INFO done:" in log
    evolve(tmp_path / "two", capsys, experiments=("quadruped", "two_wheeler"))
    for folder in (tmp_path / "two").iterdir():
        name, other = (
            ("quadruped", "two_wheeler") if folder.name.startswith("quadruped") else ("two_wheeler", "quadruped")
        )
        log = (folder / LOG_FILE).read_text()
        assert f"{name} generation 2/2" in log and f"{other} generation" not in log
