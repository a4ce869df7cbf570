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


def _sets(options):
    return [
        "--set",
        f"fgrn.behavioural_ct_check={str(options['behavioural_ct_check']).lower()}",
        "--set",
        f"fgrn.command_threshold={options['command_threshold']!r}",
    ]


FIRST = {"behavioural_ct_check": True, "command_threshold": 1 / 3}


def _trace(path, t, options, engine):
    inputs = ",".join(str(v) for v in t["inputs"])
    out = subprocess.run(
        RUN + ["trace", str(path), "--inputs", inputs, "--ticks", "33", "--json"] + engine + _sets(options),
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize("engine", [["--device", "cpu"], ["--reference"]])
def test_trace_json_matches_vector(trace_vector, engine):
    path, t = trace_vector
    result = _trace(path, t, FIRST, engine)
    ticks = result["ticks"]
    assert result["fgrn"] == FIRST
    assert len(ticks) == 33 and set(ticks[0]) == {"output", "command", "regulatory"}
    assert [k["command"] for k in ticks] == [e["command"] for e in t["expect"]]
    assert ticks[-1]["output"] == pytest.approx(t["expect"][-1]["output"], abs=1e-9)


@pytest.mark.parametrize("case", [4, 13])
def test_trace_with_fgrn_options_matches_option_vectors(tmp_path, case):
    # θ = 0.1 with the gate off (case 4) and on (case 13), given on the command line.
    t = data_json("fgrn/traces_options.json")[case]
    assert t["options"]["command_threshold"] == 0.1
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(t["genome"]))
    for engine in (["--device", "cpu"], ["--reference"]):
        ticks = _trace(path, t, t["options"], engine)["ticks"]
        assert [k["command"] for k in ticks] == [e["command"] for e in t["expect"]]
        for k, e in zip(ticks, t["expect"]):
            assert k["output"] == pytest.approx(e["output"], abs=1e-9)
            assert k["regulatory"] == pytest.approx(e["regulatory"], abs=1e-9)


def test_trace_takes_the_rules_a_champion_was_evolved_under(tmp_path):
    # A champion (or best-of-run) file carries its rules; a bare genome takes the defaults;
    # a record without rules was made before they existed: the first rules.
    t = data_json("fgrn/traces_options.json")[4]
    inputs = ",".join(str(v) for v in t["inputs"])
    for record, expect in (({"fgrn": t["options"]}, t["options"]), ({}, FIRST)):
        path = tmp_path / "champion.json"
        path.write_text(json.dumps({"format": "fgrn-champion/1", **record, "genome": t["genome"]}))
        out = subprocess.run(
            RUN + ["trace", str(path), "--inputs", inputs, "--ticks", "3", "--json", "--reference"],
            capture_output=True,
            text=True,
            check=True,
        )
        assert json.loads(out.stdout)["fgrn"] == expect


def test_trace_rejects_bad_fgrn_settings(trace_vector):
    path, _ = trace_vector
    for item, message in (
        ("fgrn.command_threshold=1.5", "'fgrn.command_threshold' must be in [0, 1)"),
        ("fgrn.behavioural_ct_check=maybe", "'fgrn.behavioural_ct_check' must be true or false"),
        ("fgrn.theta=0.1", "unknown field(s) ['fgrn.theta'] in section 'fgrn'"),
        ("ga.population=3", "takes only FGRN rules"),
    ):
        out = subprocess.run(
            RUN + ["trace", str(path), "--inputs", "1", "--reference", "--set", item], capture_output=True, text=True
        )
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, out.stderr
    out = subprocess.run(
        RUN + ["trace", str(path), "--inputs", "1", "--reference", "--json", "--set", "fgrn.command_threshold=1e-3"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout)["fgrn"]["command_threshold"] == 0.001  # 1e-3 is a number


def test_trace_table_and_errors(trace_vector, tmp_path):
    path, _ = trace_vector
    out = subprocess.run(
        RUN + ["trace", str(path), "--inputs", "1,0,1", "--ticks", "2", "--reference"],
        capture_output=True,
        text=True,
        check=True,
    )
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

    out = subprocess.run(
        RUN + ["raster", "-0.738639485", "0.263344218", "0.950590533"], capture_output=True, text=True, check=True
    )
    rows = [list(map(int, r.split())) for r in out.stdout.strip().splitlines()]
    assert sum(rows, []) == rasterise((-0.738639485, 0.263344218, 0.950590533)).tolist()
    png = tmp_path / "p.png"
    subprocess.run(RUN + ["raster", "0.1", "0.2", "-0.5", "--png", str(png)], check=True, capture_output=True)
    import matplotlib.image

    assert matplotlib.image.imread(png).shape[:2] == (15, 15)
    out = subprocess.run(
        RUN + ["raster", "0", "0", "1", "--png", str(tmp_path / "no" / "p.png")], capture_output=True, text=True
    )
    assert out.returncode == 2 and "cannot write" in out.stderr
