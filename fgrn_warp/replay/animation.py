"""A short headless animation of a replay, saved as a GIF with Pillow or as an MP4
through ffmpeg, with a still PNG of its last frame.

The 3-D view (`fgrn_warp.replay.scene3d`, MuJoCo's renderer) is the default. Where no
OpenGL context can be made it falls back, saying so in one line, to the flat views
drawn here with matplotlib (Agg): the robot from above and from the side, each
hemisphere a ball coloured by its module (north darker, failed modules grey), the
centre-of-mass path behind it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from fgrn_warp.errors import ConfigError
from fgrn_warp.folders import replacing
from fgrn_warp.replay.frames import frame_title, module_colours, travel_axis
from fgrn_warp.replay.record import Replay, hemisphere_positions, temporary_beside

FLAT_WIDTH, FLAT_HEIGHT = 480, 240  # px of every frame of the flat (2-D) fallback
DPI = 100


def ffmpeg_path() -> str | None:
    return shutil.which("ffmpeg")


def check_mp4_support() -> None:
    if ffmpeg_path() is None:
        raise ConfigError(
            "--mp4 needs ffmpeg on PATH (e.g. apt-get install ffmpeg, or conda install ffmpeg); "
            "--gif writes an animation without it"
        )


def flat_frames(replay: Replay, width: int = FLAT_WIDTH, height: int = FLAT_HEIGHT):
    """Yield every frame of the flat views as an RGB uint8 array (height, width, 3)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection
    from matplotlib.figure import Figure

    h = replay.hemispheres
    balls = hemisphere_positions(replay)  # (F, H, 3)
    dots = hemisphere_positions(replay, markers=True)
    # Dots sit on the hull surface: push them out a little so they sort over their own ball.
    dots = balls + (dots - balls) * (
        0.8 * h.radius / np.maximum(np.linalg.norm(dots - balls, axis=-1, keepdims=True), 1e-9)
    )
    pos = np.concatenate([balls, dots], axis=1)
    n_balls = balls.shape[1]
    base = module_colours(replay.morph.n_modules, replay.failed)[h.module]
    colours = np.concatenate([np.where(h.north[:, None], base * 0.65, base), np.full_like(base, 0.97)])
    com = replay.frame_com
    axis = travel_axis(com)
    across = np.array([-axis[1], axis[0]])
    along = pos[..., :2] @ axis  # (F, H) side view: horizontal coordinate along the travel
    depth = pos[..., :2] @ across
    reach = float(np.max(np.linalg.norm(balls[..., :2] - com[:, None, :2], axis=-1))) + h.radius
    half = max(0.15, 1.15 * reach)
    top_z = float(np.max(balls[..., 2])) + h.radius
    # Balls a little smaller than the hull, so neighbours stay apart; dots a fifth of them.
    diameter = np.concatenate([np.full(n_balls, 2 * 0.8 * h.radius), np.full(n_balls, 0.3 * h.radius)])

    fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=0.86, wspace=0.08)
    ax_top, ax_side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    side_w = 2 * half
    side_h = side_w * (ax_side.get_position().height * height) / (ax_side.get_position().width * width)
    for ax in (ax_top, ax_side):
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect("equal")
    ax_top.set_title("from above", fontsize=8)
    ax_side.set_title("from the side (along the travel)", fontsize=8)
    ax_side.axhline(0.0, color="0.3", lw=1.0)
    ax_side.set_facecolor((0.93, 0.93, 0.9))
    ax_top.set_facecolor((0.93, 0.93, 0.9))
    (path,) = ax_top.plot([], [], color="k", lw=0.8, alpha=0.6)
    views = {}
    for name, ax in (("top", ax_top), ("side", ax_side)):
        coll = EllipseCollection(
            diameter,
            diameter,
            np.zeros_like(diameter),
            units="xy",
            offsets=np.zeros((len(diameter), 2)),
            offset_transform=ax.transData,
            edgecolors="k",
            linewidths=0.4,
        )
        ax.add_collection(coll)
        views[name] = coll
    title = fig.suptitle("", fontsize=8, y=0.98)
    fig.canvas.draw()  # the canvas exists from here on
    for f in range(len(pos)):
        cx, cy = com[f, :2]
        ax_top.set_xlim(cx - half, cx + half)
        ax_top.set_ylim(cy - half, cy + half)
        c_along = float(com[f, :2] @ axis)
        ax_side.set_xlim(c_along - side_w / 2, c_along + side_w / 2)
        ax_side.set_ylim(-0.03, max(top_z + 0.02, side_h - 0.03))
        order = np.argsort(pos[f, :, 2])  # from above: higher balls over lower ones
        views["top"].set_offsets(pos[f, order, :2])
        views["top"].set_facecolors(colours[order])
        views["top"].set_widths(diameter[order])
        views["top"].set_heights(diameter[order])
        order = np.argsort(-depth[f])  # from the side: nearer balls over farther ones
        views["side"].set_offsets(np.stack([along[f, order], pos[f, order, 2]], axis=1))
        views["side"].set_facecolors(colours[order])
        views["side"].set_widths(diameter[order])
        views["side"].set_heights(diameter[order])
        path.set_data(com[: f + 1, 0], com[: f + 1, 1])
        title.set_text(frame_title(replay, f))
        fig.canvas.draw()
        yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def view_frames(replay: Replay, view: str = "3d", quiet: bool = False):
    """(frames, what they show): the 3-D view where OpenGL works, else the flat views
    with a one-line note on stderr saying why and how to get 3-D."""
    from fgrn_warp.replay import scene3d

    if view == "3d":
        backend, why = scene3d.gl_backend()
        if backend is not None:
            return scene3d.frames(replay, backend), f"3-D, MuJoCo renderer on {backend}"
        if not quiet:
            print(
                f"note: no OpenGL for the 3-D replay ({why}); drawing the flat views instead; {scene3d.GL_HELP}",
                file=sys.stderr,
            )
    return flat_frames(replay), "flat views"


def write_animation(
    replay: Replay,
    gif: Path | None = None,
    mp4: Path | None = None,
    still: Path | None = None,
    fps: float = 10.0,
    view: str = "3d",
) -> tuple[int, str]:
    """Render the replay once into a GIF and/or an MP4 and, with `still`, a PNG of the
    last frame; returns the number of frames and what they show ("3-D, …" or "flat
    views", see `view_frames`).

    Each file is written beside itself under a temporary name and moved into place
    when complete."""
    from PIL import Image

    if mp4 is not None:
        check_mp4_support()
    images = []
    encoder = None
    tmp_mp4 = temporary_beside(mp4) if mp4 is not None else None
    n = 0
    rgb = None
    stream, shown = view_frames(replay, view)
    try:
        for rgb in stream:
            n += 1
            if gif is not None:
                images.append(Image.fromarray(rgb).convert("P", palette=Image.Palette.ADAPTIVE, colors=96))
            if mp4 is not None:
                if encoder is None:
                    encoder = _ffmpeg(tmp_mp4, rgb.shape[1], rgb.shape[0], fps)
                encoder.stdin.write(rgb.tobytes())
        if encoder is not None:
            encoder.stdin.close()
            if encoder.wait() != 0:
                raise ConfigError(
                    f"--mp4 {mp4}: ffmpeg failed: {encoder.stderr.read().decode(errors='replace').strip()}"
                )
            os.replace(tmp_mp4, mp4)
        if gif is not None:
            # disposal 1 and no optimisation: every frame stays a whole frame of its own.
            with replacing(gif, temporary_beside(gif)) as tmp:
                images[0].save(
                    tmp,
                    format="GIF",
                    save_all=True,
                    append_images=images[1:],
                    duration=round(1000 / fps),
                    loop=0,
                    optimize=False,
                    disposal=1,
                )
        if still is not None and rgb is not None:
            with replacing(still, temporary_beside(still)) as tmp:
                Image.fromarray(rgb).save(tmp, format="PNG", optimize=True)
    finally:
        if encoder is not None and encoder.poll() is None:
            encoder.kill()
        if tmp_mp4 is not None and tmp_mp4.exists():
            tmp_mp4.unlink()
    return n, shown


def _ffmpeg(path: Path, width: int, height: int, fps: float):
    cmd = [
        ffmpeg_path(),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{width}x{height}",
        "-r",
        f"{fps:g}",
        "-i",
        "-",
        "-an",
        "-vcodec",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-f",
        "mp4",
        str(path),
    ]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
