"""A run folder's bookkeeping: what holds a run, Hydra's metadata kept and put back, a failed start undone.

Hydra writes ``.hydra/{config,overrides,hydra}.yaml`` into the run folder before any of our code
runs (``hydra.core.utils.run_job``), also when the attempt then fails: a retry into an existing
run folder (``hydra.run.dir=<that run>``) would leave the report reading the retry's overrides.
So a run keeps a copy of its own in ``.hydra/original/`` (a folder Hydra never writes) when it
starts, and a failed attempt puts it back; a failed start into a folder that holds nothing but
what Hydra wrote for that attempt removes the folder: it leaves nothing new.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from uavvlc.config import ConfigError
from uavvlc.learn.records.claim import CLAIM_FILE

HYDRA_FILES = ("config.yaml", "hydra.yaml", "overrides.yaml")  # what Hydra writes into .hydra/
BACKUP = "original"  # .hydra/original/: the run's own copy of them
# what makes a folder hold a run (checkpoints/ counts when it holds a checkpoint file)
RUN_FILES = ("metrics.csv", "summary.json", f".hydra/{BACKUP}")


class RecordWriteError(RuntimeError):
    """A write the file system refused (full, read-only, no permission), naming the file; what was
    there before is left whole."""

    @classmethod
    def of(cls, path: str | Path, err: BaseException) -> RecordWriteError:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else f"{type(err).__name__}: {err}"
        return cls(f"could not write {path}: {' '.join(str(reason).split())[:300]}")


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``path`` through a temporary file and a rename: a reader never sees half of it (a
    refused write raises :class:`RecordWriteError`, the file as it was)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise RecordWriteError.of(path, err) from None
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~current_umask())  # as a plain open() would (mkstemp gives 0600)
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise RecordWriteError.of(path, err) from None
        raise


def current_umask() -> int:
    """The process's umask (reading it means setting it: it is set back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def read_run_files(hydra_dir: str | Path | None) -> dict[str, str]:
    """The texts of a run's Hydra metadata (``.hydra/*.yaml``)."""
    if hydra_dir is None or not Path(hydra_dir).is_dir():
        return {}
    return {path.name: path.read_text() for path in sorted(Path(hydra_dir).glob("*.yaml")) if path.is_file()}


def restore_run_files(hydra_dir: str | Path | None, files: dict[str, str]) -> None:
    """Put back a run's Hydra metadata (the report groups runs by its overrides).

    Only plain ``*.yaml`` names are written: the names come from a checkpoint, which must not
    choose where a file goes.
    """
    if hydra_dir is None or not files or not isinstance(files, dict):
        return
    Path(hydra_dir).mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        if Path(name).name == name and name.endswith(".yaml") and isinstance(text, str):
            write_text_atomic(Path(hydra_dir) / name, text)


def backup_run_files(hydra_dir: str | Path | None) -> None:
    """Keep the run's Hydra metadata, as it is now, in ``.hydra/original/`` (called when the run starts)."""
    files = read_run_files(hydra_dir)
    if not files:
        return
    backup = Path(hydra_dir) / BACKUP
    backup.mkdir(exist_ok=True)
    for name, text in files.items():
        write_text_atomic(backup / name, text)


def backed_up_run_files(hydra_dir: str | Path | None) -> dict[str, str]:
    """The run's own copy of its Hydra metadata (``{}`` when it has none)."""
    return read_run_files(Path(hydra_dir) / BACKUP) if hydra_dir is not None else {}


def run_in(folder: str | Path) -> list[str]:
    """What in ``folder`` says a run is or was there (``[]``: none; Hydra's ``.hydra/*.yaml`` and
    the job's log do not count, Hydra writes them for every attempt)."""
    folder = Path(folder)
    found = [name for name in RUN_FILES if (folder / name).exists()]
    if any((folder / "checkpoints").glob("*.pt")):
        found.append("checkpoints/*.pt")
    return found


def check_run_folder(folder: str | Path, resume: str | None) -> None:
    """Refuse to start in a folder that holds a run, unless this one resumes that run from its own checkpoint."""
    found = run_in(folder)
    if not found:
        return
    if resume and Path(resume).resolve().is_relative_to(Path(folder).resolve()):
        return  # resuming in place: the run continues where it is
    last = Path(folder) / "checkpoints" / "last.pt"
    how = (
        f"resume={resume} is not one of its checkpoints"
        if resume
        else f"continue it with resume='{last}' (and this hydra.run.dir)"
    )
    raise ConfigError(
        f"hydra.run.dir={str(folder)!r} already holds a run ({', '.join(found)}): start in another folder "
        f"(leave hydra.run.dir to its default), or {how}"
    )


def discard_failed_start(folder: str | Path, hydra_dir: str | Path | None, log_name: str) -> bool:
    """Remove ``folder`` if it holds only what Hydra wrote for this attempt (``.hydra/*.yaml`` and
    the job's ``log_name``) and this run's claim, nothing else; True when it was removed. Nothing
    else is ever removed."""
    folder = Path(folder)
    if hydra_dir is None or Path(hydra_dir).parent != folder or not folder.is_dir() or folder.is_symlink():
        return False
    hydra_dir = Path(hydra_dir)
    names = {path.name for path in folder.iterdir()}
    hydra_names = {path.name for path in hydra_dir.iterdir()} if hydra_dir.is_dir() else set()
    own = [name for name in (log_name, CLAIM_FILE) if name in names]
    files = [hydra_dir / name for name in hydra_names] + [folder / name for name in own]
    if not names <= {hydra_dir.name, log_name, CLAIM_FILE} or not hydra_names <= set(HYDRA_FILES):
        return False
    if hydra_dir.is_symlink():
        return False
    if not all(path.is_file() and not path.is_symlink() for path in files):
        return False
    try:
        for path in files:
            path.unlink()
        if hydra_dir.is_dir():
            hydra_dir.rmdir()
        folder.rmdir()  # fails (and is left) if anything appeared in it meanwhile
    except OSError:
        return False
    return True
