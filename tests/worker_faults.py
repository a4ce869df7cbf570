"""Slice functions for the worker-failure tests (importable by spawned workers)."""

import os


def die(spec, genomes, failed, options):
    os._exit(3)  # a worker killed mid-batch (out of memory, a segfault in a native library)


def fail(spec, genomes, failed, options):
    raise ValueError("a worker's evaluation failed on purpose")


def hang(spec, genomes, failed, options):
    import time
    from pathlib import Path

    Path(genomes).joinpath(str(os.getpid())).touch()  # here: the folder that says "running"
    time.sleep(3600)  # a slice that is still running when the run is stopped
