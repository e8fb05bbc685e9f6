"""A trained policy from a checkpoint file: its run's algorithm rebuilt from the checkpoint's own
config, the trained weights loaded into it (no code in the file runs: ``records.checkpoint.load``)."""

from __future__ import annotations

from pathlib import Path

from uavvlc.learn.algorithms import Algorithm, make_algorithm
from uavvlc.learn.compose import checkpoint_run_config
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.records.checkpoint import CheckpointError, load, one_line


def load_trained(path: str | Path, device: str = "cpu") -> tuple[Algorithm, object]:
    """The trained algorithm of a checkpoint (its loss module: actor and critics), with its run config."""
    saved = load(path)
    run = checkpoint_run_config(saved, path)
    env = make_env(run, batch_size=1, seed=0, device=device)
    algorithm = make_algorithm(run, env, anneal_frames=1)
    if not isinstance(saved.get("loss"), dict):
        raise CheckpointError(f"{path}: not a uavvlc checkpoint (no network weights in it)")
    try:
        algorithm.loss.load_state_dict(saved["loss"])
    except (RuntimeError, KeyError, ValueError, TypeError) as err:
        raise CheckpointError(f"{path}: its weights do not fit its own config's networks: {one_line(err)}") from None
    return algorithm, run


def load_policy(path: str | Path, device: str = "cpu"):
    """The trained actor of a checkpoint (deterministic under ``ExplorationType.DETERMINISTIC``),
    with the run config it was trained under."""
    algorithm, run = load_trained(path, device)
    return algorithm.actor, run
