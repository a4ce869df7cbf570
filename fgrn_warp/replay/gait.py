"""The gait diagram of a replay (PNG): per module the command at each decision and the
hinge angle over time, and the centre-of-mass path seen from above."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgrn_warp.folders import replacing
from fgrn_warp.replay.frames import module_colours
from fgrn_warp.replay.record import Replay, temporary_beside

GAIT_SIZE = (1000, 600)  # px
DPI = 100
COMMAND_COLOURS = {-1: (0.23, 0.45, 0.80), 0: (0.88, 0.88, 0.88), 1: (0.85, 0.30, 0.20)}  # L, stop, R
FAILED_COLOUR = (0.35, 0.35, 0.35)


def write_gait(replay: Replay, path: Path, size: tuple[int, int] = GAIT_SIZE) -> Path:
    """Draw the gait diagram into `path` (PNG of `size` pixels), written whole."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    names = replay.module_names
    m = len(names)
    d = replay.commands.shape[0]
    period = replay.trial.control_period_s
    colours = module_colours(m)

    fig = Figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(
        2,
        2,
        width_ratios=(2.2, 1.0),
        height_ratios=(1.0, 1.2),
        left=0.08,
        right=0.97,
        bottom=0.09,
        top=0.9,
        wspace=0.22,
        hspace=0.35,
    )
    ax_cmd = fig.add_subplot(grid[0, 0])
    ax_hinge = fig.add_subplot(grid[1, 0], sharex=ax_cmd)
    ax_com = fig.add_subplot(grid[:, 1])
    status = "valid" if replay.valid else f"invalid: {replay.reason}"
    fig.suptitle(
        f"{replay.source.label} on {replay.morph.spec.name}: {replay.velocity:.4f} m/s over "
        f"{replay.trial.duration_s:g} s ({status})",
        fontsize=10,
    )

    # Commands: one coloured cell per module and decision, failed modules dark.
    rgb = np.array([[COMMAND_COLOURS[int(c)] for c in row] for row in replay.commands.T])
    rgb[replay.failed] = FAILED_COLOUR
    ax_cmd.imshow(rgb, aspect="auto", interpolation="nearest", origin="upper", extent=(0.0, d * period, m - 0.5, -0.5))
    ax_cmd.set_yticks(
        range(m), [n + (" (failed)" if replay.failed[i] else "") for i, n in enumerate(names)], fontsize=8
    )
    for i in range(m):
        ax_cmd.get_yticklabels()[i].set_color(colours[i])
    ax_cmd.set_title("command at each decision", fontsize=9, loc="left")
    ax_cmd.legend(
        handles=[
            Patch(color=COMMAND_COLOURS[1], label="R (right)"),
            Patch(color=COMMAND_COLOURS[-1], label="L (left)"),
            Patch(color=COMMAND_COLOURS[0], label="stop"),
            Patch(color=FAILED_COLOUR, label="failed"),
        ],
        fontsize=7,
        ncol=4,
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        frameon=False,
        borderaxespad=0.2,
    )
    ax_cmd.tick_params(labelbottom=False)

    # Hinge angles, unwrapped so continuous rotation reads as a ramp.
    times = replay.frame_times
    angles = np.degrees(np.unwrap(replay.frame_hinge.astype(np.float64), axis=0))
    for i in range(m):
        ax_hinge.plot(
            times, angles[:, i], color=colours[i], lw=1.0, ls="--" if replay.failed[i] else "-", label=names[i]
        )
    ax_hinge.axvspan(times[0], 0.0, color="0.9", lw=0) if times[0] < 0 else None
    ax_hinge.set_xlim(min(times[0], 0.0), d * period + 0.5 * period)
    ax_hinge.set_xlabel("time since the first decision (s); grey: settling", fontsize=8)
    ax_hinge.set_ylabel("hinge angle (deg)", fontsize=8)
    ax_hinge.tick_params(labelsize=7)
    ax_hinge.legend(fontsize=6, ncol=min(m, 4), loc="best", frameon=False)
    ax_hinge.grid(alpha=0.3)

    # Centre of mass from above.
    com = replay.frame_com
    ax_com.plot(com[:, 0], com[:, 1], color="k", lw=1.2)
    start = min(replay.settle_frames - 1, len(com) - 1)
    ax_com.plot(*com[start, :2], "o", color="tab:green", label="first decision")
    ax_com.plot(*com[-1, :2], "s", color="tab:red", label="end")
    ax_com.set_aspect("equal", adjustable="box")
    span = max(0.1, float(np.ptp(com[:, :2], axis=0).max()))
    centre = (com[:, :2].max(axis=0) + com[:, :2].min(axis=0)) / 2
    ax_com.set_xlim(centre[0] - 0.6 * span, centre[0] + 0.6 * span)
    ax_com.set_ylim(centre[1] - 0.6 * span, centre[1] + 0.6 * span)
    ax_com.set_title("centre of mass from above (m)", fontsize=9)
    ax_com.tick_params(labelsize=7)
    ax_com.legend(fontsize=7, loc="best", frameon=False)
    ax_com.grid(alpha=0.3)

    with replacing(path, temporary_beside(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path
