"""The seeds of a run, and every per-seed slice the loop takes, in one place.

A run's :class:`Members` are its seeds (``train.seeds``; one for a single run), each a
:class:`SeedRun` with its single run's config, folder, metric table and Hydra files. The env holds
``S`` seed-major blocks of ``train.num_envs`` scenarios, and everything the loop keeps per seed is a
block of something batched: a frame's rows, the collector's carried step, the env's random
stream, the held-out scenarios of the evaluations. This object cuts them, so the loop
(:class:`~uavvlc.learn.run.experiment.Experiment`) reads the same for one seed or several.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.config import RunConfig
from uavvlc.learn.records.metrics import CsvTable
from uavvlc.learn.records.summary import batch_summary


@dataclass
class SeedRun:
    """One member of a run (one seed): its single run's config, run folder, metric table and Hydra files."""

    run: RunConfig
    out: Path
    table: CsvTable | None
    run_files: dict
    last_verified: Path | None = None  # its newest checkpoint whose weights were finite


class Members:
    """The seeds of one run (see the module docstring); ``num_envs``: each seed's scenarios."""

    def __init__(self, members: list[SeedRun], num_envs: int):
        self.members, self.num_envs = list(members), int(num_envs)

    def __len__(self) -> int:
        return len(self.members)

    def __iter__(self) -> Iterator[SeedRun]:
        return iter(self.members)

    def __getitem__(self, k: int) -> SeedRun:
        return self.members[k]

    @property
    def seeds(self) -> list[int]:
        return [member.run.seed for member in self.members]

    @property
    def tables(self) -> list[CsvTable]:
        return [member.table for member in self.members]

    # -- what the envs are built from ------------------------------------------------------------
    def training_seed(self) -> int | list[int]:
        """The training env's seed: one run's, or each block's (seed k's scenarios from seed k's stream)."""
        return self.seeds[0] if len(self) == 1 else self.seeds

    def held_out_seed(self, eval_seed: int) -> int | list[int]:
        """The evaluations' seed: every seed's policy on the same held-out scenarios (each block from it)."""
        return eval_seed if len(self) == 1 else [eval_seed] * len(self)

    def reference_env(self, final_env, make_one):
        """The references' scenarios, the final evaluation's (one block): that env itself for one
        seed, else ``make_one()``."""
        return final_env if len(self) == 1 else make_one()

    # -- per-seed slices -------------------------------------------------------------------------
    def blocks(self, data: TensorDictBase) -> list[TensorDictBase]:
        """A frame's seed-major batch, seed by seed."""
        return list(data.chunk(len(self)))

    def carrier(self, carrier: TensorDictBase, k: int) -> TensorDictBase:
        """Seed k's part of the collector's carried step."""
        return carrier[k * self.num_envs : (k + 1) * self.num_envs]

    @staticmethod
    def env_generator(env, k: int) -> torch.Generator:
        """Seed k's stream of the env (a batched env's generator k; a single env's one)."""
        rng = env.rng
        return rng.generators[k] if isinstance(rng, BlockGenerator) else rng

    def summary(self, summaries: list[dict]) -> dict:
        """What a run returns: a single run's summary, or the batch's (each seed's and their mean)."""
        return summaries[0] if len(self) == 1 else batch_summary(summaries, self.seeds)

    # -- what a stop tells the user --------------------------------------------------------------
    def stopped_in_training(self, stopped_by: str, path: Path, out: Path) -> str:
        """The line that says where the stopped run's checkpoint is and how to continue it."""
        if len(self) > 1:
            resume = "\"resume='<seed folder>/checkpoints/last.pt'\" \"hydra.run.dir='<seed folder>'\""
            return (
                f"\n{stopped_by} received: every seed's checkpoint written to <seed folder>/checkpoints/"
                f"last.pt under {out}; continue a seed as a single run with python -m uavvlc.train {resume}"
            )
        return (
            f"\n{stopped_by} received: checkpoint written to {path}; continue it with "
            f"python -m uavvlc.train \"resume='{path}'\" (the run's config comes from the checkpoint; "
            "add \"hydra.run.dir='<this run folder>'\" to continue in the same folder)"
        )

    def stopped_in_final_evaluation(self, stopped_by: str, final: Path, out: Path) -> str:
        """The line that says a stop during the final evaluation left training whole."""
        if len(self) > 1:
            return f"\n{stopped_by} received during the final evaluation: every seed's final.pt is whole"
        return (
            f"\n{stopped_by} received during the final evaluation: training is complete and {final} "
            f'is whole; evaluate it with python -m uavvlc.evaluate "policy=checkpoint:{final}", or redo '
            f"the final evaluation with python -m uavvlc.train \"resume='{final}'\" \"hydra.run.dir='{out}'\""
        )
