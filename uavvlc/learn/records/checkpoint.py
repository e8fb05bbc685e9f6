"""Checkpoints: written atomically, loaded without running any code, and small.

- **Atomic**: written to a temporary file in the same folder, then renamed over the target
  (``os.replace`` is atomic on POSIX within one file system), so a reader never sees a
  half-written file; temporaries orphaned by a kill during a write are removed at the next save.
- **Safe to load**: ``torch.load(weights_only=True)``. A checkpoint holds only tensors and plain
  containers (dicts, lists, tuples, numbers, strings; tensordicts are saved as dicts); a file that
  needs anything else to load (a pickled object, a crafted file) is refused with
  :class:`CheckpointError` before any of its code could run.
- **Small**: the replay buffer is saved up to its filled length (see
  :func:`buffer_state` / :func:`load_buffer_state`).
- **Shared**: written with the permissions the umask gives a new file (``mkstemp`` alone makes
  them 0600: a colleague on a shared cluster file system could not read them).
"""

from __future__ import annotations

import os
import pickle
import shutil
import tempfile
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from uavvlc.learn.records.run_folder import RecordWriteError, current_umask


class CheckpointError(RuntimeError):
    """A checkpoint file that cannot be loaded safely, or does not fit the run."""


def save_atomic(payload: dict[str, Any], path: str | Path) -> Path:
    """Write ``payload`` to ``path`` whole or not at all; a write the file system refuses (full,
    read-only) raises :class:`RecordWriteError` naming ``path``, the checkpoint there left as it was."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for orphan in path.parent.glob(f".{path.name}.*.tmp"):  # left by a kill during an earlier write
            orphan.unlink(missing_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise RecordWriteError.of(path, err) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save(payload, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())  # what open() would have given a new file
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        # a full disk: the file's write fails (OSError), or torch's zip writer after it (RuntimeError)
        if isinstance(err, OSError | RuntimeError):
            raise RecordWriteError.of(path, err) from None
        raise
    return path


def load(path: str | Path) -> dict[str, Any]:
    """A checkpoint's payload, loaded with ``weights_only=True`` (no code runs)."""
    path = Path(path)
    if path.is_dir():
        raise CheckpointError(f"{path}: a folder, not a checkpoint file (its checkpoints are in checkpoints/*.pt)")
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as err:  # OSError: a cut zip
        raise CheckpointError(
            f"{path}: not loadable as a uavvlc checkpoint with weights_only=True (tensors and plain "
            f"containers only; a file that needs code to load is refused): {type(err).__name__}: {one_line(err)}"
        ) from None
    if not isinstance(payload, dict) or "config" not in payload:
        raise CheckpointError(f"{path}: not a uavvlc checkpoint (no run config in it)")
    return payload


def copy_atomic(source: Path, target: Path) -> Path:
    """A copy of the checkpoint ``source`` at ``target``, whole or not at all (as :func:`save_atomic`)."""
    tmp = target.parent / f".{target.name}.copy.tmp"
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise RecordWriteError.of(target, err) from None
    return target


def buffer_state(buffer) -> dict[str, Any]:
    """The replay buffer's contents up to its filled length (the whole storage once it is full)."""
    filled, capacity = len(buffer), buffer.storage.max_size
    if filled >= capacity:  # wrapped around: the order in storage and the cursor both matter
        return {"full": buffer.state_dict()}
    data = buffer.storage[:filled].clone().to_dict() if filled else None  # a copy: a view saves it all
    return {"filled": data, "length": filled}


def load_buffer_state(buffer, state: dict[str, Any]) -> None:
    """Restore :func:`buffer_state` into an empty buffer of the same capacity."""
    if "full" in state:
        buffer.load_state_dict(state["full"])
    elif state["length"]:
        data = TensorDict(state["filled"], batch_size=[state["length"]])
        buffer.extend(data.exclude("index"))  # written in order: the same slots and cursor


def one_line(err: BaseException, limit: int = 400) -> str:
    """An exception's message on one line (omegaconf's and torch's span several), cut at ``limit``."""
    text = "; ".join(line.strip() for line in str(err).splitlines() if line.strip())
    return text if len(text) <= limit else text[: limit - 3] + "..."
