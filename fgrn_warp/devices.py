"""Warp start-up and device choice shared by every command."""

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


def init_warp(device: str | None = None) -> str:
    """Initialise Warp quietly and return the device to run on.

    `None` picks `cuda:0` when a GPU is present, else `cpu`. Asking for `cuda` on a
    machine without one is an error, not a silent fallback."""
    wp.config.log_level = wp.LOG_WARNING  # keep stdout clean for --json output
    _init_without_driver_warning()
    if device is None:
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise ConfigError(f"device {device!r} was asked for but no CUDA device is available; use --device cpu")
    try:
        return str(wp.get_device(device))
    except (RuntimeError, ValueError) as exc:
        raise ConfigError(f"unknown device {device!r}: {exc}") from None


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
