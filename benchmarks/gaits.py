"""Named scripted gaits (no FGRN) and the runner that measures them, batched (docs/fidelity.md).

A gait gives each module a cycle of commands (+1 right, -1 left, 0 stop, docs/atron.md
§3), one per decision, repeated; `prefix` decisions come first, once. Every gait of a
robot runs in one batch of worlds, each world its own gait, so a column of the
fidelity table is one simulation:

    .venv/bin/python benchmarks/gaits.py crawler [--seconds 30] [--backend mujoco_cpu] [--set FIELD=VALUE ...]
        [--robot-file FILE] [--decide period|turn_end]

`--decide turn_end` is USSR's motor semantics (docs/fidelity.md): a module takes its
next command as soon as its turn has ended (its hinge within `TURN_DONE` of the goal
and nearly at rest) or when the control period has passed, whichever comes first; the
default `period` is the paper's fixed control period (docs/atron.md §4).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@dataclass(frozen=True)
class Gait:
    """Per module (by name) a cycle of commands; `prefix`: decisions before the cycles."""

    name: str
    cycles: dict[str, tuple[int, ...]]
    prefix: tuple[dict[str, int], ...] = field(default=())
    note: str = ""

    def command(self, module: str, decision: int) -> int:
        """The command of `module` at its `decision`-th decision."""
        if decision < len(self.prefix):
            return int(self.prefix[decision].get(module, 0))
        cycle = self.cycles.get(module, (0,))
        return int(cycle[(decision - len(self.prefix)) % len(cycle)])


def _constant(name: str, modules: list[str], commands: list[int], note: str = "") -> Gait:
    return Gait(name, {m: (c,) for m, c in zip(modules, commands)}, note=note)


_CRAWLER = ["Spline", "fa1", "fa2", "fl1", "fl2"]
_QUADRUPED = ["x1", "x2", "x3", "x4", "y1", "y2", "y3", "y4"]


def _crawler_gaits() -> list[Gait]:
    spin = [1, 1, -1, 1, -1]  # benchmarks/physics_check.py's scripted gait: every module turning
    gaits = [
        _constant("shoulder_spin", _CRAWLER, spin, "every module turning all trial (the bests' gait)"),
        _constant("shoulders_only", _CRAWLER, [0, 1, -1, 0, 0], "the shoulders turning, the rest holding"),
        _constant("arms_alone", _CRAWLER, [0, 0, 0, 1, -1], "the arms turning, the rest holding"),
        _constant("arms_alone_same", _CRAWLER, [0, 0, 0, 1, 1], "the arms turning the same way"),
        _constant("spine_and_arms", _CRAWLER, [1, 0, 0, 1, -1], "spine and arms turning, the shoulders holding"),
        Gait(
            "shoulders_swing",
            {"fa1": (1, -1), "fa2": (-1, 1)},
            note="the shoulders swinging 90 deg back and forth, the rest holding",
        ),
        Gait(
            "shoulders_swing_180",
            {"fa1": (1, 1, -1, -1), "fa2": (-1, -1, 1, 1)},
            note="the shoulders swinging 180 deg back and forth",
        ),
        Gait(
            "shoulders_swing_arms_spin",
            {"fa1": (1, -1), "fa2": (-1, 1), "fl1": (1,), "fl2": (-1,)},
            note="the shoulders swinging 90 deg, the arms turning",
        ),
        Gait(
            "shoulders_swing_arms_counter",
            {"fa1": (1, -1), "fa2": (-1, 1), "fl1": (1, -1), "fl2": (-1, 1)},
            note="shoulders and arms swinging 90 deg together",
        ),
    ]
    # Turn the shoulders once (each of the four pairs of senses), then spin the arms
    # (two pairs of senses, the arms horizontal or back down after 180 deg).
    for s1, s2 in ((1, -1), (1, 1), (-1, 1), (-1, -1)):
        for a1, a2 in ((1, -1), (1, 1)):
            gaits.append(
                Gait(
                    f"shoulders_once_{_sense(s1)}{_sense(s2)}_arms_{_sense(a1)}{_sense(a2)}",
                    {"fl1": (a1,), "fl2": (a2,)},
                    prefix=({"fa1": s1, "fa2": s2},),
                    note="the shoulders turn 90 deg once, then only the arms turn",
                )
            )
    return gaits


def _sense(c: int) -> str:
    return "r" if c > 0 else "l"


GAITS: dict[str, list[Gait]] = {
    "two_wheeler": [_constant("straight", ["axle", "wheel1", "wheel2"], [0, -1, 1], "the wheels driving ahead")],
    "quadruped": [_constant("pattern", _QUADRUPED, [1, -1, 1, -1, 1, 1, 1, 1], "physics_check.py's constant pattern")],
    "crawler": _crawler_gaits(),
}
GAITS["crawler_both_arms_down"] = GAITS["crawler"]


def _phase_gaits() -> list[Gait]:
    """The crawler's shoulders turning the same senses as `shoulders_only`, but with fa1
    starting one or two decisions after fa2 (90 or 180 deg behind); the spine and the
    arms as named. Not in the fidelity table's rows (`--phase`, docs/fidelity.md)."""

    def late(on: dict[str, int], n: int) -> tuple[dict[str, int], ...]:
        """n decisions with every module of `on` turning but fa1."""
        return tuple({m: c for m, c in on.items() if m != "fa1"} for _ in range(n))

    shoulders, spine, arms = {"fa1": 1, "fa2": -1}, {"Spline": 1}, {"fl1": 1, "fl2": -1}
    gaits = []
    for name, on in (
        ("shoulders", shoulders),
        ("spine_shoulders", {**spine, **shoulders}),
        ("every_module", {**spine, **shoulders, **arms}),
    ):
        for n, when in ((0, "in_phase"), (1, "fa1_90_late"), (2, "fa1_180_late")):
            cycles = {m: (on.get(m, 0),) for m in _CRAWLER}
            gaits.append(Gait(f"{name}_{when}", cycles, prefix=late(on, n), note=f"{name}, fa1 {n} decisions late"))
    return gaits


PHASE_GAITS: dict[str, list[Gait]] = {"crawler": _phase_gaits(), "crawler_both_arms_down": _phase_gaits()}


TURN_DONE = math.radians(2.0)  # rad: a turn has ended within this of its goal…
AT_REST = 0.05  # rad/s: …with the hinge this slow
CHUNK_S = 0.075  # s between the turn_end checks


def run_gaits(
    robot: str,
    gaits: list[Gait],
    seconds: float = 30.0,
    backend: str = "mujoco_cpu",
    changes: dict | None = None,
    robot_file: str | None = None,
    decide: str = "period",
    device: str = "cpu",
) -> list[dict]:
    """Each gait of `robot` in its own world of one batch: settle, then `seconds` of
    driving; per gait the velocity (horizontal COM distance / seconds) and whether the
    robot stayed valid."""
    import warp as wp

    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig

    spec = load_robot(robot_file or robot)
    morph = analyse(spec)
    cfg = SimConfig().replace(**(changes or {}), backend=backend)
    rw = robot_worlds(morph, len(gaits), cfg, device=device)
    names = list(morph.module_names)
    rw.settle()
    start = rw.com().numpy().copy()
    period_steps = rw.steps.period
    total = round(seconds / rw.dt)
    w, m = len(gaits), len(names)
    decision = np.zeros((w, m), dtype=np.int64)
    since = np.zeros((w, m), dtype=np.int64)  # steps since each module's last command
    chunk = period_steps if decide == "period" else max(1, round(CHUNK_S / rw.dt))
    graphs = {}

    def steps(n: int) -> None:
        # MuJoCo-Warp: each length of run captured once as a graph and replayed, as the episode does.
        if not rw.captures:
            rw.run_steps(n)
            return
        if n not in graphs:
            with wp.ScopedCapture(device=rw.device) as capture:
                rw.run_steps(n)
            graphs[n] = capture.graph
        wp.capture_launch(graphs[n])

    t0 = time.perf_counter()
    done = 0
    first = True
    while done < total:
        if decide == "period":
            due = np.ones((w, m), dtype=bool) if done % period_steps == 0 else np.zeros((w, m), dtype=bool)
        else:
            hinge = rw.hinge_angles.numpy()
            goal = rw.servo.goal.numpy()
            speed = np.abs(_hinge_speed(rw))
            ended = (np.abs(goal - hinge) < TURN_DONE) & (speed < AT_REST)
            due = first | (since >= period_steps) | ended
        commands = np.zeros((w, m), dtype=np.int32)
        for i, gait in enumerate(gaits):
            for j, name in enumerate(names):
                if due[i, j]:
                    commands[i, j] = gait.command(name, int(decision[i, j]))
        decision += due
        since = np.where(due, 0, since)
        rw.set_commands(commands)
        rw.apply_commands()
        n = min(chunk, total - done)
        steps(n)
        since += n
        done += n
        first = False
    wp.synchronize_device(rw.device)
    wall = time.perf_counter() - t0
    end = rw.com().numpy()
    invalid = rw.invalid.numpy()
    out = []
    for i, gait in enumerate(gaits):
        v = float(np.linalg.norm((end[i] - start[i])[:2]) / (total * rw.dt))
        out.append(
            {
                "gait": gait.name,
                "velocity": None if invalid[i] else v,
                "invalid": int(invalid[i]),
                "decisions": decision[i].tolist(),
            }
        )
    for r in out:
        r["wall_s"] = wall
    return out


def _hinge_speed(rw) -> np.ndarray:
    """(W, M) hinge angular speed (rad/s) of the current state."""
    qd = rw.state_0.joint_qd.numpy().reshape(rw.n_worlds, -1)
    return qd[:, rw.layout.module_qd] * rw.layout.module_sign[None, :]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("robot", choices=sorted(GAITS))
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--backend", default="mujoco_cpu")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="SimConfig override")
    parser.add_argument("--robot-file", help="a robot file to run the gaits on instead of the robot's own")
    parser.add_argument("--decide", choices=("period", "turn_end"), default="period")
    parser.add_argument("--gaits", help="comma-separated gait names (default: all of the robot's)")
    parser.add_argument(
        "--phase", action="store_true", help="the crawler's shoulder-phase gaits instead (PHASE_GAITS, not the table's)"
    )
    args = parser.parse_args(argv)
    import warp as wp
    import yaml

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    changes = {k: yaml.safe_load(v) for k, _, v in (s.partition("=") for s in args.set)}
    if args.phase and args.robot not in PHASE_GAITS:
        parser.error(f"--phase: only for {', '.join(PHASE_GAITS)}")
    gaits = (PHASE_GAITS if args.phase else GAITS)[args.robot]
    if args.gaits:
        wanted = args.gaits.split(",")
        gaits = [g for g in gaits if g.name in wanted]
    for r in run_gaits(args.robot, gaits, args.seconds, args.backend, changes, args.robot_file, args.decide):
        v = "invalid" if r["velocity"] is None else f"{r['velocity']:.4f}"
        print(f"{r['gait']:<34} {v:>8} m/s   decisions {r['decisions']}")
    print(f"wall {r['wall_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
