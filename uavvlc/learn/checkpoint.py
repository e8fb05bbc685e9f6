"""Atomic checkpoints: write to a temporary file in the same folder, then rename over the target.

A reader never sees a half-written file: ``os.replace`` is atomic on POSIX within one file system.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch


def save_atomic(payload: dict[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save(payload, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"resume={str(path)!r}: no such checkpoint file")
    return torch.load(path, map_location="cpu", weights_only=False)


def load_policy_and_loss(path: str | Path, device: str = "cpu"):
    """The trained loss module of a checkpoint (actor and critics), with its run config."""
    from uavvlc.env import UavVlcEnv
    from uavvlc.learn.run_config import to_run_config
    from uavvlc.learn.update import build_loss

    saved = load(path)
    run = to_run_config(saved["config"])
    env = UavVlcEnv(run.scenario, batch_size=1, device=device, seed=0)
    loss = build_loss(env, run.algo, run.train)
    loss.load_state_dict(saved["loss"])
    return loss, run


def load_policy(path: str | Path, device: str = "cpu"):
    """The trained deterministic actor of a checkpoint, with the run config it was trained under."""
    loss, run = load_policy_and_loss(path, device)
    return loss.actor_network, run
