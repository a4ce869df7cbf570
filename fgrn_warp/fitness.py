"""The fitness of an experiment: a named function of a batch's trajectories (the
config's `fitness`, recorded in every run folder). `velocity`, the paper's, is the
default and the only one the episode computes itself; another is registered by name
(`register_fitness`) or named `module:function`, importable wherever the folder is
read again. A leaf module: numpy and `fgrn_warp.errors` only."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fgrn_warp.errors import ConfigError

VELOCITY = "velocity"  # the horizontal centre-of-mass distance over the trial's duration, m/s


@dataclass(frozen=True)
class Trajectories:
    """What a fitness sees of one batch of W trials (host arrays, D decisions, M modules)."""

    velocity: np.ndarray  # (W,) m/s, 0 where invalid
    valid: np.ndarray  # bool (W,)
    com: np.ndarray  # (W, D + 1, 3) m: the centre of mass at each decision and at the end
    hinge: np.ndarray  # (W, D + 1, M) rad: the hinge angles at the same instants
    commands: np.ndarray  # (W, D, M): -1 left, 0 stop, 1 right
    duration_s: float  # the trial's duration after settling


FitnessFunction = Callable[[Trajectories], np.ndarray]


def _velocity(trajectories: Trajectories) -> np.ndarray:
    return trajectories.velocity


_REGISTERED: dict[str, FitnessFunction] = {VELOCITY: _velocity}


def register_fitness(name: str, function: FitnessFunction | None = None):
    """Register `function` (Trajectories -> W fitnesses, higher is better) as `name`; as a
    decorator without `function`. A run folder records the name: a fitness registered in
    a script's `__main__` is found only in that process (use one worker), one in an
    importable module wherever that module is imported."""

    def register(f: FitnessFunction) -> FitnessFunction:
        if not name or ":" in name:
            raise ConfigError(f"register_fitness: name {name!r} must be non-empty and hold no ':'")
        if name == VELOCITY and f is not _velocity:
            raise ConfigError(f"register_fitness: {VELOCITY!r} is the default fitness; give yours another name")
        _REGISTERED[name] = f
        return f

    return register if function is None else register(function)


def registered_fitnesses() -> list[str]:
    return sorted(_REGISTERED)


def fitness_function(name: str, source: str = "fitness") -> FitnessFunction:
    """The fitness called `name` (registered, or `module:function` imported); a
    ConfigError naming `source` and what is registered otherwise."""
    why = unknown_fitness(name)
    if why is not None:
        raise ConfigError(f"{source}: fitness {name!r} {why}")
    if name in _REGISTERED:
        return _REGISTERED[name]
    module, _, attribute = name.partition(":")
    return getattr(importlib.import_module(module), attribute)


def unknown_fitness(name: str) -> str | None:
    """Why `name` names no fitness in this process (a config field's check), else None."""
    if name in _REGISTERED:
        return None
    module, sep, attribute = name.partition(":")
    if not (sep and module and attribute):
        return (
            f"is not registered here (registered: {', '.join(registered_fitnesses())}); register it with "
            "fgrn_warp.register_fitness before the experiment or run folder is read, or name an importable "
            "module:function"
        )
    try:
        found = getattr(importlib.import_module(module), attribute, None)
    except ImportError as exc:
        return f"names module {module!r}, which cannot be imported here ({exc})"
    return None if callable(found) else f"names no function {attribute!r} of module {module!r}"


def fitness_of(name: str, trajectories: Trajectories) -> np.ndarray:
    """The fitness `name` of each trial: (W,) floats."""
    if name == VELOCITY:
        return trajectories.velocity
    values = np.asarray(fitness_function(name)(trajectories), dtype=np.float64).reshape(-1)
    if values.shape[0] != trajectories.velocity.shape[0]:
        raise ConfigError(
            f"fitness {name!r} returned {values.shape[0]} values for {trajectories.velocity.shape[0]} trials"
        )
    return values
