"""The scripts of examples/ run as a user runs them (CI runs this file)."""

import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_first_hour_builds_evaluates_evolves_with_a_custom_fitness_and_reads_the_result(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "first_hour.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("my_two_wheeler: velocities of 4 random genomes: [")
    assert [line.split(":")[0] for line in lines[2:4]] == ["generation 0", "generation 1"]
    assert lines[4].startswith("best forward_x ")
    (folder,) = tmp_path.glob("two_wheeler-*")
    config = yaml.safe_load((folder / "config.yaml").read_text())
    assert config["fitness"] == "forward_x" and config["ga"]["generations"] == 2
    assert (folder / "summary.md").is_file() and (folder / "run-00" / "best.json").is_file()
    assert str(folder) in lines[4]
