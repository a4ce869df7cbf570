"""The folders a command writes: one lock each, and a check before any simulation that
each can be written.

`hold(folder)` takes a folder's lock (`LOCK`, an `fcntl.flock` on a file in it) for as
long as the command writes there: `evolve`, `resume`, `failure`, `reevaluate`, `report`,
`robustness` and `sensor-map` (and tools/migrate.py) each hold every folder they write. A second
writer is refused with a `RunFolderError` naming the folder and the holder's pid. The
lock is the kernel's, on an open file: a process that dies (SIGKILL included) lets go
of it, so the file a killed command leaves behind blocks nobody. One process may hold
a folder twice (a command inside a command); the outer hold lets it go.

`check_writable(folder)` writes and removes a small probe file in the folder and in
each folder under it (a full disk, a read-only folder or file system is found before
the first generation, not after it); `check_out_folder(out, flag)` says whether `--out`
is a folder or can be made. A leaf module: it imports only `fgrn_warp.errors`.
"""

from __future__ import annotations

import errno
import fcntl
import os
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from fgrn_warp.errors import ConfigError, FgrnError, RunFolderError

LOCK = ".fgrn-warp.lock"
PROBE_BYTES = 4096  # what the probe writes: enough that a full disk refuses it
_held: dict[Path, int] = {}  # the folders this process holds: how many holds each


@contextmanager
def hold(*folders: str | Path) -> Iterator[None]:
    """Hold the lock of each existing folder of `folders` (one that is not there is left
    to the command's reader, whose error names it)."""
    with ExitStack() as stack:
        for folder in dict.fromkeys(Path(f).resolve() for f in folders):
            if folder.is_dir():
                stack.enter_context(_hold(folder))
        yield


@contextmanager
def _hold(folder: Path) -> Iterator[None]:
    if folder in _held:
        _held[folder] += 1
        try:
            yield
        finally:
            _held[folder] -= 1
        return
    fd = _take(folder)
    _held[folder] = 1
    try:
        yield
    finally:
        del _held[folder]
        try:  # gone first, then unlocked: a writer that opened it meanwhile sees it gone and retries
            os.unlink(folder / LOCK)
        except OSError:
            pass
        os.close(fd)


def _take(folder: Path) -> int:
    """The open, locked lock file of `folder`, its holder's pid written in it."""
    path = folder / LOCK
    for _ in range(100):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunFolderError(f"{folder}: cannot write there ({_why(exc)}); {_advice(exc, folder)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RunFolderError(
                f"{folder}: in use by another fgrn_warp command (pid {holder}), which writes there; wait for it to "
                "end (or stop it), then run this again"
            ) from None
        if _same_file(fd, path):
            return _signed(fd, path, folder)
        os.close(fd)  # its holder removed it as it let go: take the new one
    raise RunFolderError(f"{folder}: cannot take its lock {LOCK}: it changes under us")


def _signed(fd: int, path: Path, folder: Path) -> int:
    """The lock `fd`, this process's pid written in it; a folder that cannot take even
    that (a full disk) is let go of, its lock file removed, and refused."""
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    except OSError as exc:
        os.unlink(path)
        os.close(fd)
        raise RunFolderError(f"{folder}: cannot write there ({_why(exc)}); {_advice(exc, folder)}") from None


def _holder(fd: int) -> str:
    text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    return text if text.isdigit() else "unknown"


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


# ---- can a folder be written ---------------------------------------------------------------


def check_writable(folder: str | Path, error: type[FgrnError] = RunFolderError, name: str | None = None) -> None:
    """Write and remove a probe file in `folder` and in each folder under it; an `error`
    naming `name` (default: the folder) and what to free or fix otherwise."""
    folder = Path(folder)
    for place in [folder, *sorted(p for p in folder.rglob("*") if p.is_dir())]:
        _probe(place, error, name or str(folder))


def check_out_folder(out: str | Path, flag: str = "--out") -> None:
    """`out` is a folder that can be written, or one that can be made (its nearest
    existing parent is a folder that can be written); a ConfigError naming `flag` otherwise.
    It makes nothing."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{flag} {out}: exists and is not a folder; give a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{flag} {out}: cannot be made, {parent} is a file, not a folder")
    _probe(parent, ConfigError, f"{flag} {out}")


def _probe(place: Path, error: type[FgrnError], name: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".fgrn-warp-probe-", dir=place)
    except OSError as exc:
        raise error(f"{name}: cannot write in {place} ({_why(exc)}); {_advice(exc, place)}") from None
    try:
        os.write(fd, b"\0" * PROBE_BYTES)
        os.fsync(fd)
    except OSError as exc:
        raise error(f"{name}: cannot write in {place} ({_why(exc)}); {_advice(exc, place)}") from None
    finally:
        os.close(fd)
        os.unlink(probe)


@contextmanager
def replacing(path: str | Path, tmp: str | Path | None = None) -> Iterator[Path]:
    """A temporary file beside `path` (`tmp`, default `.NAME.tmp`) for the block to write,
    moved onto `path` whole when it ends. Where the block or the move fails the temporary
    file goes and `path` stays as it was; a failed write (a full disk, a read-only folder)
    is a RunFolderError saying what to free or fix."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp") if tmp is None else Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise write_failure(exc, path) from None
    finally:
        tmp.unlink(missing_ok=True)


def write_failure(exc: OSError, path: Path, error: type[FgrnError] = RunFolderError) -> FgrnError:
    """The one-line error of a write to `path` that failed with `exc`: what to free or fix."""
    return error(f"{path}: cannot write ({_why(exc)}); {_advice(exc, path.parent)}")


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _advice(exc: OSError, place: Path) -> str:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"free space on its disk (df {place})"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"make {place} writable (or give another folder)"
    if exc.errno == errno.ENOTDIR:
        return f"a part of {place} is a file, not a folder"
    return f"fix {place}"


__all__ = ["LOCK", "check_out_folder", "check_writable", "hold", "replacing", "write_failure"]
