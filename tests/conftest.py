"""Fixtures: the vendored reference data (tests/data) and a quiet Warp."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

# Conformance vectors and robot reference data, vendored with the tests (tests/data/README.md).
DATA = Path(__file__).resolve().parent / "data"


def data_json(relative: str):
    """A reference data file of tests/data; a missing one fails the test (never a skip)."""
    path = DATA / relative
    if not path.exists():
        pytest.fail(f"reference data {path} is missing from the checkout")
    return json.loads(path.read_text())


@pytest.fixture(scope="session")
def warp_cpu():
    from fgrn_warp.devices import init_warp

    return init_warp("cpu")


def cuda_devices() -> list[str]:
    import warp as wp

    from fgrn_warp.devices import init_warp

    init_warp("cpu")
    if wp.is_cuda_available():
        return ["cuda:0"]
    if os.environ.get("FGRN_REQUIRE_CUDA") == "1":  # on a GPU machine: no CUDA is a failure, not a skip
        raise RuntimeError("FGRN_REQUIRE_CUDA=1 but Warp finds no CUDA device")
    return []
