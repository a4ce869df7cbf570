"""The report on tiny run folders: Table 2 in the paper's layout, Fig. 7."""

import json

import numpy as np
import pytest
from evolving import run_to_end

from fgrn_warp.config import load_experiment
from fgrn_warp.errors import RunFolderError
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.run_folder import read_generations
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.report.figures import figure_fig7
from fgrn_warp.report.records import group_by_experiment, load_run_folder
from fgrn_warp.report.run_report import write_report
from fgrn_warp.report.tables import table2

TINY = {"runs": 2, "ga.population": 6, "ga.children": 4, "ga.generations": 3}


def tiny_run(out, robot, stop_after=None, **values):
    config = load_experiment(robot, values={**TINY, **values})
    return run_to_end(start_evolution(config, out, SyntheticEvaluator()), stop_after=stop_after).folder


def test_report_table2_and_fig7(tmp_path):
    folders = [
        tiny_run(tmp_path / "runs", "two_wheeler"),
        tiny_run(tmp_path / "runs", "quadruped"),
        tiny_run(tmp_path / "runs", "quadruped", seed=2),
    ]
    path = write_report(folders, tmp_path / "report")
    text = path.read_text()
    assert (tmp_path / "report" / "fig7.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (
        "| robot | learning, mean (paper) | FGRN, mean (paper) | FGRN, std (paper) | FGRN, mean (ours) "
        "| FGRN, std (ours) | re-evaluated, mean (ours) | re-evaluated, std (ours) | runs | generations "
        "| FGRN rules (ours) |"
    )
    assert header in text
    rows = [line for line in text.splitlines() if line.startswith("| quadruped") or line.startswith("| two-wheeler")]
    # The paper's row order; the two quadruped folders pool their runs.
    assert rows[0].startswith("| quadruped | 0.0208 | 0.0260 | 0.0011 |") and rows[0].endswith(
        "| 4 | 3 | gate off, θ 0 |"
    )
    assert rows[1].startswith("| two-wheeler | 0.0383 | 0.0586 | 0.0007 |") and rows[1].endswith(
        "| 2 | 3 | gate off, θ 0 |"
    )
    records = [load_run_folder(f) for f in folders]
    columns = [c.strip() for c in header.strip("|").split("|")]
    for row, robot_folders in ((rows[0], folders[1:]), (rows[1], folders[:1])):
        cells = dict(zip(columns, (c.strip() for c in row.strip("|").split("|"))))
        best = [
            json.loads((f / f"run-{r:02d}" / "best.json").read_text())["velocity"]
            for f in robot_folders
            for r in (0, 1)
        ]
        assert cells["FGRN, mean (ours)"] == f"{np.mean(best):.4f}"
        assert cells["FGRN, std (ours)"] == f"{np.std(best, ddof=1):.4f}"
        assert cells["re-evaluated, mean (ours)"] == cells["re-evaluated, std (ours)"] == "–"  # none made here
    assert table2(records).columns[0] == "robot"

    # Fig. 7: per experiment the mean over its runs of each generation's best and average.
    fig = figure_fig7(records)
    try:
        panels = {ax.get_title().split(" (")[0]: ax for ax in fig.axes}
        for label, robot_folders in (("quadruped", folders[1:]), ("two_wheeler", folders[:1])):
            lines = {line.get_label(): line for line in panels[label].lines}
            for column, name in (("best", "best"), ("mean", "population average")):
                table = [row for f in robot_folders for row in read_generations(f)]
                expected = [np.mean([row[column] for row in table if row["generation"] == g]) for g in range(3)]
                assert np.allclose(lines[name].get_ydata(), expected, rtol=0, atol=1e-15)
            assert list(lines["best"].get_xdata()) == [0, 1, 2]  # 0-based, as generations.csv counts
        for ax in fig.axes:  # integer generation ticks, even over three generations
            ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
            assert ticks and all(float(t).is_integer() for t in ticks), ticks
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_an_incomplete_folder_is_reported_as_such(tmp_path):
    folder = tiny_run(tmp_path, "crawler", stop_after=0)
    assert not (folder / "summary.md").exists()
    text = write_report([folder], tmp_path / "report").read_text()
    assert "| crawler | 0.0210 | 0.0248 | 0.0038 |" in text and "1 of 3 (incomplete)" in text


def test_experiments_outside_table2_and_clashing_names(tmp_path):
    failed = tiny_run(tmp_path, "crawler", failed_modules=["fl1"])
    other = tiny_run(tmp_path, "crawler", **{"ga.mutation_rate": 0.1})
    plain = tiny_run(tmp_path, "crawler")
    groups = group_by_experiment([load_run_folder(f) for f in (failed, other, plain)])
    assert len(groups) == 3 and all(label.startswith("crawler") for label in groups)
    text = write_report([failed, other, plain], tmp_path / "report").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| crawler [")]
    assert len(rows) == 3  # one name, three settings: each labelled by its first folder
    assert [row.count("| 0.0210 | 0.0248 | 0.0038 |") for row in rows] == [
        0,
        1,
        1,
    ]  # no paper numbers with a failed module
    assert rows[0].startswith(f"| crawler [{failed.name}] | – | – | – |")


def test_report_errors_name_the_folder(tmp_path):
    with pytest.raises(RunFolderError, match="no such run folder"):
        write_report([tmp_path / "nothing"])
    folder = tiny_run(tmp_path, "quadruped")
    (folder / "run-01" / "best.json").unlink()
    with pytest.raises(RunFolderError, match="run-01/best.json"):
        write_report([folder], tmp_path / "report")
    with pytest.raises(RunFolderError, match="config.yaml is missing"):
        write_report([tmp_path], tmp_path / "report")
    skipped = []
    with pytest.raises(RunFolderError, match="no readable run folder among 2"):
        write_report([tmp_path, folder], tmp_path / "report", skip_unreadable=skipped.append)
    assert len(skipped) == 2
    good = tiny_run(tmp_path, "crawler")
    write_report([folder, good], tmp_path / "report", skip_unreadable=skipped.append)
    assert "crawler" in (tmp_path / "report" / "report.md").read_text() and len(skipped) == 3


def test_folders_of_other_fgrn_rules_are_reported_apart(tmp_path):
    # The same experiment under the first rules is another row, its rules shown.
    new = tiny_run(tmp_path, "two_wheeler")
    first = tiny_run(tmp_path, "two_wheeler", **{"fgrn.behavioural_ct_check": True, "fgrn.command_threshold": 1 / 3})
    rows = [
        line
        for line in write_report([new, first], tmp_path / "report").read_text().splitlines()
        if line.startswith("| two_wheeler [")
    ]
    assert len(rows) == 2
    assert rows[0].endswith("| gate off, θ 0 |") and rows[1].endswith("| gate on, θ 0.333 |")
    assert "FGRN rules: behavioural C̄ ≥ CT gate on, command threshold 0.333333" in (first / "summary.md").read_text()


def test_table3_says_so_when_no_run_is_mainly_an_arm_user():
    from fgrn_warp.experiments.record import Classification, RunAblation
    from fgrn_warp.report.tables import no_arm_users

    def run(k, intact, arm_frozen):
        c = Classification("mainly shoulders", 0.04, 0.001, "fl1")
        frozen = {"Spline": intact, "fa1": 0.001, "fa2": 0.002, "fl1": arm_frozen, "fl2": intact}
        return RunAblation("f", k, intact, intact, frozen, {}, c).to_dict()

    state = {"ablation": [run(0, 0.05, 0.049), run(1, 0.04, 0.03)], "selected": []}
    assert no_arm_users(state) == (
        "No run is mainly an arm user (2 mainly shoulders), so the columns of the selected runs and of the "
        "continuation stay empty. For all runs, the more important arm frozen: 0.0395 m/s (intact 0.0450 m/s)."
    )
