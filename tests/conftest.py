"""Fixtures: the vendored reference data (tests/data), the repository's tools/ and a quiet Warp."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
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


def tool(name: str, folder: str = "tools"):
    """The module of FOLDER/NAME.py (tools/ or benchmarks/), a script of the repository
    outside the package."""
    if f"{folder}.{name}" not in sys.modules:
        path = Path(__file__).resolve().parents[1] / folder / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"{folder}.{name}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
    return sys.modules[f"{folder}.{name}"]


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
