"""Start-up: no CUDA-driver warning on a machine without a GPU, real messages kept."""

import os
import subprocess
import sys

import pytest

from fgrn_warp import devices

RUN = [sys.executable, "-m", "fgrn_warp"]
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize(
    "command",
    [
        ["raster", "0", "0", "1"],
        ["trace", "assets/champions/two_wheeler.json", "--inputs", "1,0,1", "--ticks", "2", "--device", "cpu"],
        ["robot", "show", "two_wheeler"],
    ],
)
def test_commands_say_nothing_about_cuda(command):
    out = subprocess.run(RUN + command, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    assert devices.NO_DRIVER_WARNING not in out.stderr
    assert "CUDA driver" not in out.stdout + out.stderr


def test_other_start_up_messages_still_reach_stderr(monkeypatch, capfd):
    def noisy_init():  # what the native library does: write to file descriptor 2
        os.write(2, (devices.NO_DRIVER_WARNING + ". GPU execution will not be available.\n").encode())
        os.write(2, b"Warp CUDA error: something real\n")

    monkeypatch.setattr(devices.wp, "init", noisy_init)
    devices._init_without_driver_warning()
    err = capfd.readouterr().err
    assert devices.NO_DRIVER_WARNING not in err
    assert "Warp CUDA error: something real" in err


def test_a_failing_init_restores_stderr(monkeypatch, capfd):
    def broken_init():
        os.write(2, b"Warp CUDA error: broken\n")
        raise RuntimeError("Warp initialization failed")

    monkeypatch.setattr(devices.wp, "init", broken_init)
    with pytest.raises(RuntimeError, match="initialization failed"):
        devices._init_without_driver_warning()
    os.write(2, b"after\n")
    err = capfd.readouterr().err
    assert "Warp CUDA error: broken" in err and "after" in err
