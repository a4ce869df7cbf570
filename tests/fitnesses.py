"""A fitness in an importable module (`fitness: fitnesses:backward_x`), for tests/test_fitness.py."""

import numpy as np


def backward_x(trajectories) -> np.ndarray:
    """The centre of mass's travel along -x per second."""
    return (trajectories.com[:, 0, 0] - trajectories.com[:, -1, 0]) / trajectories.duration_s
