"""The engine a genome's figure was measured on. A record that holds a genome (a champion,
a run's best.json) says the simulation settings it was measured with; the commands that
run it again (`evaluate`, `replay`, `reevaluate`, `robustness`, `ablate`) use them unless
`--backend` names another engine, and say which engine they ran."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from fgrn_warp.config import read_config_mapping, recorded_simulation
from fgrn_warp.sim.config import MUJOCO, NEWTON, Backend, SimConfig

BEST_OF_RUN = "best-of-run"  # a best.json's `kind` (fgrn_warp.evo.run_folder.BestOfRun.KIND)


def record_simulation(record: dict | None, path: str | Path) -> dict | None:
    """The simulation section the genome of `record` (read from `path`) was measured with:
    its own `simulation` (a champion's; a best.json's from 0.2.0), else, for a best.json
    written before, its run folder's config.yaml's (`run-NN/best.json` beside it); None
    for a bare genome or a record that says none."""
    if not isinstance(record, dict):
        return None
    if isinstance(record.get("simulation"), dict):
        return dict(record["simulation"])
    if record.get("kind") != BEST_OF_RUN:
        return None
    config = Path(path).resolve().parent.parent / "config.yaml"
    if not config.is_file():
        return None
    simulation = recorded_simulation(read_config_mapping(config)).get("simulation")
    return dict(simulation) if isinstance(simulation, dict) else None


def on_backend(simulation: dict | None, backend: str | None) -> dict:
    """`simulation` run on `backend` instead (None: as it is): the settings of the other
    engine family (MuJoCo's or Newton's) and of another solver of the family (Featherstone's
    or XPBD's) are left out, the common ones kept."""
    simulation = dict(simulation or {})
    if backend is None or backend == simulation.get("backend"):
        return simulation
    target = Backend(backend)
    engine = MUJOCO if target.is_mujoco else NEWTON
    fields = {f.name: f.metadata for f in dataclasses.fields(SimConfig)}

    def kept(key: str) -> bool:
        meta = fields.get(key, {})
        solver = meta.get("solver")
        return meta.get("engine") in (None, engine) and (solver is None or solver == target.resolved)

    return {**{k: v for k, v in simulation.items() if kept(k)}, "backend": backend}


def engine_words(backend: str, label: str, chosen: str | None, recorded: dict | None) -> str:
    """`engine newton_featherstone (Newton Featherstone, as recorded)`: the engine a command
    ran and why that one: `--backend`, the record's, or the default for a bare genome."""
    if chosen is not None:
        why = "--backend"
    elif recorded is not None:
        why = "as recorded"
    else:
        why = "the default: the genome file records no simulation"
    return f"engine {backend} ({label}, {why})"


def folder_engine(simulation: dict, trial, device, chosen: str | None) -> str:
    """`engine_words` for a run folder's (recorded) simulation section on `device`."""
    backend = SimConfig.from_dict(simulation, source="simulation", trial=trial).backend.on(device or "cpu")
    return engine_words(backend.value, backend.label, chosen, simulation)
