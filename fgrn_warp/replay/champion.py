"""The champion's media at the end of `evolve`: the best genome of the run folder (the
run-NN/best.json with the highest velocity) replayed once on the CPU under the folder's
config, drawn as a gait diagram, an FGRN picture and a GIF beside the results."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fgrn_warp.evo.listeners import Listener

CHAMPION_FILES = ("champion-gait.png", "champion-fgrn.png", "champion.gif")


class ChampionMedia(Listener):
    """Listener (fgrn_warp.evo.listeners): the champion's media once the run is done."""

    def finished(self, evolution) -> None:
        evaluator = evolution.evaluator
        if evaluator is not None:
            write_champion_media(evolution.folder, getattr(evaluator, "local", evaluator))


def write_champion_media(folder: str | Path, evaluator=None, device: str = "cpu", quiet: bool = False) -> list[Path]:
    """Write CHAMPION_FILES into the run folder and return their paths.

    Skipped (returns []) when `evaluator` is given and is not the physics evaluator
    (`fgrn_warp.sim.episode.EpisodeEvaluator`): a synthetic landscape has no robot to
    show. Never raises: a failure is a warning on stderr and the files written so far,
    so the run folder's results are never lost to a picture."""
    if evaluator is not None:
        try:
            from fgrn_warp.sim.episode import EpisodeEvaluator
        except ImportError:
            return []
        if not isinstance(evaluator, EpisodeEvaluator):
            return []
    folder = Path(folder)
    written: list[Path] = []
    start = time.perf_counter()
    try:
        from fgrn_warp.replay.animation import write_animation
        from fgrn_warp.replay.fgrn_picture import write_fgrn_picture
        from fgrn_warp.replay.gait import write_gait
        from fgrn_warp.replay.record import record, replay_source

        replay = record(replay_source(folder), device=device)
        gait, fgrn, gif = (folder / name for name in CHAMPION_FILES)
        written.append(write_gait(replay, gait))
        written.append(write_fgrn_picture(replay, fgrn))
        write_animation(replay, gif=gif)
        written.append(gif)
    except Exception as exc:  # noqa: BLE001 - media are extras; the results are already on disk
        print(f"warning: champion media for {folder} not written ({type(exc).__name__}: {exc})", file=sys.stderr)
        return written
    if not quiet:
        print(
            f"champion ({replay.source.label}, {replay.velocity:.4f} m/s replayed on {replay.device}): "
            f"{', '.join(p.name for p in written)} in {time.perf_counter() - start:.1f} s"
        )
    return written
