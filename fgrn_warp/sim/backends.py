"""The physics backends by name: `robot_worlds` builds the `RobotWorlds` that
`SimConfig.backend` names (docs/atron.md §4, docs/fidelity.md)."""

from __future__ import annotations

from fgrn_warp.robot.morphology import Morphology
from fgrn_warp.sim.config import Backend, SimConfig
from fgrn_warp.sim.newton_solvers import FeatherstoneWorlds, XpbdWorlds
from fgrn_warp.sim.physics import MujocoCWorlds, MujocoWarpWorlds, RobotWorlds
from fgrn_warp.sim.trial import Trial

WORLDS: dict[Backend, type[RobotWorlds]] = {
    Backend.MUJOCO_WARP: MujocoWarpWorlds,
    Backend.MUJOCO_CPU: MujocoCWorlds,
    Backend.NEWTON_FEATHERSTONE: FeatherstoneWorlds,
    Backend.NEWTON_XPBD: XpbdWorlds,
}


def robot_worlds(
    morph: Morphology, n_worlds: int, sim: SimConfig | None = None, trial: Trial | None = None, device=None
) -> RobotWorlds:
    """`n_worlds` copies of `morph` on the backend `sim.backend` names, stepping as `trial` times it."""
    sim = sim or SimConfig()
    return WORLDS[sim.backend.resolved](morph, n_worlds, sim, trial, device=device)
