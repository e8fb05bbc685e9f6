"""A run folder held by one process at a time: an exclusive lock on its claim file.

Two runs started together into one folder would both pass a check of what the folder holds
(check-then-act). So a run first takes an exclusive, non-blocking ``flock`` on ``.claim`` in its
folder (created if need be, never removed while in use): one process gets it, the other is
refused at once, before it writes anything. The kernel drops the lock when its process ends,
however it ends (a kill too), so a folder is never left claimed by a run that is gone. The
``.claim`` file is opened again after the lock is taken, and the lock is retried if the file was
replaced meanwhile (a failed start removes its folder, claim and all). Within one process a
claim is re-entrant (``uavvlc.train``'s Hydra callback, then its training, hold the same one).
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from uavvlc.config import ConfigError

CLAIM_FILE = ".claim"  # in a run folder: locked while a run uses the folder
# a claimed folder's real path -> its claim file's descriptor, and whether the claim made the folder
_held: dict[str, tuple[int, bool]] = {}


class FolderInUse(ConfigError):
    """Another process holds the run folder."""


def unwritable(key: str, folder: Path, err: OSError) -> ConfigError:
    """The one-line error of an output folder this process cannot create or write in."""
    what = "a file stands there" if folder.is_file() else err.strerror or type(err).__name__
    where = f" ({err.filename})" if err.filename and str(err.filename) != str(folder) else ""
    return ConfigError(
        f"{key}={str(folder)!r}: cannot write there: {what}{where}; choose a folder this user can write "
        f"(leave {key} to its default, or set it elsewhere)"
    )


def claim(folder: str | Path, key: str = "hydra.run.dir") -> bool:
    """Hold ``folder`` (made if missing) for this process; True when this call took it (False: held
    already here). A ConfigError names ``key``: :class:`FolderInUse` when another process holds it,
    else the folder cannot be written."""
    folder = Path(folder)
    real = os.path.realpath(folder)
    if real in _held:
        return False
    path, made = folder / CLAIM_FILE, not folder.is_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for _ in range(3):  # the file replaced between the open and the lock: again
            fd = _locked(path, key, folder)
            if _same_file(fd, path):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                _held[real] = (fd, made)
                return True
            os.close(fd)
    except OSError as err:
        raise unwritable(key, folder, err) from None
    raise FolderInUse(f"{key}={str(folder)!r}: another run is starting in it now; start in another folder")


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except FileNotFoundError:  # removed meanwhile (a failed start's folder going)
        return False


def _locked(path: Path, key: str, folder: Path) -> int:
    """``path`` opened and locked (exclusive); FolderInUse naming its holder if another has it."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip()
        os.close(fd)
        raise FolderInUse(
            f"{key}={str(folder)!r} is in use by another run (process {holder or '?'}, which holds {path}): "
            f"start in another folder (leave {key} to its default)"
        ) from None
    return fd


def release(folder: str | Path) -> None:
    """Let ``folder`` go (nothing when this process does not hold it); a folder the claim made that
    holds nothing but the claim goes with it (a start refused after its claim leaves nothing)."""
    fd, made = _held.pop(os.path.realpath(folder), (None, False))
    if fd is None:
        return
    try:
        if made and [path.name for path in Path(folder).iterdir()] == [CLAIM_FILE]:
            (Path(folder) / CLAIM_FILE).unlink()
            Path(folder).rmdir()
    except OSError:
        pass  # gone already, or something appeared in it: left
    finally:
        os.close(fd)


@contextmanager
def claimed(folder: str | Path, key: str = "hydra.run.dir"):
    """A context in which ``take()`` (the value it gives) claims ``folder``; at its end the claim is
    let go if ``take()`` took it (not one held already, by Hydra's callback)."""
    took = []

    def take() -> None:
        if claim(folder, key):
            took.append(folder)

    try:
        yield take
    finally:
        if took:
            release(folder)
