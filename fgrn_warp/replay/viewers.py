"""A replay through Newton's viewers: a USD file (ViewerUSD, needs usd-core) or the
interactive GL window (ViewerGL, needs a display). Both play back the recorded body
poses on the replay's Newton model, so they show the trial the pictures show."""

from __future__ import annotations

import logging
import math
import os
import sys
from pathlib import Path

from fgrn_warp.errors import ConfigError
from fgrn_warp.replay.record import Replay, temporary_beside

USD_MISSING = "--usd needs usd-core: pip install usd-core (or pip install -e .[usd])"


def usd_available() -> bool:
    try:
        import pxr  # noqa: F401  (usd-core)
    except ImportError:
        return False
    return True


def check_usd_support() -> None:
    if not usd_available():
        raise ConfigError(USD_MISSING)


def check_gl_support() -> None:
    """A clear error where no window can open (before anything runs)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(
            "--viewer gl needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
            "write --usd, --gif or --mp4 instead on a headless machine"
        )


def _play(viewer, replay: Replay) -> None:
    import warp as wp

    state = replay.model.state()
    viewer.set_model(replay.model)
    for f in range(len(replay.body_q)):
        state.body_q.assign(wp.array(replay.body_q[f].reshape(-1, 7), dtype=wp.transform, device=state.body_q.device))
        viewer.begin_frame(f * replay.frame_dt)
        viewer.log_state(state)
        viewer.end_frame()
        if hasattr(viewer, "is_running") and not viewer.is_running():
            break


def write_usd(replay: Replay, path: Path) -> Path:
    """The replay as a time-sampled USD stage (one sample per animation frame)."""
    check_usd_support()
    import newton.viewer

    tmp = temporary_beside(path)
    fps = max(1, math.ceil(1.0 / replay.frame_dt - 1e-6))  # one time code per frame at least: none shared
    viewer = newton.viewer.ViewerUSD(str(tmp), fps=fps, up_axis="Z", num_frames=None)
    try:
        _play(viewer, replay)
    finally:
        quiet = logging.getLogger("newton")
        level = quiet.level
        quiet.setLevel(logging.WARNING)  # it would name the temporary file
        try:
            viewer.close()
        finally:
            quiet.setLevel(level)
    os.replace(tmp, path)
    return path


def open_gl(replay: Replay) -> None:
    """Play the replay in Newton's GL window, looping until it is closed."""
    check_gl_support()
    import newton.viewer

    try:
        viewer = newton.viewer.ViewerGL()
    except Exception as exc:  # no GL context, no pyglet: say so instead of a traceback
        raise ConfigError(f"--viewer gl: cannot open Newton's GL viewer ({type(exc).__name__}: {exc})") from exc
    try:
        while viewer.is_running():
            _play(viewer, replay)
    finally:
        viewer.close()
