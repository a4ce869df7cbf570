"""How far the champions' CPU velocities and headings move with the code the CPU runs:
each champion (and the merge probe of the tests) measured with Warp's CPU kernels
compiled for several x86-64 targets, one process each (the flags are part of Warp's
kernel cache key), against the velocity and displacement in its file, which were
recorded on another CPU model (the file's `regression.host_cpu`).

The targets differ in FMA and vector width, which is what Warp's code could owe to the
host; on an AMD EPYC all four gave the same trials bit for bit (Warp's generated code
contracts no multiply-add), so what another CPU model changes lies outside Warp's
kernels, and the spread against the record measures it (docs/champions.md).

    python benchmarks/host_spread.py [--targets native,x86-64-v3,no-fma,generic] [--champions A,B]
        [--out FILE] [--write]
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "tests" / "data" / "merge_probe_two_wheeler.json"


TARGETS = {
    "native": "Warp's default: the host CPU's features (-march=native)",
    "x86-64-v3": "AVX2 and FMA, whatever the host (-target-cpu x86-64-v3)",
    "no-fma": "the host's features, no multiply-add contracted (-ffp-contract=off)",
    "generic": "Warp's generic x86-64 target (flags ''): SSE2, no FMA",
}


def compiler_flags(default: str, target: str) -> str:
    """Warp's CPU compiler flags for one of TARGETS."""
    if target == "native":
        return default
    if target == "x86-64-v3":
        return default.replace("-march=native", "-target-cpu x86-64-v3")
    if target == "no-fma":
        return default + " -ffp-contract=off"
    if target == "generic":
        return ""
    raise SystemExit(f"--targets: unknown target {target!r}; known: {', '.join(TARGETS)}")


def champion_files(only: str | None = None) -> list[tuple[str, Path]]:
    """(name, file) of every champion and the merge probe, or of the comma-separated `only`."""
    from fgrn_warp import champions as C

    files = [*((r, C.champion_path(r)) for r in C.ROBOTS), ("merge_probe", PROBE)]
    if only is None:
        return files
    wanted = only.split(",")
    unknown = sorted(set(wanted) - {name for name, _ in files})
    if unknown:
        raise SystemExit(f"--champions: unknown {unknown}; known: {', '.join(name for name, _ in files)}")
    return [(name, path) for name, path in files if name in wanted]


def write_host_spread(rows: list[dict], only: str | None = None) -> None:
    """Each champion file's `regression.host` from these rows, and its tolerances by the
    larger of its world spread and its host spread (fgrn_warp.champions.with_host_spread)."""
    import dataclasses

    from fgrn_warp import champions as C

    for name, path in champion_files(only):
        record = C.load_champion(path)
        mine = [r for r in rows if r["champion"] == name]
        builds = {r["target"]: C.Measurement(r["measured"], tuple(r["displacement"])) for r in mine}
        reference = C.Measurement(record.cpu_velocity, record.cpu_displacement)
        host = C.host_spread(reference, builds, mine[0]["host_cpu"])
        record = dataclasses.replace(record, regression=C.with_host_spread(record.regression, host))
        C.write_champion(record, path)
        r = record.regression
        print(
            f"{path.relative_to(ROOT)}: host spread {host.spread:.3%}, {host.heading_spread_deg:.2f}° -> "
            f"tolerance {r.tolerance:.3%}, {r.heading_tolerance_deg:.2f}°"
        )


def measure(target: str, only: str | None = None) -> list[dict]:
    """In this process: every champion's trial with Warp's CPU kernels built for `target`."""
    import warp as wp

    wp.config.cpu_compiler_flags = compiler_flags(wp.config.cpu_compiler_flags, target)
    from fgrn_warp import champions as C
    from fgrn_warp.devices import cpu_model

    rows = []
    for name, path in champion_files(only):
        record = C.load_champion(path)
        m = C.measure_champion(record)[0]
        rows.append(
            {
                "champion": name,
                "target": target,
                "host_cpu": cpu_model(),
                "recorded_on": record.regression.host_cpu,
                "recorded": record.cpu_velocity,
                "measured": m.velocity,
                "relative": m.velocity / record.cpu_velocity - 1.0,
                "heading_deg": m.heading_from(record.cpu_displacement),
                "displacement": list(m.displacement),
            }
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", default=",".join(TARGETS))
    parser.add_argument("--out", type=Path)
    parser.add_argument(
        "--write", action="store_true", help="record the host spread and its tolerances in the champion files"
    )
    parser.add_argument("--champions", help="comma-separated champions to measure (default: all and the merge probe)")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # a child process: this target only
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.one, args.champions)))
        return 0
    champion_files(args.champions)  # an unknown champion is an error before anything runs
    rows = []
    for target in args.targets.split(","):
        compiler_flags("", target)  # an unknown target is an error before anything runs
        done = subprocess.run(
            [sys.executable, __file__, "--one", target, *(["--champions", args.champions] if args.champions else [])],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=False,
        )
        if done.returncode != 0:
            print(done.stderr[-2000:], file=sys.stderr)
            raise SystemExit(f"target {target}: the measuring process failed (exit {done.returncode})")
        rows += json.loads(done.stdout.strip().splitlines()[-1])
        print(f"{target} ({TARGETS[target]}): done", flush=True)
    print(f"host CPU {rows[0]['host_cpu']}; recorded on {rows[0]['recorded_on']}")
    print("| champion | target | measured (m/s) | recorded (m/s) | velocity | heading |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['champion']} | {r['target']} | {r['measured']:.6f} | {r['recorded']:.6f} | "
            f"{r['relative']:+.3%} | {r['heading_deg']:.2f}° |"
        )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.out}")
    if args.write:
        write_host_spread(rows, args.champions)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
