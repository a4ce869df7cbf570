"""Gzip the plain checkpoint.json of every run folder under the folders given, in place.

    python tools/compress_results.py docs/results [MORE_FOLDERS…]

fgrn_warp after 0.2.0 writes a run folder's state as checkpoint.json.gz and reads a plain
checkpoint.json of an older folder as it is (writing it gzip'd from its first save on);
this converts such folders at once, e.g. the results committed under docs/results. Each
checkpoint is read and checked first (`EvolutionState.read`: format, digest, fields),
its bytes gzip'd as they are (mtime 0, no name: the same file gives the same bytes),
read back and compared, and only then is the plain file removed; the folder's lock is
held meanwhile. The state, and so its digest and every file made from it, is unchanged.
Not part of the package: a one-off for folders kept in a repository.
"""

from __future__ import annotations

import argparse
import gzip
import sys
from pathlib import Path

from fgrn_warp.errors import FgrnError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.state import EvolutionState
from fgrn_warp.folders import hold


def compress_folder(folder: Path) -> tuple[int, int]:
    """`folder`'s checkpoint.json as checkpoint.json.gz; (bytes before, bytes after)."""
    plain = folder / rf.PLAIN_CHECKPOINT
    with hold(folder):
        state = EvolutionState.read(folder)  # refuses a damaged or foreign checkpoint before anything is written
        if rf.RunFolder(folder).checkpoint_path != plain:
            raise FgrnError(f"{folder}: holds {rf.CHECKPOINT} and {rf.PLAIN_CHECKPOINT}; remove the older by hand")
        raw = plain.read_bytes()
        rf.atomic_write_bytes(folder / rf.CHECKPOINT, gzip.compress(raw, compresslevel=9, mtime=0))
        if gzip.decompress((folder / rf.CHECKPOINT).read_bytes()) != raw:
            raise FgrnError(f"{folder / rf.CHECKPOINT}: does not read back as {plain.name}; both kept")
        plain.unlink()
        if EvolutionState.read(folder) != state:
            raise FgrnError(f"{folder}: the state read from {rf.CHECKPOINT} differs from the plain one's")
    return len(raw), (folder / rf.CHECKPOINT).stat().st_size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="run folders, or folders holding them at any depth")
    args = parser.parse_args(argv)
    found = sorted({p.parent for top in args.folders for p in top.rglob(rf.PLAIN_CHECKPOINT)})
    before = after = 0
    try:
        for folder in found:
            a, b = compress_folder(folder)
            before, after = before + a, after + b
            print(f"{folder}: {a} -> {b} bytes")
    except FgrnError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(found)} checkpoints: {before} -> {after} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
