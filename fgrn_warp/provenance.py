"""What a record says of the code and the machine that made it: the versions of the
packages that matter, the fgrn_warp checkout's commit, the platform. The run folder's
manifest and sessions (fgrn_warp.evo.run_folder), the champions' records and
`fgrn-warp --version` read it."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata, resources
from pathlib import Path

PACKAGES = ("fgrn_warp", "numpy", "warp-lang", "newton", "mujoco", "mujoco-warp", "pyyaml", "matplotlib", "rich")


def package_versions() -> dict[str, str | None]:
    """Python's version and each of PACKAGES' (None where one is not installed): what the
    manifest records and `fgrn-warp --version` prints. fgrn_warp's is the imported code's."""
    import fgrn_warp

    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = fgrn_warp.__version__ if name == "fgrn_warp" else metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def provenance() -> dict:
    """What the manifest records of the code and machine that made a run folder."""
    return {"packages": package_versions(), "git": git_commit(), "platform": platform.platform()}


def git_commit() -> dict:
    """The commit of the fgrn_warp checkout and whether it had uncommitted changes; none
    for a package installed from a wheel (its folder is no checkout's top-level package)."""
    package = Path(str(resources.files("fgrn_warp"))).resolve()  # in a checkout or in site-packages

    def git(*args):
        return subprocess.run(["git", *args], cwd=package, capture_output=True, text=True, timeout=10)

    try:
        queries = ("rev-parse --show-toplevel", "rev-parse HEAD", "status --porcelain --untracked-files=no")
        top, commit, status = (git(*query.split()) for query in queries)
    except (OSError, subprocess.TimeoutExpired):
        commit = None
    if commit is None or commit.returncode != 0 or Path(top.stdout.strip()).resolve() != package.parent:
        # A copy of the tree without .git (the GPU machine): the commit it was copied from, if given;
        # an installed wheel inside some other repository (a venv in a checkout) is not that repository's.
        return {"commit": os.environ.get("FGRN_WARP_GIT_COMMIT"), "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}
