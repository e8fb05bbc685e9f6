"""Several seeds in one process (``train.seeds = S``): the seed as a batch dimension.

:class:`SeedBatch` is an :class:`~uavvlc.learn.run.experiment.Experiment` whose ``S`` seeds
(``seed .. seed + S - 1``) train independently, each as its single run would, while the work is
shared: one env of ``S B`` scenarios (seed-major, block k seed k's, with seed k's env stream:
:class:`~uavvlc.env.streams.BlockGenerator`), one stacked actor and critics of ``S`` seeds
(:mod:`uavvlc.learn.networks.stacked`), one collector, one fused Adam over per-seed views. What a single
run draws from torch's global generator (its initial weights, the random first actions, the
exploration noise, the replay's batches, TD3's target smoothing) seed k draws from its own stream,
started where its single run's global generator is after building its networks. Each seed has its
own replay buffer, metric table, evaluations, ``summary.json`` and checkpoints in its own run
folder, each checkpoint a single run's (resumable as one, with ``train.seeds=1``).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from omegaconf import OmegaConf

from uavvlc.learn.config import RunConfig, control_split
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.evaluation.episodes import EvaluationStopped, evaluate_seeds
from uavvlc.learn.records import checkpoint
from uavvlc.learn.records.metrics import CsvTable
from uavvlc.learn.records.run_folder import write_text_atomic
from uavvlc.learn.records.summary import run_summary
from uavvlc.learn.run.experiment import Experiment, HeldRows
from uavvlc.learn.run.torchrl_adapter import collector_carrier


@dataclass
class SeedRun:
    """One seed's own part: its single run's config, run folder, metric table and Hydra files."""

    run: RunConfig
    out: Path
    table: CsvTable
    run_files: dict
    last_verified: Path | None = None  # its newest checkpoint whose weights were finite


class SeedBatch(Experiment):
    """``S`` independent runs trained as one batch; see the module docstring."""

    def __init__(self, runs: list[RunConfig], outs: list[Path], stop_after_frames=None, run_files=None, signals=None):
        files = run_files or [{} for _ in runs]
        self.members = [
            SeedRun(run, Path(out), CsvTable(Path(out) / "metrics.csv"), dict(own))
            for run, out, own in zip(runs, outs, files, strict=True)
        ]
        self.seeds = len(runs)
        self.run = runs[0]  # the seeds' configs differ in their seed only
        self.out = Path(outs[0]).parent  # the batch's folder (Hydra's run folder)
        self.run_files = {}
        self._setup_schedule(stop_after_frames)  # every seed's alike
        self._setup_task()
        self._setup_algorithm()
        self._setup_run_state(signals)

    @property
    def seed_values(self) -> list[int]:
        return [member.run.seed for member in self.members]

    # -- setup ---------------------------------------------------------------------------------
    def _setup_task(self) -> None:
        run, hp, seeds = self.run, self.run.train, self.seeds
        self.split = control_split(run.control, run.scenario)
        self.env = make_env(run, seeds * hp.num_envs, seed=self.seed_values)
        # every seed's policy on the same held-out scenarios: S blocks, each from eval_seed
        self.eval_env = make_env(run, seeds * hp.eval_envs, seed=[hp.eval_seed] * seeds)
        self.final_env = make_env(run, seeds * hp.final_eval_envs, seed=[hp.eval_seed] * seeds)
        self.reference_env = make_env(run, hp.final_eval_envs, seed=hp.eval_seed)  # the references: once

    def load_state_dict(self, state: dict) -> None:
        raise checkpoint.CheckpointError("a batched run is resumed seed by seed: resume one seed's checkpoint")

    # -- checkpoints: each seed's a single run's -------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        """Seed k's checkpoint, exactly a single run's (``train.seeds=1`` in its config)."""
        member, size = self.members[k], self.run.train.num_envs
        return {
            **self.algorithm.seed_state_dict(k),
            "progress": asdict(self.progress),
            "rows": member.table.rows,
            "held_rows": [self._seed_held_rows(held, k) for held in self.held],
            "carrier": collector_carrier(self.collector)[k * size : (k + 1) * size].to_dict(),
            "env_rng": self.env.rng.generators[k].get_state(),
            "torch_rng": self.algorithm.streams.generators[k].get_state(),
            "config": OmegaConf.to_container(OmegaConf.structured(member.run)),
            "run_files": member.run_files,
        }

    def _seed_held_rows(self, held: HeldRows, k: int) -> dict:
        """Seed k's part of ``held``, as a single run holds it (its row, its actor's weights)."""
        state = held.actor_state
        own = None if state is None else self.algorithm.seed_actor_state(state, k)
        return HeldRows(held.frame, [held.rows[k]], own).state_dict()

    def save(self, name: str) -> Path:
        """Every seed's checkpoint ``name`` in its run folder (after checking the weights are finite);
        returns where a single run would have it in the batch's folder (its name: each seed's)."""
        self._check_weights("before writing a checkpoint")
        for k, member in enumerate(self.members):
            member.last_verified = checkpoint.save_atomic(self.seed_state_dict(k), member.out / "checkpoints" / name)
        self.last_verified = self.members[0].last_verified
        return self.out / "checkpoints" / name

    def _keep_last_good(self) -> str:
        """Every seed's ``last_good.pt`` from its newest checkpoint whose weights were finite."""
        notes = []
        for member in self.members:
            self.out, self.last_verified = member.out, member.last_verified
            notes.append(super()._keep_last_good())
        self.out = self.members[0].out.parent
        return "; ".join(dict.fromkeys(notes))

    # -- the loop ------------------------------------------------------------------------------
    def _tables(self) -> list[CsvTable]:
        return [member.table for member in self.members]

    def _checkpoint_or_stop(self) -> bool:
        if not self._stops():
            return False
        self.save("last.pt")
        resume = "\"resume='<seed folder>/checkpoints/last.pt'\" \"hydra.run.dir='<seed folder>'\""
        print(
            f"\n{self.stopped_by} received: every seed's checkpoint written to <seed folder>/checkpoints/last.pt "
            f"under {self.out}; continue a seed as a single run with python -m uavvlc.train {resume}"
        )
        return True

    # -- the end -------------------------------------------------------------------------------
    def _final_evaluations(self, final: Path) -> list[dict]:
        """Every seed's final evaluation, beside the references (the same for every seed: once)."""
        if self.stopped_by:
            return []

        def should_stop() -> bool:
            return self.signals.stop_requested

        seed = self.run.train.eval_seed
        try:
            learned = evaluate_seeds(self.algorithm.actor, self.final_env, seed, self.seeds, should_stop)
            references = self._reference_evaluations(should_stop)
            return [{"final": result} | references for result in learned]
        except EvaluationStopped:
            self.stopped_by = self.signals.received
        print(f"\n{self.stopped_by} received during the final evaluation: every seed's final.pt is whole")
        return []

    def _write_summary(self, evaluations, final: Path | None, error: str | None = None) -> dict:
        """Every seed's ``summary.json``; returns the batch's: each seed's, and their mean final evaluation."""
        self._write_held_rows(wait=True)  # rows still held (an error between checkpoints)
        elapsed = time.perf_counter() - self.start if self.start is not None else 0.0
        timing = {"elapsed_s": elapsed, "update_time_s": self.update_time}
        summaries = []
        for k, member in enumerate(self.members):
            own = self._own_checkpoint(member, final)
            summary = run_summary(
                member.table.rows, evaluations[k] if evaluations else {}, own, timing, self.stopped_by, error
            )
            member.out.mkdir(parents=True, exist_ok=True)
            write_text_atomic(member.out / "summary.json", json.dumps(summary, indent=2))
            summaries.append(summary)
        return batch_summary(summaries, self.seed_values)

    @staticmethod
    def _own_checkpoint(member: SeedRun, final: Path | None) -> Path | None:
        """The seed's checkpoint of the one named ``final``; after non-finite numbers its last good one."""
        if final is not None:
            return member.out / "checkpoints" / final.name
        good = member.out / "checkpoints" / "last_good.pt"
        return good if good.is_file() else None


def batch_summary(summaries: list[dict], seeds: list[int]) -> dict:
    """The batch's result: its ``seeds``, every seed's summary (``runs``) and the mean over the seeds
    of their final evaluations (``final_eval``, None unless every seed has one), how the batch ended
    (the seeds' own)."""
    finals = [summary["final_eval"] for summary in summaries]
    mean = None
    if all(finals):
        keys = [key for key in finals[0] if all(isinstance(f.get(key), int | float) for f in finals)]
        mean = {key: sum(f[key] for f in finals) / len(finals) for key in keys}
    first = summaries[0]
    return {
        "seeds": list(seeds),
        "runs": summaries,
        "final_eval": mean,
        "stopped_by": first["stopped_by"],
        "error": first["error"],
    }
