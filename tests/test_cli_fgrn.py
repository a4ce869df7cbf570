"""`python -m fgrn_warp trace` and `raster` as a user runs them."""

import json
import subprocess
import sys

import pytest

from conftest import data_json

RUN = [sys.executable, "-m", "fgrn_warp"]


@pytest.fixture
def trace_vector(tmp_path):
    t = data_json("fgrn/traces.json")[0]
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(t["genome"]))
    return path, t


@pytest.mark.parametrize("engine", [["--device", "cpu"], ["--reference"]])
def test_trace_json_matches_vector(trace_vector, engine):
    path, t = trace_vector
    inputs = ",".join(str(v) for v in t["inputs"])
    out = subprocess.run(RUN + ["trace", str(path), "--inputs", inputs, "--ticks", "33", "--json"] + engine,
                         capture_output=True, text=True, check=True)
    ticks = json.loads(out.stdout)["ticks"]
    assert len(ticks) == 33 and set(ticks[0]) == {"output", "command", "regulatory"}
    assert [k["command"] for k in ticks] == [e["command"] for e in t["expect"]]
    assert ticks[-1]["output"] == pytest.approx(t["expect"][-1]["output"], abs=1e-9)


def test_trace_table_and_errors(trace_vector, tmp_path):
    path, _ = trace_vector
    out = subprocess.run(RUN + ["trace", str(path), "--inputs", "1,0,1", "--ticks", "2", "--reference"],
                         capture_output=True, text=True, check=True)
    assert "tick" in out.stdout and "regulatory" in out.stdout
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "fgrn-genome/1", "genes": [{"type": "x"}]}))
    out = subprocess.run(RUN + ["trace", str(bad), "--inputs", "1"], capture_output=True, text=True)
    assert out.returncode == 2 and "gene 0" in out.stderr and "Traceback" not in out.stderr
    out = subprocess.run(RUN + ["trace", str(path), "--inputs", "1,2"], capture_output=True, text=True)
    assert out.returncode == 2 and "--inputs" in out.stderr
    out = subprocess.run(RUN + ["trace", str(path), "--inputs", "1", "--ticks", "0"], capture_output=True, text=True)
    assert out.returncode == 2 and "positive integer" in out.stderr


def test_raster_prints_and_saves(tmp_path):
    from fgrn_warp.fgrn.reference import rasterise

    out = subprocess.run(RUN + ["raster", "-0.738639485", "0.263344218", "0.950590533"],
                         capture_output=True, text=True, check=True)
    rows = [list(map(int, r.split())) for r in out.stdout.strip().splitlines()]
    assert sum(rows, []) == rasterise((-0.738639485, 0.263344218, 0.950590533)).tolist()
    png = tmp_path / "p.png"
    subprocess.run(RUN + ["raster", "0.1", "0.2", "-0.5", "--png", str(png)], check=True, capture_output=True)
    import matplotlib.image

    assert matplotlib.image.imread(png).shape[:2] == (15, 15)
    out = subprocess.run(RUN + ["raster", "0", "0", "1", "--png", str(tmp_path / "no" / "p.png")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "cannot write" in out.stderr
