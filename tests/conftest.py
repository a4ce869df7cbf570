"""Shared fixtures: the spec's data folder and a quiet Warp."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

# The shared folder sits beside the checkout (../shared); FGRN_SHARED overrides it.
SHARED = Path(os.environ.get("FGRN_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def shared_json(relative: str):
    path = SHARED / relative
    if not path.exists():
        pytest.skip(f"reference data {path} not found (set FGRN_SHARED)")
    return json.loads(path.read_text())


@pytest.fixture(scope="session")
def warp_cpu():
    from fgrn_warp.devices import init_warp

    return init_warp("cpu")


def cuda_devices() -> list[str]:
    import warp as wp

    from fgrn_warp.devices import init_warp

    init_warp("cpu")
    return ["cuda:0"] if wp.is_cuda_available() else []
