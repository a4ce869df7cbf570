"""The physics backends by name: `robot_worlds` builds the `RobotWorlds` that
`SimConfig.backend` names for a device (docs/atron.md §4, docs/fidelity.md)."""

from __future__ import annotations

import warp as wp

from fgrn_warp.robot.morphology import Morphology
from fgrn_warp.sim.config import Backend, SimConfig
from fgrn_warp.sim.newton_solvers import FeatherstoneWorlds, XpbdWorlds
from fgrn_warp.sim.physics import MujocoBatchWorlds, MujocoCWorlds, MujocoWarpWorlds, RobotWorlds
from fgrn_warp.sim.trial import Trial

WORLDS: dict[Backend, type[RobotWorlds]] = {
    Backend.MUJOCO_WARP: MujocoWarpWorlds,
    Backend.MUJOCO_CPU: MujocoCWorlds,
    Backend.MUJOCO_BATCH: MujocoBatchWorlds,
    Backend.NEWTON_FEATHERSTONE: FeatherstoneWorlds,
    Backend.NEWTON_XPBD: XpbdWorlds,
}


def robot_worlds(
    morph: Morphology,
    n_worlds: int,
    sim: SimConfig | None = None,
    trial: Trial | None = None,
    device=None,
    threads: int | None = None,
) -> RobotWorlds:
    """`n_worlds` copies of `morph` on the backend `sim.backend` names for `device`,
    stepping as `trial` times it; `threads` for a backend that steps on native threads
    (default: this process's cores), ignored by the others."""
    sim = sim or SimConfig()
    cls = WORLDS[sim.backend.on(wp.get_device(device))]
    extra = {"threads": threads} if getattr(cls, "threaded", False) else {}
    return cls(morph, n_worlds, sim, trial, device=device, **extra)
