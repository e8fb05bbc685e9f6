"""The run folders of a batched run (``train.seeds = S``): one per seed, each a single run's.

Under the batch's folder (Hydra's run or job folder) seed k's run lives in ``seed<k>/``: its
``config.yaml`` (its own seed, ``train.seeds=1``), its ``.hydra/`` (the batch's, with its own seed
and without ``train.seeds``: the report groups it with separate runs of that seed), its
``metrics.csv``, ``summary.json`` and checkpoints. ``batch.json`` in the batch's folder names
them (the report reads the seed folders as the batch's jobs).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import yaml
from omegaconf import OmegaConf

from uavvlc.learn.config import RunConfig
from uavvlc.learn.records.run_folder import check_run_folder, restore_run_files, write_text_atomic

BATCH_FILE = "batch.json"  # in a batched run's folder: its seed folders


def seed_folder_name(seed: int) -> str:
    return f"seed{seed}"


def seed_runs(run: RunConfig) -> list[RunConfig]:
    """The single runs a batched ``run`` trains: seeds ``seed .. seed + S - 1``, each ``train.seeds=1``."""
    one = replace(run.train, seeds=1)
    return [replace(run, seed=run.seed + k, train=one) for k in range(run.train.seeds)]


def seed_folders(out: Path, runs: list[RunConfig]) -> list[Path]:
    """Each seed's run folder under the batch's ``out``, refused (before any work) if it holds a run."""
    folders = [Path(out) / seed_folder_name(run.seed) for run in runs]
    for folder in folders:
        check_run_folder(folder, None)
    return folders


def seed_run_files(files: dict[str, str], seed: int) -> dict[str, str]:
    """The batch's Hydra metadata as seed ``seed``'s single run's: its own seed, no ``train.seeds``."""
    own = dict(files)
    if "overrides.yaml" in own:
        overrides = yaml.safe_load(own["overrides.yaml"]) or []
        kept = [o for o in overrides if str(o).lstrip("+~").split("=")[0] not in ("seed", "train.seeds")]
        own["overrides.yaml"] = yaml.safe_dump([*kept, f"seed={seed}"], default_flow_style=False)
    if "config.yaml" in own:
        config = OmegaConf.create(own["config.yaml"])
        config.seed = seed
        if "train" in config and "seeds" in config.train:
            config.train.seeds = 1
        own["config.yaml"] = OmegaConf.to_yaml(config)
    return own


def write_seed_folders(out: Path, members) -> None:
    """Every seed's ``config.yaml`` and ``.hydra/``, and the batch's ``batch.json`` (when the run starts)."""
    for member in members:
        member.out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(member.out / "config.yaml", OmegaConf.to_yaml(OmegaConf.structured(member.run)))
        restore_run_files(member.out / ".hydra", member.run_files)
    names = [member.out.name for member in members]
    seeds = [member.run.seed for member in members]
    write_text_atomic(Path(out) / BATCH_FILE, json.dumps({"seeds": seeds, "runs": names}, indent=2))


def batch_runs(folder: Path) -> list[Path] | None:
    """The seed folders of the batched run in ``folder`` (None: ``folder`` holds no batched run)."""
    path = Path(folder) / BATCH_FILE
    if not path.is_file():
        return None
    try:
        names = json.loads(path.read_text())["runs"]
    except (ValueError, KeyError, TypeError):
        return None
    return [Path(folder) / str(name) for name in names if Path(str(name)).name == str(name)]
