"""Deliberate bugs for tests/test_champions.py: each must make the velocity regression
fail. They hook the simulation from outside (monkeypatch), never by editing it."""

from __future__ import annotations

from pathlib import Path

import warp as wp
import yaml

from fgrn_warp.fgrn import kernels, types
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
    # Model:
    gene_count: wp.array(dtype=wp.int32),
    coding_key: wp.array3d(dtype=types.key_chunk),
    # Data in:
    cell_genome_in: wp.array(dtype=wp.int32),
    source_in: wp.array2d(dtype=wp.float64),
    cyto_key_in: wp.array2d(dtype=types.key_chunk),
    # Data out:
    cyto_key_out: wp.array2d(dtype=types.key_chunk),
    cyto_value_out: wp.array2d(dtype=types.key_chunk),
    cyto_conc_out: wp.array2d(dtype=types.conc_chunk),
):
    # kernels._cytoplasm_per_cell (same signature) written as the plain merge loop, with
    # one bug: `v >= best` instead of `v > best`, so a tie goes to the later protein
    # instead of "strictly paler wins, ties to the earlier" (docs/model.md §5.3).
    c = wp.tid()
    g = cell_genome_in[c]
    for q in range(cyto_value_out.shape[1]):
        values = types.key_chunk()
        concs = types.conc_chunk()
        for k in range(wp.static(types.CHUNK)):
            best = int(0)
            cc = wp.float64(0.0)
            for l in range(gene_count[g]):
                if source_in[c, l] > wp.float64(0.0):  # present
                    v = coding_key[g, l, q][k] // types.KEY_SHIFT
                    if v > 0 and v >= best:
                        best = v
                        cc = source_in[c, l]
            values[k] = best
            concs[k] = cc
        cyto_value_out[c, q] = values
        cyto_conc_out[c, q] = concs


def broken_merge_rule(monkeypatch) -> None:
    """The CPU cytoplasm kernel (the one `kernels.tick` launches on the CPU) replaced by
    one whose merge lets ties go to the later protein."""
    monkeypatch.setattr(kernels, "_cytoplasm_per_cell", _cytoplasm_ties_to_later)
