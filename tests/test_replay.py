"""`replay`: the animation, gait diagram, FGRN picture and USD of one evaluation, the
champion's media at the end of `evolve`, and clear errors that write nothing."""

import contextlib
import io
import json
import re
import shutil

import numpy as np
import pytest
import yaml
from handmade import rotate_where
from PIL import Image

from fgrn_warp import evaluators
from fgrn_warp.champions import champion_path
from fgrn_warp.cli import main
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import save_genome
from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions
from fgrn_warp.fgrn.reference import ReferenceCell
from fgrn_warp.replay import animation, scene3d
from fgrn_warp.replay.animation import FLAT_HEIGHT, FLAT_WIDTH
from fgrn_warp.replay.champion import CHAMPION_FILES, write_champion_media
from fgrn_warp.replay.fgrn_picture import trace_cell
from fgrn_warp.replay.gait import GAIT_SIZE
from fgrn_warp.replay.record import MAX_FRAMES, frame_every
from fgrn_warp.replay.scene3d import HEIGHT, WIDTH
from fgrn_warp.replay.viewers import USD_MISSING, usd_available

SECONDS = "3"  # two decisions: every test trial stays short


@pytest.fixture(scope="module")
def genome_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("genome") / "spin_fl2.json"
    save_genome(rotate_where(1, 1), path)  # crawler: only fl2 has input 1 = 1 and rotates right
    return path


@pytest.fixture(scope="module")
def replayed(tmp_path_factory, genome_file):
    """One replay of the crawler with fa1 failed, every headless output asked for."""
    out = tmp_path_factory.mktemp("media")
    files = {"gif": out / "crawler.gif", "gait": out / "gait.png", "fgrn": out / "fgrn.png"}
    argv = ["replay", str(genome_file), "--robot", "crawler", "--seconds", SECONDS, "--failed", "fa1"]
    for key, path in files.items():
        argv += [f"--{key}", str(path)]
    if usd_available():
        files["usd"] = out / "crawler.usd"
        argv += ["--usd", str(files["usd"])]
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        status = main(argv)
    return status, stdout.getvalue(), files


def test_replay_prints_the_gait_and_writes_every_output(replayed):
    status, out, files = replayed
    assert status == 0
    assert "fl2  RR" in out and "fa1  .." in out and "failed: fa1" in out
    files = dict(files, still=files["gif"].with_suffix(".png"))
    for path in files.values():
        assert path.is_file() and path.stat().st_size > 0, path
    assert not [p for p in files["gif"].parent.iterdir() if p.name.startswith(".")]  # no temporary left


def test_animation_has_the_frames_it_says_and_the_expected_size(replayed):
    _, out, files = replayed
    n = int(re.search(r"crawler\.gif \((\d+) frames", out).group(1))
    gif = Image.open(files["gif"])
    assert gif.size == ((WIDTH, HEIGHT) if "3-D" in out else (FLAT_WIDTH, FLAT_HEIGHT))
    assert Image.open(files["gif"].with_suffix(".png")).size == gif.size
    assert gif.n_frames == n
    # 1 s settling + 3 s trial at 10 frames per second, plus the start frame.
    assert n == 41
    assert files["gif"].stat().st_size < 2_000_000


def _gif_frames(path) -> list[np.ndarray]:
    gif = Image.open(path)
    out = []
    for k in range(gif.n_frames):
        gif.seek(k)
        out.append(np.asarray(gif.convert("RGB"), dtype=np.int16))
    return out


def test_3d_animation_shows_the_robot_moving(replayed):
    backend, why = scene3d.gl_backend()
    if backend is None:
        pytest.skip(f"no OpenGL for the 3-D replay here ({why})")
    _, out, files = replayed
    assert f"3-D, MuJoCo renderer on {backend}" in out
    frames = _gif_frames(files["gif"])
    still = np.asarray(Image.open(files["gif"].with_suffix(".png")).convert("RGB"), dtype=np.int16)
    assert still.shape == (HEIGHT, WIDTH, 3)
    assert still.std() > 10  # not blank: floor, sky and modules
    saturated = (still.max(axis=2) - still.min(axis=2)) > 60  # module colours (floor and sky are near grey)
    assert saturated.mean() > 0.003, saturated.mean()
    np.testing.assert_array_less(np.abs(frames[-1] - still).mean(), 3)  # the still is the last frame

    # fl2 turns 90 degrees a period: the picture changes from decision to decision.
    def changed(a, b):  # share of the pixels that changed clearly
        return float((np.abs(a - b).max(axis=2) > 40).mean())

    mid = len(frames) // 2
    resting = changed(frames[8], frames[9])  # settling, motors holding: (nearly) the same picture
    assert resting < 0.0005, resting
    assert changed(frames[-1], frames[mid]) > 0.001, changed(frames[-1], frames[mid])
    assert changed(frames[mid], frames[10]) > 0.001, changed(frames[mid], frames[10])


def test_no_gl_falls_back_to_the_flat_views_in_one_line(monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", "disable")
    stream, shown = animation.view_frames(None)  # the frames are drawn lazily: none here
    assert shown == "flat views" and stream.__name__ == "flat_frames"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "MUJOCO_GL=disable" in err and "libosmesa6" in err and "3-D" in err


def test_flat_option_and_default_names(tmp_path, genome_file, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["replay", str(genome_file), "--robot", "crawler", "--seconds", "1", "--gif", "--flat"]) == 0
    out = capsys.readouterr().out
    assert "spin_fl2.gif" in out and "flat views" in out and "spin_fl2.png (the last frame)" in out
    assert Image.open(tmp_path / "spin_fl2.gif").size == (FLAT_WIDTH, FLAT_HEIGHT)
    assert Image.open(tmp_path / "spin_fl2.png").size == (FLAT_WIDTH, FLAT_HEIGHT)


def test_pictures_have_the_expected_size(replayed):
    _, _, files = replayed
    assert Image.open(files["gait"]).size == GAIT_SIZE
    width, height = Image.open(files["fgrn"]).size
    assert width == 1200 and 400 < height < 2000


def test_usd_file_or_a_clear_message(replayed, genome_file, tmp_path, capsys):
    if not usd_available():
        target = tmp_path / "x.usd"
        status = main(["replay", str(genome_file), "--robot", "crawler", "--seconds", SECONDS, "--usd", str(target)])
        assert status == 2 and "usd-core" in capsys.readouterr().err and not target.exists()
        assert "pip install usd-core" in USD_MISSING
    pxr = pytest.importorskip("pxr")
    stage = pxr.Usd.Stage.Open(str(replayed[2]["usd"]))
    assert stage.GetEndTimeCode() > stage.GetStartTimeCode()
    assert any("fl2" in str(prim.GetPath()) or prim.GetTypeName() for prim in stage.Traverse())


def test_frames_stay_few_and_evenly_spaced_for_a_whole_trial():
    # The paper's trial: settle 200 steps, periods of 300, a last one of 100 (dt 5 ms).
    every = frame_every(51.0, 0.005, phases=(200, 300, 100))
    assert 100 % every == 0
    assert 1 + 10200 // every <= MAX_FRAMES
    assert frame_every(4.0, 0.005, phases=(200, 300, 300)) == 20  # 10 fps of real time


@pytest.mark.parametrize("options", [FIRST_RULES, FgrnOptions()], ids=str)
def test_reference_cell_trace_matches_the_genome_design(options):
    genome = rotate_where(1, -1)
    on = trace_cell(genome, [1, 1, 0, 0, 0, 0, 0, 0, 0], ticks=3, options=options)
    off = trace_cell(genome, [1, 0, 0, 0, 0, 0, 0, 0, 0], ticks=3, options=options)
    behavioural = len(genome) - 1
    assert on.command.tolist() == [-1, -1, -1] and on.active[:, behavioural].all()
    assert off.command.tolist() == [0, 0, 0]
    # Without the signal C̄ = 0 = CT: the gene binds and is active under either gate
    # (C̄ ≥ CT holds), and its output -(0 - 0) = 0 is a stop at any θ.
    assert off.active[:, behavioural].all()
    assert np.all(off.output == 0)
    cell = ReferenceCell(genome, options=options)
    assert [
        cell.tick([1, 1, 0, 0, 0, 0, 0, 0, 0])[1] for _ in range(3)
    ] == on.command.tolist()  # the probe changes nothing


def test_a_champion_replays_under_its_recorded_rules(tmp_path):
    from fgrn_warp.replay.record import replay_source

    path = champion_path("two_wheeler")
    record = json.loads(path.read_text())
    expected = FgrnOptions(**record["fgrn"]) if "fgrn" in record else FIRST_RULES
    source = replay_source(path)
    assert source.options == expected and source.recorded_velocity == record["cpu_velocity"]
    other = replay_source(path, options=lambda recorded: FgrnOptions(False, 0.2))
    assert other.options == FgrnOptions(False, 0.2) and other.recorded_velocity is None  # not the recorded trial
    bare = tmp_path / "g.json"
    bare.write_text(json.dumps(record["genome"]))
    assert replay_source(bare, robot="two_wheeler").options == FgrnOptions()  # a bare genome: the project's rules


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--failed", "arm9"], "arm9"),
        (["--gif", "{tmp}/missing/x.gif"], "does not exist"),
        (["--gait", "{tmp}/file.txt/x.png"], "does not exist"),
        (["--gif", "{tmp}/x.png"], "must end in .gif"),
        (["--fgrn", "{tmp}"], "must end in .png"),
        (["--gait", "{tmp}/same.png", "--fgrn", "{tmp}/same.png"], "same file"),
        (["--mp4", "{tmp}/x.mp4"], "ffmpeg"),
        (["--viewer", "gl"], "display"),
        (["--run", "1"], "not a run folder"),
    ],
)
def test_bad_input_is_a_clear_error_and_writes_nothing(tmp_path, genome_file, capsys, monkeypatch, extra, message):
    if "--mp4" in extra and shutil.which("ffmpeg"):
        pytest.skip("ffmpeg is installed here")
    if "--viewer" in extra:
        monkeypatch.delenv("DISPLAY", raising=False)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "file.txt").write_text("")
    extra = [e.format(tmp=tmp_path) for e in extra]
    before = sorted(tmp_path.rglob("*"))
    argv = ["replay", str(genome_file), "--robot", "crawler", "--seconds", SECONDS] + extra
    if "--gif" not in extra:
        argv += ["--gif", str(tmp_path / "a.gif")]  # a good output beside the bad input: it must not appear
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert sorted(tmp_path.rglob("*")) == before


def test_missing_genome_and_missing_robot_are_clear_errors(tmp_path, genome_file, capsys):
    assert main(["replay", str(tmp_path / "nope.json"), "--robot", "crawler"]) == 2
    assert "nope.json" in capsys.readouterr().err
    assert main(["replay", str(genome_file)]) == 2
    assert "--robot" in capsys.readouterr().err
    assert main(["replay", str(genome_file), "--robot", "no_such_robot", "--seconds", SECONDS]) == 2
    assert "no_such_robot" in capsys.readouterr().err


def test_unwritable_folder_is_a_clear_error(tmp_path, genome_file, capsys):
    import os

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        assert main(["replay", str(genome_file), "--robot", "crawler", "--gait", str(locked / "g.png")]) == 2
        assert "not writable" in capsys.readouterr().err
        assert not list(locked.iterdir())
    finally:
        locked.chmod(0o700)


def _run_folder(tmp_path, genome_file, velocities=(0.01, 0.02)):
    """A minimal finished run folder: config.yaml and run-NN/best.json."""
    from fgrn_warp.config import load_experiment, with_trial_seconds
    from fgrn_warp.evo.run_folder import write_config

    folder = tmp_path / "crawler-run"
    folder.mkdir()
    config = with_trial_seconds(
        load_experiment("crawler_fl2_up", values={"runs": len(velocities), "evaluation.workers": 1}), float(SECONDS)
    )
    write_config(folder, config)
    genome = json.loads(genome_file.read_text())
    for run, velocity in enumerate(velocities):
        (folder / f"run-{run:02d}").mkdir()
        (folder / f"run-{run:02d}" / "best.json").write_text(
            json.dumps({"robot": "crawler", "run": run, "seed": 1, "born": 0, "velocity": velocity, "genome": genome})
        )
    return folder


def test_champion_media_in_a_run_folder(tmp_path, genome_file, capsys):
    folder = _run_folder(tmp_path, genome_file)
    written = write_champion_media(folder)
    assert [p.name for p in written] == list(CHAMPION_FILES)
    out = capsys.readouterr().out
    assert "run 1" in out  # the run with the best recorded velocity
    assert Image.open(folder / "champion.gif").n_frames == 41
    assert Image.open(folder / "champion-gait.png").size == GAIT_SIZE


def test_champion_media_skip_other_evaluators_and_never_raise(tmp_path, genome_file, capsys):
    folder = _run_folder(tmp_path, genome_file)
    assert write_champion_media(folder, SyntheticEvaluator()) == []
    assert not any((folder / name).exists() for name in CHAMPION_FILES)
    config = (folder / "config.yaml").read_text()
    (folder / "config.yaml").write_text(config.replace("robot: crawler", "robot: no_such_robot"))
    assert write_champion_media(folder) == []
    assert "warning: champion media" in capsys.readouterr().err
    assert yaml.safe_load((folder / "config.yaml").read_text())["robot"] == "no_such_robot"  # left as it was


def test_evolve_with_a_synthetic_evaluator_writes_no_media(tmp_path, monkeypatch):
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    assert (
        main(
            ["evolve", "crawler", "--runs", "1", "--pop", "3", "--generations", "2", "--out", str(tmp_path), "--quiet"]
        )
        == 0
    )
    (folder,) = tmp_path.iterdir()
    assert (folder / "summary.md").is_file()
    assert not any((folder / name).exists() for name in CHAMPION_FILES)


def test_replay_of_a_run_folder_uses_its_settings(tmp_path, genome_file, capsys):
    folder = _run_folder(tmp_path, genome_file)
    assert main(["replay", str(folder), "--run", "0", "--gait", str(tmp_path / "g.png")]) == 0
    out = capsys.readouterr().out
    assert "crawler-run run 0" in out and "2 decisions" in out and "fl2  RR" in out
    assert Image.open(tmp_path / "g.png").size == GAIT_SIZE
    assert main(["replay", str(folder), "--run", "7"]) == 2
    assert "run 7" in capsys.readouterr().err
    assert main(["replay", str(folder), "--robot", "quadruped"]) == 2
    assert "crawler" in capsys.readouterr().err


def test_evolve_with_physics_leaves_the_champion_media(tmp_path, capsys):
    argv = [
        "evolve",
        "crawler_fl2_up",
        "--runs",
        "1",
        "--pop",
        "2",
        "--children",
        "1",
        "--generations",
        "1",
        "--trial-seconds",
        SECONDS,
        "--device",
        "cpu",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert main(argv) == 0
    (folder,) = tmp_path.iterdir()
    assert (folder / "summary.md").is_file() and (folder / "run-00" / "best.json").is_file()
    for name in CHAMPION_FILES:
        assert (folder / name).stat().st_size > 0, name
    assert "champion (" in capsys.readouterr().out

    # --no-media: the same run folder but the media, which replay makes later.
    bare = tmp_path / "bare"
    argv[argv.index("--out") + 1] = str(bare)
    assert main([*argv, "--no-media"]) == 0
    (folder,) = bare.iterdir()
    assert (folder / "summary.md").is_file() and not any((folder / name).exists() for name in CHAMPION_FILES)
    assert "champion (" not in capsys.readouterr().out
    assert main(["replay", str(folder), "--gait", str(folder / "gait.png")]) == 0
    assert (folder / "gait.png").stat().st_size > 0


def test_no_media_is_an_option_of_evolve_and_resume():
    from fgrn_warp.cli import build_parser
    from fgrn_warp.evo.cli import run_listeners
    from fgrn_warp.replay.champion import ChampionMedia

    parser = build_parser()
    assert not parser.parse_args(["evolve", "quadruped", "--no-media"]).media
    assert not parser.parse_args(["resume", "runs/x", "--no-media"]).media
    assert parser.parse_args(["resume", "runs/x"]).media
    assert any(isinstance(listener, ChampionMedia) for listener in run_listeners())
    assert not any(isinstance(listener, ChampionMedia) for listener in run_listeners(media=False))


def test_recorded_poses_are_each_frames_own(genome_file):
    """Every frame holds the bodies' pose of its own instant: the centre of mass computed
    from it is the one the episode recorded then, and fl2's rotation shows."""
    from fgrn_warp.fgrn.genome import load_genome
    from fgrn_warp.replay.record import ReplaySource, hemisphere_positions, quat_rotate, record
    from fgrn_warp.sim.trial import lasting_section

    replay = record(
        ReplaySource(load_genome(genome_file), "crawler", "spin", lasting_section(float(SECONDS)), tilt_input=True)
    )
    mass = replay.model.body_mass.numpy()[: replay.body_q.shape[1]]
    local = replay.model.body_com.numpy()[: replay.body_q.shape[1]]
    q = replay.body_q
    com = ((q[..., :3] + quat_rotate(q[..., 3:7], local[None])) * mass[None, :, None]).sum(axis=1) / mass.sum()
    np.testing.assert_allclose(com, replay.frame_com, atol=1e-5)
    fl2 = replay.module_names.index("fl2")
    pos = hemisphere_positions(replay, markers=True)
    moved = np.linalg.norm(pos[-1] - pos[replay.settle_frames - 1], axis=1)
    mine = replay.hemispheres.module == fl2
    assert moved[mine].max() > 0.02  # fl2 turned about 90 degrees a period
    assert abs(np.degrees(replay.frame_hinge[-1, fl2] - replay.frame_hinge[replay.settle_frames - 1, fl2])) > 90
