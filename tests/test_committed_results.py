"""The result folders committed under docs/results, which the docs cite: each one still
reads and checks with today's code (a format change that orphaned them fails here;
one committed part-way still resumes), each state is gzip'd, none holds an absolute path, the
Experiment 2 records' Table 3 is what their own numbers give, and the committed report
is what `report` makes of the committed folders today, from this clone or a copy
elsewhere."""

import json
import re
import shutil
from pathlib import Path

import pytest
from evolving import record_text

from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import load_evolution
from fgrn_warp.experiments.failure import FailureSettings
from fgrn_warp.experiments.record import read_state, table3_numbers
from fgrn_warp.report.run_report import write_report

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
RUN_FOLDERS = sorted(p.parent.relative_to(ROOT) for p in RESULTS.rglob("checkpoint.json*"))
EXPERIMENT2 = sorted(p.parent.relative_to(ROOT) for p in RESULTS.rglob("experiment2.json"))
REPORT = RESULTS / "report-20261217"


def _reported(*patterns: str) -> list[str]:
    """The folders under docs/results that a report was made of (patterns relative to it), in the order given."""
    return [str(p.relative_to(ROOT)) for pattern in patterns for p in sorted(RESULTS.glob(pattern))]


# What made REPORT (the command in docs/results/experiment1-20261215/README.md).
REPORTED = _reported("experiment1-20261215/*-s1", "experiment2-20261217/experiment2-*")


# Every committed report: (its folder, the result folders a copy elsewhere needs, what made it); the
# commands are in docs/results/{crawler-newton,sensing}-20261221/README.md.
REPORTS = {
    "report-20261217": (REPORT, ("experiment1-20261215", "experiment2-20261217"), REPORTED),
    "crawler-newton-20261221": (
        RESULTS / "crawler-newton-20261221" / "report",
        ("crawler-newton-20261221",),
        _reported("crawler-newton-20261221/crawler_both_arms_down-*", "crawler-newton-20261221/experiment2-*"),
    ),
    "sensing-20261221": (
        RESULTS / "sensing-20261221" / "report",
        ("sensing-20261221", "cpu-20261220"),  # the blind quadruped is the one of cpu-20261220
        _reported(
            *(f"sensing-20261221/{name}-*" for name in ("snake7", "snake7_tilt", "snake7_tilt_z")),
            "cpu-20261220/quadruped-*",
            *(f"sensing-20261221/{name}-*" for name in ("quadruped_tilt", "crawler", "crawler_neighbours")),
        ),
    ),
}
ABSOLUTE = re.compile(r'(^|["\s=(])/(work|home|tmp|root|Users|mnt|scratch)/')


def test_the_committed_folders_are_found():
    assert len(RUN_FOLDERS) >= 18 and len(EXPERIMENT2) >= 3 and len(REPORTED) == 5
    assert len(REPORTS["sensing-20261221"][2]) == 7  # the four experiments and their three blind twins


def test_the_committed_checkpoints_are_gzipd():
    """Each committed state is checkpoint.json.gz (~25× smaller than plain), which
    `python tools/compress_results.py docs/results` makes of a plain one."""
    assert [f for f in RUN_FOLDERS if rf.RunFolder(ROOT / f).checkpoint_path.name != rf.CHECKPOINT] == []


@pytest.mark.parametrize("folder", RUN_FOLDERS, ids=str)
def test_a_committed_run_folder_reads_and_checks(folder, tmp_path):
    # On a copy: the checks write the derived files again, never into the clone.
    shutil.copytree(ROOT / folder, tmp_path / folder)
    path = tmp_path / folder
    done = load_evolution(path)
    # A long run may be committed part-way (to be resumed); a finished one has its summary.
    assert done.complete == (path / "summary.md").is_file(), folder
    assert done.state.sessions, folder
    before = {p: p.read_bytes() for p in path.rglob("*") if p.name in ("generations.csv", "best.json")}
    done.state.write_derived(path)  # the derived files are the state's
    assert {p: p.read_bytes() for p in path.rglob("*") if p.name in ("generations.csv", "best.json")} == before
    # `report` of the folder, copied away from the clone, reads nothing of the clone's.
    report = write_report([path], tmp_path / "report").read_text()
    assert done.state.config.name in report and (tmp_path / "report" / "fig7.png").is_file()


def test_no_committed_record_holds_an_absolute_path():
    found = [
        p.relative_to(ROOT)
        for p in RESULTS.rglob("*")
        if p.is_file()
        and p.suffix in (".json", ".yaml", ".md", ".csv", ".txt", ".gz")
        and ABSOLUTE.search(record_text(p))
    ]
    assert not found


@pytest.mark.parametrize("folder", EXPERIMENT2, ids=str)
def test_a_committed_experiment2_record_gives_its_table3(folder):
    state = read_state(ROOT / folder)
    if not state["complete"]:  # committed part-way, to be continued: every child begun resumes
        begun = [ROOT / folder / c["folder"] for c in state["children"] if (ROOT / folder / c["folder"]).is_dir()]
        assert begun and state["results"] is None and state["table3"] is None, folder
        evolutions = [load_evolution(path) for path in begun]  # each reads and checks: it resumes
        assert not evolutions[-1].complete, folder  # the one the experiment goes on with
    else:
        assert state["table3"] == table3_numbers(state)
    recorded = state["settings"]
    if folder.name.startswith("experiment2-"):  # found by the digest of its settings: the same command finds it
        settings = FailureSettings(**{**recorded, "sources": tuple(recorded["sources"])})
        assert folder.name == f"experiment2-{settings.digest()}"
    # Each continuation's numbers are its child folder's best files.
    for c in (state["results"] or {}).get("continued", []):
        best = json.loads((ROOT / folder / c["folder"] / f"run-{c['run']:02d}" / "best.json").read_text())
        assert best["velocity"] == c["recorded"] and best["failed_modules"] == [c["arm"]]


@pytest.mark.parametrize("report", REPORTS)
@pytest.mark.parametrize("where", ["this clone", "a copy elsewhere"])
def test_the_committed_report_is_what_report_makes_of_the_committed_folders(tmp_path, monkeypatch, where, report):
    committed, copied, reported = REPORTS[report]
    assert len(reported) >= 2
    root = ROOT
    if where == "a copy elsewhere":  # the records' paths are relative: nothing reads this clone's
        root = tmp_path / "clone"
        for name in copied:
            shutil.copytree(RESULTS / name, root / "docs" / "results" / name)
    monkeypatch.chdir(root)  # the report names the folders as given, relative to the root
    made = write_report(reported, tmp_path / "report").read_text()
    assert made == (committed / "report.md").read_text(), (
        "regenerate it: python -m fgrn_warp report " + " ".join(reported) + f" --out {committed.relative_to(ROOT)}"
    )
