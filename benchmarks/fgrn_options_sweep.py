"""The FGRN options against Table 2: short evolutions of each robot under each rule set.

For every robot and every setting — the first rules (behavioural gate on, θ = 1/3) and
the gate off with each θ of --thetas — it evolves `--runs` runs × `--generations`
generations (one run folder per setting under OUT/<robot>/<setting>/, resumed if it is
there), all settings of a robot in one batch per generation (fgrn_warp.evo.cohort), each
genome under its own setting's rules. Then it re-evaluates every run's best genome once
to see how it drives, and writes OUT/sweep.json and OUT/sweep.md with, per setting:

- mean ± std over runs of the final best velocity, and the mean of generation 0's best;
- the first generation whose mean best (over runs) reaches --target m/s (0.03);
- the share of runs whose best drives straight: the centre of mass's path over the
  trial is at least 90 % as long as its displacement allows (displacement / path ≥ 0.9),
  and for the two-wheeler also the two wheel cells give opposite non-stop commands at
  ≥ 90 % of the decisions (the straight drive; docs/options.md).

    .venv/bin/python benchmarks/fgrn_options_sweep.py --robots two_wheeler --out docs/results/options
    python3 benchmarks/fgrn_options_sweep.py --device cuda:0 ...   (the GPU machine)

Interrupt it at any time (SIGINT): the last finished generation of every folder stays
checkpointed, and the same command continues. `--report-only` writes the tables from
the folders as they are; rows of robots not in --robots stay as OUT/sweep.json had them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fgrn_warp.config import load_experiment, robot_experiment, with_trial_seconds  # noqa: E402
from fgrn_warp.evo import run_folder as rf  # noqa: E402
from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions  # noqa: E402

PAPER = {"two_wheeler": (0.0586, 0.0007), "quadruped": (0.0260, 0.0011), "crawler": (0.0248, 0.0038)}
STRAIGHT = 0.9


def settings(thetas: list[float]) -> dict[str, FgrnOptions]:
    """Label -> rules: the first rules, then the gate off with each θ."""
    out = {"first-rules": FIRST_RULES}
    for theta in thetas:
        out[f"gate-off-theta-{theta:.4g}"] = FgrnOptions(False, theta)
    return out


def folder_for(parent: Path) -> Path | None:
    found = sorted(p for p in parent.glob("*/") if rf.RunFolder(p).begun) if parent.is_dir() else []
    return found[-1] if found else None


def evolutions(robot: str, rules: dict[str, FgrnOptions], args, evaluator):
    from fgrn_warp.evo.evolution import load_evolution, resume_evolution, start_evolution

    out = []
    for label, options in rules.items():
        parent = Path(args.out) / robot / label
        existing = folder_for(parent)
        if existing is not None and (existing / rf.SUMMARY).exists():
            out.append((label, load_evolution(existing)))  # finished: nothing to do
            continue
        if existing is not None:
            out.append((label, resume_evolution(existing, lambda config: evaluator, device=args.device, argv=sys.argv)))
            continue
        config = experiment_config(robot, options, args)
        parent.mkdir(parents=True, exist_ok=True)
        out.append((label, start_evolution(config, parent, evaluator, argv=sys.argv)))
    return out


def experiment_config(robot: str, options: FgrnOptions, args):
    sets = [
        f"fgrn.behavioural_ct_check={str(options.behavioural_ct_check).lower()}",
        f"fgrn.command_threshold={options.command_threshold!r}",
    ] + list(args.set)
    values = {"runs": args.runs, "seed": args.seed, "ga.generations": args.generations}
    if args.device:
        values["device"] = args.device
    config = load_experiment(robot_experiment(robot), sets, values)
    return config if args.trial_seconds is None else with_trial_seconds(config, args.trial_seconds)


def evolve(robot: str, rules: dict[str, FgrnOptions], args) -> None:
    from fgrn_warp.evaluators import make_evaluator
    from fgrn_warp.evo.cohort import run_cohort
    from fgrn_warp.evo.listeners import Checkpointer, Listener
    from fgrn_warp.report.run_report import RunReport

    # The episode the settings share: an existing folder's (they were started alike; the
    # cohort checks it), else a new config's.
    existing = [folder_for(Path(args.out) / robot / label) for label in rules]
    existing = [f for f in existing if f is not None]
    shared = rf.read_config(existing[0]) if existing else experiment_config(robot, FgrnOptions(), args)
    evaluator = make_evaluator(shared, args.workers, device=args.device)
    pairs = evolutions(robot, rules, args, evaluator)
    began = time.monotonic()
    print(
        f"{robot}: {len(pairs)} settings x {args.runs} runs x {args.generations} generations on "
        f"{evaluator.device_name}",
        flush=True,
    )

    class Progress(Listener):
        def generation(self, evolution, stats):
            best = np.mean([s.best_ever for s in stats])
            label = evolution.folder.parent.name
            print(
                f"  {robot} {label}: generation {evolution.generation}/{evolution.config.ga.generations}, mean best "
                f"{best:.4f} m/s, {time.monotonic() - began:.0f} s",
                flush=True,
            )

    try:
        run_cohort([e for _, e in pairs], evaluator, [Checkpointer(), Progress(), RunReport()])
    except KeyboardInterrupt:
        print(f"{robot}: interrupted; run the same command to continue", flush=True)
        raise


def straightness(result, morph, robot: str) -> list[dict]:
    """How each re-evaluated best drives (see the module docstring)."""
    com = result.com[:, :, :2].astype(float)
    path = np.linalg.norm(np.diff(com, axis=1), axis=2).sum(axis=1)
    disp = np.linalg.norm(com[:, -1] - com[:, 0], axis=1)
    ratio = np.where(path > 0, disp / np.maximum(path, 1e-12), 0.0)
    rows = []
    for w in range(len(ratio)):
        row = {"velocity": float(result.velocity[w]), "straightness": float(ratio[w])}
        if robot == "two_wheeler":
            a, b = (morph.module_names.index(n) for n in ("wheel1", "wheel2"))
            ca, cb = result.commands[w, :, a], result.commands[w, :, b]
            row["opposite_wheels"] = float(np.mean((ca != 0) & (ca == -cb)))
            row["straight"] = bool(row["opposite_wheels"] >= STRAIGHT and ratio[w] >= STRAIGHT)
        else:
            row["straight"] = bool(ratio[w] >= STRAIGHT)
        rows.append(row)
    return rows


ROBOT_ORDER = ("two_wheeler", "quadruped", "crawler")  # the tables' order of robots


def summarise(robot: str, rules: dict[str, FgrnOptions], args, reevaluate: bool) -> list[dict]:

    rows, folders = [], []
    for label in rules:
        folder = folder_for(Path(args.out) / robot / label)
        if folder is not None:
            folders.append((label, folder))
    if not folders:
        return rows
    bests_of = {}
    for label, folder in folders:
        bests_of[label] = [best for _, best in rf.read_bests(folder)]
    drive = {}
    if reevaluate:
        from fgrn_warp.evaluators import make_evaluator

        evaluator = make_evaluator(rf.read_config(folders[0][1]))
        genomes, options, owners = [], [], []
        for label, folder in folders:
            config = rf.read_config(folder)
            for best in bests_of[label]:
                genomes.append(best.genome)
                options.append(config.fgrn)
                owners.append(label)
        result = evaluator.run(genomes, options=options)
        for label, row in zip(owners, straightness(result, evaluator.morph, robot)):
            drive.setdefault(label, []).append(row)
    for label, folder in folders:
        config = rf.read_config(folder)
        table = rf.read_generations(folder)
        generations = 1 + max(int(r["generation"]) for r in table)
        best = np.full((config.runs, generations), np.nan)
        for r in table:
            best[int(r["run"]), int(r["generation"])] = float(r["best_ever"])
        mean_curve = np.nanmean(best, axis=0)
        reached = np.nonzero(mean_curve >= args.target)[0]
        final = best[:, -1]
        row = {
            "robot": robot,
            "setting": label,
            "folder": str(folder),
            "fgrn": config.fgrn.to_dict(),
            "runs": config.runs,
            "generations_done": generations,
            "generations": config.ga.generations,
            "final_mean": float(np.mean(final)),
            "final_std": float(np.std(final, ddof=1)) if final.size > 1 else None,
            "gen0_mean": float(mean_curve[0]),
            "mean_best_curve": mean_curve.tolist(),
            "first_generation_at_target": int(reached[0]) if reached.size else None,
            "runs_at_or_above_0.05": int(np.sum(final >= 0.05)),
            "device": [s.get("device") for s in json.loads((folder / rf.MANIFEST).read_text())["sessions"]],
        }
        if label in drive:
            row["straight_share"] = float(np.mean([d["straight"] for d in drive[label]]))
            row["reevaluated"] = drive[label]
        rows.append(row)
    return rows


def markdown(rows: list[dict], target: float) -> str:
    lines = [
        "| robot | setting | runs × generations | final best, mean ± std (m/s) | paper (Table 2) | "
        f"gen-0 mean best | first generation ≥ {target:g} | straight drivers |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        paper = PAPER.get(r["robot"])
        std = "–" if r["final_std"] is None else f"{r['final_std']:.4f}"
        first = "–" if r["first_generation_at_target"] is None else str(r["first_generation_at_target"])
        straight = f"{r['straight_share']:.0%}" if "straight_share" in r else "–"
        done = f"{r['runs']} × {r['generations_done']}" + (
            "" if r["generations_done"] >= r["generations"] else f" (of {r['generations']})"
        )
        lines.append(
            f"| {r['robot']} | {r['setting']} | {done} | {r['final_mean']:.4f} ± {std} | "
            f"{paper[0]:.4f} ± {paper[1]:.4f} | {r['gen0_mean']:.4f} | {first} | {straight} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", default="two_wheeler,quadruped,crawler")
    p.add_argument(
        "--thetas",
        default="0,0.05,0.1,0.2,0.3333333333333333",
        help="θ values with the behavioural gate off (the first rules always run too)",
    )
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--device", default=None)
    p.add_argument("--workers", default=None, help="evaluation workers (default: the config's evaluation.workers)")
    p.add_argument("--target", type=float, default=0.03, help="m/s the mean best must reach (default 0.03)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="another config override for every setting, e.g. simulation.backend=mujoco_cpu",
    )
    p.add_argument("--trial-seconds", type=float, help="a shorter trial, for a quick check (default: the paper's 50 s)")
    p.add_argument("--out", default="runs/options-sweep")
    p.add_argument("--report-only", action="store_true", help="write sweep.json/md from the folders as they are")
    p.add_argument("--no-reevaluate", action="store_true", help="skip re-evaluating the bests (no straightness)")
    args = p.parse_args(argv)
    from fgrn_warp.devices import init_warp

    init_warp(args.device)
    rules = settings([float(t) for t in args.thetas.split(",") if t.strip()])
    robots = [r for r in args.robots.split(",") if r]
    if not args.report_only:
        for robot in robots:
            evolve(robot, rules, args)
    rows = [row for robot in robots for row in summarise(robot, rules, args, not args.no_reevaluate)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "sweep.json").is_file():  # the rows of robots not given this time stay as they were
        kept = [r for r in json.loads((out / "sweep.json").read_text())["rows"] if r["robot"] not in robots]
        order = list(dict.fromkeys([r["robot"] for r in rows + kept]))
        order.sort(key=lambda robot: list(ROBOT_ORDER).index(robot) if robot in ROBOT_ORDER else len(ROBOT_ORDER))
        rows = [r for robot in order for r in rows + kept if r["robot"] == robot]
    (out / "sweep.json").write_text(json.dumps({"command": sys.argv, "target": args.target, "rows": rows}, indent=1))
    text = markdown(rows, args.target)
    (out / "sweep.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
