"""Warp start-up and device choice shared by every command, and the cards of GPU
workers: `visible_cards()` (the one place the card count comes from), `card_of_worker`
(worker i on card i mod the visible cards) and `check_card_memory` (no more workers on a
card than its free memory holds)."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

from fgrn_warp.errors import ConfigError

# What Warp's native library prints on a machine without the NVIDIA driver. It is a plain
# fprintf to stderr inside `wp.init()`, which no Warp setting (`wp.config.log_level`,
# `verbose`) reaches, so `init_warp` drops this one line and passes everything else on.
NO_DRIVER_WARNING = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"

# Device memory one GPU worker process takes on its card besides its worlds: the CUDA
# context, Warp's and MuJoCo-Warp's loaded kernels, the captured graphs and the memory
# pool's slack. AN ESTIMATE, NOT YET MEASURED: benchmarks/gpu/multigpu.sh records each
# worker's memory from nvidia-smi on a GPU machine; put its largest figure here.
GPU_WORKER_BYTES = 1 << 30  # 1 GiB
# Device memory per world (one robot of a batch) of the MuJoCo-Warp episode. Warp's own
# arrays take 55-110 KiB a world (benchmarks/world_memory.py, measured on the CPU with
# wp.ScopedMemoryTracker: the same arrays a card holds; benchmarks/results/world-memory-cpu-*.json);
# 1 MiB leaves room for the
# FGRN genome tables and scratch. To be confirmed on a GPU (`world_memory.py --device cuda:0 --run`).
GPU_WORLD_BYTES = 1 << 20  # 1 MiB


def init_warp(device: str | None = None) -> str:
    """Initialise Warp quietly and return the device to run on.

    `None` picks `cuda:0` when a GPU is present, else `cpu`. Asking for `cuda` on a
    machine without one is an error, not a silent fallback."""
    _init_quietly()
    if device is None:
        return "cuda:0" if visible_cards() else "cpu"
    if device.startswith("cuda") and not visible_cards():
        raise ConfigError(
            f"--device {device}: no CUDA card is visible (no driver, or CUDA_VISIBLE_DEVICES hides them all); "
            "use --device cpu"
        )
    try:
        return str(wp.get_device(device))
    except (RuntimeError, ValueError) as exc:
        raise ConfigError(f"unknown device {device!r}: {exc}") from None


def _init_quietly() -> None:
    wp.config.log_level = wp.LOG_WARNING  # keep stdout clean for --json output
    _init_without_driver_warning()


def visible_cards() -> int:
    """The CUDA cards this process sees (after CUDA_VISIBLE_DEVICES), 0 without a driver.
    Every count of cards comes from here (tests stub it to pretend 0, 1, 2 or 8 cards)."""
    _init_quietly()
    return wp.get_cuda_device_count() if wp.is_cuda_available() else 0


def card_of_worker(worker: int, cards: int) -> str:
    """The card of GPU worker `worker` (0, 1, …) of `cards` visible ones: cuda:(worker mod cards)."""
    if cards < 1:
        raise ValueError(f"GPU workers need at least one card, got {cards}")
    return f"cuda:{worker % cards}"


def card_free_bytes(card: str) -> int:
    """The free memory of `card` now, as Warp reads it from the driver."""
    return int(wp.get_device(card).free_memory)


def worker_bytes(worlds: int) -> int:
    """The device memory of one GPU worker process holding `worlds` worlds."""
    return GPU_WORKER_BYTES + worlds * GPU_WORLD_BYTES


def check_card_memory(devices: list[str], worlds: int, flag: str = "--workers") -> None:
    """Refuse (a ConfigError naming `flag`) more GPU workers on a card than its free
    memory holds, each worker `worlds` worlds (`worker_bytes`); `devices` names each
    worker's card. Checked before any worker starts or anything is written."""
    for card in sorted(set(devices)):
        count, free, each = devices.count(card), card_free_bytes(card), worker_bytes(worlds)
        if count * each > free:
            fit, workers = free // each, f"{count} worker{'s' if count > 1 else ''}"
            raise ConfigError(
                f"{flag}: {workers} on {card} need about {count * each / 2**30:.1f} GiB ({each / 2**30:.2f} "
                f"GiB each: a worker process and {worlds} worlds), but the card has {free / 2**30:.1f} GiB free; "
                + (
                    f"give at most {fit} workers a card (--workers {fit * len(set(devices))})"
                    if fit
                    else "free the card"
                )
            )


def _init_without_driver_warning() -> None:
    """`wp.init()` with file descriptor 2 caught: every line it writes there comes back
    on stderr except the missing-driver warning (a CPU-only machine is no error)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            lines = caught.read().decode("utf-8", "replace").splitlines(keepends=True)
            kept = "".join(line for line in lines if not line.startswith(NO_DRIVER_WARNING))
            if kept:
                sys.stderr.write(kept)
                sys.stderr.flush()


def device_description(device: str) -> str:
    """The device and, on CUDA, the card's name (for tables and manifests)."""
    d = wp.get_device(device)
    return f"{d.alias} ({d.name})" if d.is_cuda else "cpu"


def cpu_model() -> str:
    """The host CPU's name (Warp compiles its CPU kernels for it; benchmarks and
    champion files record it)."""
    import platform
    from pathlib import Path

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
