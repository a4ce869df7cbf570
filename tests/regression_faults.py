"""Deliberate bugs for tests/test_champions.py: each must make the velocity regression
fail. They hook the simulation from outside (monkeypatch), never by editing it."""

from __future__ import annotations

from pathlib import Path

import warp as wp
import yaml

from fgrn_warp.fgrn import kernels
from fgrn_warp.fgrn.genome import ENVIRONMENTAL, REGULATORY
from fgrn_warp.fgrn.kernels import _env_conc
from fgrn_warp.fgrn.reference import PRESENT
from fgrn_warp.robot.morphology import MOTOR_MAX_SPEED, resolve_robot_path
from fgrn_warp.sim import servo

wp.set_module_options({"enable_backward": False})


def slower_servo_robot(robot: str, tmp_path: Path, factor: float = 0.9) -> Path:
    """A copy of the robot file whose motors run at `factor` x their speed limit."""
    source = resolve_robot_path(robot)
    data = yaml.safe_load(source.read_text())
    overrides = dict(data.get("overrides") or {})
    overrides["speed"] = factor * float(overrides.get("speed", MOTOR_MAX_SPEED))
    data["overrides"] = overrides
    path = tmp_path / f"{data.get('name', source.stem)}_slow_servo.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@wp.kernel
def _negated(commands: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.int32)):
    w, m = wp.tid()
    out[w, m] = -commands[w, m]


def sign_swapped_apply_commands(monkeypatch) -> None:
    """Every command reaches the servo with its sign swapped (left <-> right)."""
    original = servo.apply_commands

    def apply_negated(state, commands, failed):
        flipped = wp.empty_like(commands)
        wp.launch(_negated, dim=commands.shape, inputs=[commands], outputs=[flipped], device=commands.device)
        original(state, flipped, failed)

    monkeypatch.setattr(servo, "apply_commands", apply_negated)


@wp.kernel
def _cytoplasm_ties_to_later(
    cell_genome: wp.array(dtype=wp.int32),
    gene_count: wp.array(dtype=wp.int32),
    gene_type: wp.array2d(dtype=wp.int32),
    env_rank: wp.array2d(dtype=wp.int32),
    rasters: wp.array(dtype=wp.uint8),
    receptor_mask: wp.array(dtype=wp.uint8),
    conc: wp.array2d(dtype=wp.float64),
    inputs: wp.array2d(dtype=wp.float64),
    pixels: int,
    cyto_value: wp.array(dtype=wp.int32),
    cyto_conc: wp.array(dtype=wp.float64),
    env_value: wp.array(dtype=wp.int32),
    env_conc: wp.array(dtype=wp.float64),
):
    # kernels._cytoplasm_per_cell (in its earlier value + concentration form, same
    # signature) with one bug: `v >= old` instead of `v > old`, so a tie
    # goes to the later protein (and a black pixel takes the later protein's
    # concentration) instead of "strictly paler wins" (FGRN.md §5.3).
    c = wp.tid()
    g = cell_genome[c]
    row = c * pixels
    present = wp.float64(PRESENT)
    for p in range(pixels):
        cyto_value[row + p] = 0
        cyto_conc[row + p] = wp.float64(0.0)
        env_value[row + p] = 0
        env_conc[row + p] = wp.float64(0.0)
    for l in range(gene_count[g]):
        t = gene_type[g, l]
        coding = ((g * gene_type.shape[1] + l) * 2 + 1) * pixels
        if t == ENVIRONMENTAL:
            ce = _env_conc(inputs, c, env_rank[g, l])
            if ce > present:
                for p in range(pixels):
                    v = int(rasters[coding + p])
                    old = env_value[row + p]
                    env_value[row + p] = wp.max(v, old)
                    env_conc[row + p] = wp.where(v >= old, ce, env_conc[row + p])
        elif t == REGULATORY:
            cg = conc[c, l]
            if cg > present:
                for p in range(pixels):
                    v = int(rasters[coding + p])
                    old = cyto_value[row + p]
                    cyto_value[row + p] = wp.max(v, old)
                    cyto_conc[row + p] = wp.where(v >= old, cg, cyto_conc[row + p])
    mask = g * pixels
    for p in range(pixels):
        e = env_value[row + p] * int(receptor_mask[mask + p])
        old = cyto_value[row + p]
        cyto_value[row + p] = wp.max(e, old)
        cyto_conc[row + p] = wp.where(e >= old, env_conc[row + p], cyto_conc[row + p])


def broken_merge_rule(monkeypatch) -> None:
    """The CPU cytoplasm kernel (the one `kernels.tick` launches on the CPU) replaced by
    one whose merge lets ties go to the later protein."""
    monkeypatch.setattr(kernels, "_cytoplasm_per_cell", _cytoplasm_ties_to_later)
