"""Driving a robot's worlds with fixed commands, for the physics tests of every backend."""

from __future__ import annotations

import numpy as np


def drive(rw, commands, periods: int) -> np.ndarray:
    """Reset, settle, then drive `periods` control periods with `commands` ((M,) or (W, M));
    the horizontal COM per world at every period boundary, (periods + 1, W, 2)."""
    rw.reset()
    rw.settle()
    rw.set_commands(np.asarray(commands))
    coms = [rw.com().numpy()[:, :2].copy()]
    for _ in range(periods):
        rw.step_control_period()
        coms.append(rw.com().numpy()[:, :2].copy())
    return np.array(coms)
