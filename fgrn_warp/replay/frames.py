"""What every drawing of a replay shares: the module colours, the direction of
travel and the caption of a frame (the flat views of `animation`, the 3-D view of
`scene3d` and the gait diagram)."""

from __future__ import annotations

import numpy as np

from fgrn_warp.replay.record import Replay


def module_colours(n_modules: int, failed: np.ndarray | None = None) -> np.ndarray:
    """RGB (M, 3), one distinct colour per module; failed modules grey."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n_modules <= 10 else "tab20"]
    colours = np.array([cmap(i % cmap.N)[:3] for i in range(n_modules)])
    if failed is not None:
        colours[np.asarray(failed, bool)] = (0.6, 0.6, 0.6)
    return colours


def travel_axis(com: np.ndarray) -> np.ndarray:
    """Unit horizontal direction of the trial's net travel (x when it barely moved)."""
    d = com[-1, :2] - com[0, :2]
    n = float(np.hypot(*d))
    return d / n if n > 0.02 else np.array([1.0, 0.0])


def frame_title(replay: Replay, f: int) -> str:
    """The caption of frame f: source, time since the first decision, phase."""
    t = replay.frame_times[f]
    phase = (
        "settling"
        if t < 0
        else f"decision {min(int(t // replay.trial.control_period_s), replay.commands.shape[0] - 1)}"
    )
    return f"{replay.source.label}   t = {t:5.1f} s   {phase}"
