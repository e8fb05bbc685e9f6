"""Several seeds in one process (``train.seeds = S``): the seed as a batch dimension.

:class:`SeedBatch` is an :class:`~uavvlc.learn.experiment.Experiment` whose ``S`` seeds
(``seed .. seed + S - 1``) train independently, each as its single run would, while the work is
shared: one env of ``S B`` scenarios (seed-major, block k seed k's, with seed k's env stream:
:class:`~uavvlc.env.streams.BlockGenerator`), one stacked actor and critics of ``S`` seeds
(:mod:`uavvlc.learn.stacked`), one collector, one fused Adam over per-seed views. What a single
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

import torch
from omegaconf import OmegaConf
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn import checkpoint
from uavvlc.learn.config import RunConfig, control_split
from uavvlc.learn.envs import make_env
from uavvlc.learn.evaluation import EvaluationStopped, evaluate_seeds
from uavvlc.learn.experiment import Experiment, HeldRows
from uavvlc.learn.exploration import make_exploration
from uavvlc.learn.metrics import CsvTable
from uavvlc.learn.run_folder import write_text_atomic
from uavvlc.learn.seed_state import load_seed_loss_states, seed_loss_state, seed_optimizer_state
from uavvlc.learn.summary import run_summary
from uavvlc.learn.torchrl_adapter import collector_carrier
from uavvlc.learn.update import Updater, build_loss, summarize_seeds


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
        self._setup_exploration()
        self._setup_targets()
        self._setup_buffer()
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

    def _setup_algorithm(self) -> None:
        """Seed k's networks as its single run builds them (from torch's generator seeded k), stacked;
        seed k's stream then continues where that generator is."""
        run, singles, streams = self.run, [], []
        saved = torch.get_rng_state()
        for seed in self.seed_values:
            torch.manual_seed(seed)
            singles.append(build_loss(self.env, run.algo, run.train, self.split))
            stream = torch.Generator(device=self.env.device)
            stream.set_state(torch.get_rng_state())
            streams.append(stream)
        torch.set_rng_state(saved)
        self.streams = BlockGenerator(streams)  # what torch's global generator is to a single run
        # where draws on the device's tensors come from: these streams on CPU; on another device
        # generators of its own, seeded by the seeds (independent, not a single run's numbers)
        on_cpu = torch.device(self.env.device).type == "cpu"
        self.device_streams = self.streams if on_cpu else BlockGenerator.seeded(self.seed_values, self.env.device)
        self.template = singles[0].state_dict()  # the format of a seed's loss state
        self.actor_template = singles[0].actor_network.state_dict()  # and of its actor's
        self.loss = build_loss(
            self.env, run.algo, run.train, self.split, seeds=self.seeds, noise_generator=self.device_streams
        )
        load_seed_loss_states(self.loss, [single.state_dict() for single in singles])
        self.demonstrations = None  # refused with train.seeds > 1 (uavvlc.learn.config)
        self.updater = Updater(self.loss, run.algo, run.train, streams=self.streams, names=self.seed_values)
        getattr(self.env, "base_env", self.env).action_generator = self.device_streams  # the random first actions

    def _setup_exploration(self) -> None:
        spec = self.env.full_action_spec_unbatched
        self.noise = make_exploration(self.run.train, spec, self.anneal_frames, generator=self.device_streams)

    def _setup_buffer(self) -> None:
        size, device = self.run.train.buffer_size, self.env.device
        self.buffers = [TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=device)) for _ in self.members]
        self.buffer = self.buffers[0]  # what the collector's setup and the owed updates read: every seed's alike

    def load_state_dict(self, state: dict) -> None:
        raise checkpoint.CheckpointError("a batched run is resumed seed by seed: resume one seed's checkpoint")

    # -- checkpoints: each seed's a single run's -------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        """Seed k's checkpoint, exactly a single run's (``train.seeds=1`` in its config)."""
        member, size = self.members[k], self.run.train.num_envs
        optimizers = {
            name: seed_optimizer_state(getattr(self.updater, name).state_dict(), self.seeds, k)
            for name in ("actor_optim", "critic_optim")
        }
        pending = None if self.nstep is None else self.nstep.pending
        return {
            "loss": seed_loss_state(self.loss.state_dict(), self.template, self.seeds, k),
            "updater": optimizers | {"updates": self.updater.updates},
            "buffer": checkpoint.buffer_state(self.buffers[k]),
            "demonstrations": None,
            "nstep": None
            if self.nstep is None
            else {"pending": None if pending is None else pending.chunk(self.seeds)[k].to_dict()},
            "noise": self.noise.state_dict(),
            "progress": asdict(self.progress),
            "rows": member.table.rows,
            "held_rows": [self._seed_held_rows(held, k) for held in self.held],
            "carrier": collector_carrier(self.collector)[k * size : (k + 1) * size].to_dict(),
            "env_rng": self.env.rng.generators[k].get_state(),
            "torch_rng": self.streams.generators[k].get_state(),
            "config": OmegaConf.to_container(OmegaConf.structured(member.run)),
            "run_files": member.run_files,
        }

    def _seed_held_rows(self, held: HeldRows, k: int) -> dict:
        """Seed k's part of ``held``, as a single run holds it (its row, its actor's weights)."""
        state = held.actor_state
        own = None if state is None else seed_loss_state(state, self.actor_template, self.seeds, k)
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
    def _train_on(self, data, start: float) -> list[dict]:
        """Store one frame in each seed's buffer, run the updates they are owed; every seed's row."""
        progress = self.progress
        stored = data if self.nstep is None else self.nstep(data)
        if stored.numel():
            for buffer, part in zip(self.buffers, stored.chunk(self.seeds), strict=True):
                buffer.extend(part.select(*self.loss.in_keys).reshape(-1))
        progress.decisions += data.numel() // self.seeds
        progress.frame += 1
        due = self._due_updates()  # every seed's alike (self.buffer: seed 0's, as full as the others)
        terms = self._run_updates(self.buffers, due) if due is not None else None
        losses = [{}] * self.seeds if terms is None else summarize_seeds(terms, self.seeds, self.loss.expanded_outputs)
        self.noise.sigma.fill_(self._sigma(progress.frame))
        self.collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        return [self._row(part, own, elapsed) for part, own in zip(data.chunk(self.seeds), losses, strict=True)]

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
            learned = evaluate_seeds(self.loss.actor_network, self.final_env, seed, self.seeds, should_stop)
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
