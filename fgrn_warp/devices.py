"""Warp start-up and device choice shared by every command."""

from __future__ import annotations

import warp as wp


class DeviceError(RuntimeError):
    """A device that was asked for and is not there."""


def init_warp(device: str | None = None) -> str:
    """Initialise Warp quietly and return the device to run on.

    `None` picks `cuda:0` when a GPU is present, else `cpu`. Asking for `cuda` on a
    machine without one is an error, not a silent fallback."""
    wp.config.log_level = wp.LOG_WARNING  # keep stdout clean for --json output
    wp.init()
    if device is None:
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise DeviceError(f"device {device!r} was asked for but no CUDA device is available; use --device cpu")
    try:
        return str(wp.get_device(device))
    except (RuntimeError, ValueError) as exc:
        raise DeviceError(f"unknown device {device!r}: {exc}") from None


def device_description(device: str) -> str:
    """The device and, on CUDA, the card's name (for tables and manifests)."""
    d = wp.get_device(device)
    return f"{d.alias} ({d.name})" if d.is_cuda else "cpu"
