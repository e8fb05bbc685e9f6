"""One training run (SPEC 8): an :class:`Experiment` built from a run config, then :meth:`fit`.

The loop reads top to bottom: collect one frame (K decisions of every scenario), store it,
update, log the frame's row, evaluate every ``eval_every_decisions``, checkpoint, and honour a
signal; at the end, the whole-episode evaluation of the learned policy and of the references
([D14]) and ``summary.json``. The parts are built by small ``_setup_*`` methods (as BenchMARL's
``Experiment``); :meth:`state_dict` is the checkpoint and :meth:`load_state_dict` the resume.

Seeds (``train.seeds = S``, :meth:`Experiment.of_seeds`) are a dimension of the one loop, not a
second one: the run's :attr:`members` are its seeds (one for a single run), each with its single
run's config, folder, metric table and checkpoints; the env holds ``S`` blocks of scenarios
(seed k's from seed k's stream, :class:`~uavvlc.env.streams.BlockGenerator`), the algorithm
stacks the seeds in its networks and keeps a replay per seed, and every row, evaluation,
checkpoint and summary is written per member. Seed k's checkpoint is exactly a single run's
(resumable as one); a single run is a run of one member, bit for bit what it was before seeds.
"""

from __future__ import annotations

import copy
import json
import shutil
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.collectors import Collector

from uavvlc.learn.algorithms import NonFiniteLoss, make_algorithm
from uavvlc.learn.config import RunConfig, control_split, run_frames
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.designs.jump_start import JumpStart
from uavvlc.learn.evaluation.episodes import EvaluationStopped, evaluate, evaluate_seeds
from uavvlc.learn.evaluation.references import reference_evaluations
from uavvlc.learn.evaluation.worker import (
    EvaluationWorker,
    Unfinished,
    available_cores,
    no_room,
    periodic_evaluation,
)
from uavvlc.learn.records import checkpoint
from uavvlc.learn.records.dashboard import ProgressBar, close_dashboard, make_dashboard
from uavvlc.learn.records.metrics import CsvTable, env_metrics
from uavvlc.learn.records.run_folder import RecordWriteError, write_text_atomic
from uavvlc.learn.records.summary import batch_summary, run_summary
from uavvlc.learn.run.guards import NonFiniteWeights, StopSignals, non_finite
from uavvlc.learn.run.torchrl_adapter import collector_carrier, restore_collector_carrier


@dataclass
class Progress:
    """The run's counters (a checkpoint's ``progress``)."""

    frame: int = 0
    decisions: int = 0
    updates: int = 0
    owed_updates: float = 0.0  # fractional updates carried to the next frame


@dataclass
class SeedRun:
    """One member of a run (one seed): its single run's config, run folder, metric table and Hydra files."""

    run: RunConfig
    out: Path
    table: CsvTable | None
    run_files: dict
    last_verified: Path | None = None  # its newest checkpoint whose weights were finite


@dataclass
class HeldRows:
    """A frame's metrics rows (one per seed) held back until its periodic evaluation is in (and
    every earlier frame's): a checkpoint holds them as they are, to be finished on resume."""

    frame: int
    rows: list[dict]
    actor_state: dict | None = None  # the actor's weights at the frame: its evaluation is pending

    def state_dict(self) -> dict:
        return asdict(self)


# what a checkpoint must hold for a resume (load_state_dict), beside its algorithm's entries
CHECKPOINT_KEYS = ("progress", "rows", "carrier", "env_rng", "torch_rng")


class Experiment:
    """Env, algorithm (networks, loss, exploration, buffer: :mod:`uavvlc.learn.algorithms`),
    collector and logging of one run."""

    def __init__(
        self,
        run: RunConfig,
        output_dir: str | Path,
        stop_after_frames: int | None = None,
        run_files: dict[str, str] | None = None,
        signals: StopSignals | None = None,
        members: list[SeedRun] | None = None,
    ):
        self.run, self.out = run, Path(output_dir)
        # the run's seeds; a single run's Hydra metadata (.hydra/*) is kept in its checkpoints
        self.members = members or [SeedRun(run, self.out, CsvTable(self.out / "metrics.csv"), dict(run_files or {}))]
        self.seeds = len(self.members)
        self._setup_schedule(stop_after_frames)
        torch.manual_seed(run.seed)
        self._setup_task()
        self._setup_algorithm()
        self._setup_run_state(signals)

    @classmethod
    def of_seeds(
        cls, runs: list[RunConfig], outs: list[Path], stop_after_frames=None, run_files=None, signals=None
    ) -> Experiment:
        """``S`` single runs (``runs``: alike but for their seeds, ``seed .. seed + S - 1``) trained as
        one batch, seed k into ``outs[k]``; the batch's folder is their parent (Hydra's run folder)."""
        files = run_files or [{} for _ in runs]
        members = [
            SeedRun(run, Path(out), CsvTable(Path(out) / "metrics.csv"), dict(own))
            for run, out, own in zip(runs, outs, files, strict=True)
        ]
        return cls(runs[0], Path(outs[0]).parent, stop_after_frames, signals=signals, members=members)

    @property
    def table(self) -> CsvTable:
        """A single run's metric table (its one member's)."""
        return self.members[0].table

    @property
    def run_files(self) -> dict:
        return self.members[0].run_files

    # -- setup ---------------------------------------------------------------------------------
    def _setup_schedule(self, stop_after_frames: int | None) -> None:
        """Threads, the frames, the exploration's annealing, the counters (one seed's)."""
        run, hp = self.run, self.run.train
        self.stop_after_frames = stop_after_frames  # acts like a SIGTERM after that many frames (tests)
        if hp.threads:
            torch.set_num_threads(hp.threads)
        self.decisions_per_frame = hp.num_envs * run.scenario.decisions_per_frame  # one collector batch
        self.total_frames = run_frames(run)
        self.anneal_frames = max(1, int(hp.exploration_anneal_fraction * self.total_frames))
        self.progress = Progress()

    def _setup_run_state(self, signals: StopSignals | None) -> None:
        self.signals = signals or StopSignals()  # uavvlc.train's, entered before the run is set up
        self.stopped_by: str | None = None  # a signal's name, or stop_after_frames
        self.update_time = 0.0
        self.start: float | None = None  # when the training loop started (perf_counter)
        self.resume_state: dict | None = None  # a checkpoint to continue from (load_state_dict)
        self.last_verified: Path | None = None  # the newest checkpoint whose weights were finite (seed 0's)
        self.evaluation_worker: EvaluationWorker | None = None  # while fit() runs, with train.evaluation_worker
        self.held: list[HeldRows] = []  # rows not yet written, their evaluations in the worker
        self.dashboard = self.bar = None  # while the loop runs
        self.snapshot_actor = None  # a copy of the actor, for a held evaluation computed here

    def _setup_task(self) -> None:
        """The envs: training's (seed k's block from seed k's stream), and every seed's policy on the
        same held-out scenarios (``S`` blocks, each from ``eval_seed``); the references' once."""
        run, hp, seeds = self.run, self.run.train, self.seeds
        # under partial control [D15] each env is wrapped by HeuristicControl (the agents' part only)
        self.split = control_split(run.control, run.scenario)
        held_out = hp.eval_seed if seeds == 1 else [hp.eval_seed] * seeds
        self.env = make_env(run, seeds * hp.num_envs, seed=run.seed if seeds == 1 else self.seed_values)
        self.eval_env = make_env(run, seeds * hp.eval_envs, seed=held_out)
        self.final_env = make_env(run, seeds * hp.final_eval_envs, seed=held_out)
        # the references' scenarios: the final evaluation's (one block)
        self.reference_env = self.final_env if seeds == 1 else make_env(run, hp.final_eval_envs, seed=hp.eval_seed)

    @property
    def seed_values(self) -> list[int]:
        return [member.run.seed for member in self.members]

    def _setup_algorithm(self) -> None:
        """The run's algorithm: its networks, loss, optimizers, exploration and buffers (a batched
        run's seeds stacked in them)."""
        seeds = self.seed_values if self.seeds > 1 else None
        self.algorithm = make_algorithm(self.run, self.env, self.anneal_frames, seeds)
        # jump-start [SPEC 8b]: the heuristic guides each training episode's first frames (collection only)
        self.jump_start = None
        if self.run.design.jump_start:
            policy = self.algorithm.collection_policy()
            self.jump_start = JumpStart(policy, self.env, self.split, self.run.design, self.seeds)

    def _setup_collector(self) -> None:
        remaining = max(1, self.total_frames - self.progress.frame)
        per_batch = self.seeds * self.decisions_per_frame  # the collector counts every seed's decisions
        random_decisions = max(0, self.algorithm.random_decisions() - self.progress.decisions)
        self.collector = Collector(
            self.env,
            self.algorithm.collection_policy() if self.jump_start is None else self.jump_start,
            frames_per_batch=per_batch,
            total_frames=remaining * per_batch,
            init_random_frames=self.seeds * random_decisions,
            postproc=AgentDone.from_env(self.env),  # the per-agent episode end the critics' targets read
            auto_register_policy_transforms=False,
        )

    # -- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """A single run's checkpoint (a batched run's: :meth:`seed_state_dict` of each seed)."""
        return self.seed_state_dict(0)

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's checkpoint, exactly a single run's (``train.seeds=1`` in its config)."""
        member, single, size = self.members[k], self.seeds == 1, self.run.train.num_envs
        carrier = collector_carrier(self.collector)
        return {
            **(self.algorithm.state_dict() if single else self.algorithm.seed_state_dict(k)),
            **({} if self.jump_start is None else {"jump_start": self.jump_start.stage_state(None if single else k)}),
            "progress": asdict(self.progress),
            "rows": member.table.rows,
            "held_rows": [self._seed_held_rows(held, k) for held in self.held],
            "carrier": (carrier if single else carrier[k * size : (k + 1) * size]).to_dict(),
            "env_rng": (self.env.rng if single else self.env.rng.generators[k]).get_state(),
            "torch_rng": torch.get_rng_state() if single else self.algorithm.streams.generators[k].get_state(),
            "config": OmegaConf.to_container(OmegaConf.structured(member.run)),
            "run_files": member.run_files,
        }

    def _seed_held_rows(self, held: HeldRows, k: int) -> dict:
        """Seed k's part of ``held``, as a single run holds it (its row, its actor's weights)."""
        state = held.actor_state
        own = state if state is None or self.seeds == 1 else self.algorithm.seed_actor_state(state, k)
        return HeldRows(held.frame, [held.rows[k]], own).state_dict()

    def load_state_dict(self, state: dict) -> None:
        """Continue exactly where ``state`` was taken (call before :meth:`fit`); a checkpoint that
        lacks a part or does not fit this run raises :class:`~uavvlc.learn.records.checkpoint.CheckpointError`
        here, before anything is written. A batched run is resumed seed by seed, each as a single run."""
        if self.seeds > 1:
            raise checkpoint.CheckpointError("a batched run is resumed seed by seed: resume one seed's checkpoint")
        required = [*self.algorithm.required_keys(), *(["jump_start"] if self.jump_start is not None else [])]
        needed = [key for key in (*required, *CHECKPOINT_KEYS) if key not in state]
        if needed:
            raise checkpoint.CheckpointError(f"not a whole uavvlc checkpoint: it has no {', '.join(needed)}")
        try:
            self.algorithm.load_state_dict(state)
            if self.jump_start is not None:
                self.jump_start.load_stage_state(state["jump_start"])
            self.progress = Progress(**state["progress"])
            self.members[0].table = CsvTable(self.out / "metrics.csv", state["rows"])  # written when fit starts
            self.held = [HeldRows(**held) for held in state.get("held_rows", [])]  # finished in fit
            TensorDict(state["carrier"], batch_size=self.env.batch_size)  # read by fit: checked now
        except (RuntimeError, KeyError, ValueError, TypeError, IndexError, AttributeError) as err:
            raise checkpoint.CheckpointError(
                f"the checkpoint does not fit this run's networks or buffers: {type(err).__name__}: "
                f"{checkpoint.one_line(err)}"
            ) from None
        files = state.get("run_files")
        if isinstance(files, dict) and files:
            self.members[0].run_files = dict(files)
        self.resume_state = state

    def save(self, name: str) -> Path:
        """Write every seed's checkpoint ``name`` in its run folder, after checking the weights are
        finite (a poisoned one is never written); returns where a single run has it in the run's
        folder (a batched run's: the name each seed's has in its own)."""
        self._check_weights("before writing a checkpoint")
        for k, member in enumerate(self.members):
            member.last_verified = checkpoint.save_atomic(self.seed_state_dict(k), member.out / "checkpoints" / name)
        self.last_verified = self.members[0].last_verified
        return self.out / "checkpoints" / name

    def _check_weights(self, when: str) -> None:
        bad = non_finite(self.algorithm.named_weights())
        if not bad:
            return
        kept = self._keep_last_good()
        raise NonFiniteWeights(f"non-finite weights {when} (after update {self.algorithm.updates}): {bad[:5]}; {kept}")

    def _keep_last_good(self) -> str:
        """Every seed's ``last_good.pt`` from its newest checkpoint whose weights were finite (if any)."""
        notes = []
        for member in self.members:
            target = member.out / "checkpoints" / "last_good.pt"
            if member.last_verified is None or not member.last_verified.is_file():
                notes.append("no checkpoint with finite weights was written before")
                continue
            if member.last_verified != target:
                shutil.copyfile(member.last_verified, target)
            notes.append(f"the last state with finite weights is in {target}")
        return "; ".join(dict.fromkeys(notes))

    # -- the loop ------------------------------------------------------------------------------
    def fit(self) -> dict:
        """Train to ``train.total_decisions``; returns the summary (also written as summary.json).

        Every end writes ``summary.json`` saying how the run ended: done; stopped by a signal
        (``stopped_by``; in training with ``last.pt``, in the final evaluation with ``final.pt``
        whole and ``final_eval`` null; a second signal exits at once with the last checkpoint
        written); non-finite numbers, a write the disk refused or any other error (``error``,
        then re-raised; a refused write's message also names the last whole checkpoint, and
        summary.json if it could not be written either).
        """
        # the handlers stay through the final evaluation: SLURM's warning can land there too;
        # the evaluations are computed beside training from the start (train.evaluation_worker)
        with self.signals, self._evaluations_beside_training():
            try:
                final = self._train()
                evaluations = self._final_evaluations(final)
            except (NonFiniteLoss, NonFiniteWeights) as err:
                good = self.out / "checkpoints" / "last_good.pt"
                self._failure_summary(str(err), good if good.is_file() else None)
                raise
            except RecordWriteError as err:
                kept = f"{err}; the last whole checkpoint: {self.last_verified or 'none was written'}"
                raise RecordWriteError(self._failure_summary(kept, self.last_verified)) from None
            except Exception as err:  # a bug: the summary names it, the traceback follows
                self._failure_summary(f"{type(err).__name__}: {checkpoint.one_line(err)}", self.last_verified)
                raise
            except SystemExit:  # the second signal: out at once, the summary saying so
                if self.signals.second is None:
                    raise
                self.stopped_by = f"{self.signals.received}, then {self.signals.second}"
                print(f"\n{self.stopped_by}: exited at once; the last checkpoint written: {self.last_verified}")
                self._write_summary([], self.last_verified)
                raise
        return self._write_summary(evaluations, final)

    @contextmanager
    def _evaluations_beside_training(self):
        """The worker computing the evaluations while the run trains (without it, or without a core
        for it: computed here)."""
        why_not = no_room(torch.get_num_threads(), available_cores())
        if why_not is not None and self.run.train.evaluation_worker:
            print(f"{why_not}: the run computes its evaluations itself")
        if not self.run.train.evaluation_worker or why_not is not None:
            yield
            return
        try:
            with EvaluationWorker(self.run, self.seeds) as self.evaluation_worker:
                for held in self.held:  # a resumed checkpoint's pending evaluations
                    if held.actor_state is not None:
                        self.evaluation_worker.submit(held.frame, held.actor_state)
                yield
        finally:
            self.evaluation_worker = None

    def _reference_evaluations(self, should_stop) -> dict:
        """The references (heuristic, ceiling, random): the worker's, else computed here."""
        if self.evaluation_worker is not None:
            try:
                return self.evaluation_worker.reference_results(should_stop)
            except Unfinished:
                pass
        return reference_evaluations(self.reference_env, self.split, self.run.train.eval_seed, should_stop)

    def _train(self) -> Path:
        """The loop, to the end or a stop; returns the checkpoint it leaves (final.pt or last.pt)."""
        if self.resume_state is None:
            self.algorithm.collect_demonstrations()
        self._setup_collector()
        self._resume_streams()
        remaining = self.total_frames - self.progress.frame
        self.dashboard = make_dashboard(self.run, self.out)
        self.bar = ProgressBar(self.run.progress, remaining)
        self.start = start = time.perf_counter()
        try:
            for data in self.collector if remaining > 0 else []:
                self._log(self._train_on(data, start))
                if self._checkpoint_or_stop():
                    return self.out / "checkpoints" / "last.pt"
            return self.save("final.pt")
        finally:
            self.collector.shutdown()
            close_dashboard(self.dashboard, self.run.logger.backend)
            self.bar.close()
            self.dashboard = self.bar = None

    def _write_summary(self, evaluations: list[dict], final: Path | None, error: str | None = None) -> dict:
        """Every seed's ``summary.json`` (whole or not at all); returns a single run's, or the batch's
        (each seed's, and their mean final evaluation)."""
        self._write_held_rows(wait=True)  # rows still held (an error between checkpoints)
        elapsed = time.perf_counter() - self.start if self.start is not None else 0.0
        timing = {"elapsed_s": elapsed, "update_time_s": self.update_time}
        summaries = []
        for k, member in enumerate(self.members):
            own = evaluations[k] if evaluations else {}
            summary = run_summary(member.table.rows, own, own_checkpoint(member, final), timing, self.stopped_by, error)
            member.out.mkdir(parents=True, exist_ok=True)
            write_text_atomic(member.out / "summary.json", json.dumps(summary, indent=2))
            summaries.append(summary)
        return summaries[0] if self.seeds == 1 else batch_summary(summaries, self.seed_values)

    def _failure_summary(self, error: str, kept: Path | None) -> str:
        """The summaries of a run that ``error`` ended (``kept``: the checkpoint it leaves); returns
        ``error``, with what could not be written when the disk refused the summary too."""
        try:
            self._write_held_rows(wait=True)
        except Exception as err:  # noqa: BLE001 (the rows are lost, not the summary)
            self.held.clear()
            error = error if isinstance(err, RecordWriteError) and str(err) in error else f"{error}; {err}"
        try:
            self._write_summary([], kept, error=error)
        except RecordWriteError as err:
            return f"{error}; {err}"
        return error

    def _resume_streams(self) -> None:
        """After a resume: the metric rows, the collector's carried step and the random streams."""
        resume = self.resume_state
        if resume is None:
            return
        self.table.rewrite()
        carrier = TensorDict(resume["carrier"], batch_size=self.env.batch_size)
        restore_collector_carrier(self.collector, carrier)
        self.env.rng.set_state(resume["env_rng"])
        torch.set_rng_state(resume["torch_rng"])

    def _train_on(self, data, start: float) -> list[dict]:
        """Store one frame, run the updates it is owed, and return its metrics rows (one per seed)."""
        progress, algorithm = self.progress, self.algorithm
        algorithm.extend(algorithm.process_batch(data))  # n-step windows: n - 1 steps late
        progress.decisions += data.numel() // self.seeds
        progress.frame += 1
        due = algorithm.due_updates(progress, self.decisions_per_frame)
        terms = self._run_updates(due) if due is not None else None
        losses = [{} for _ in range(self.seeds)] if terms is None else algorithm.summarize(terms)
        algorithm.frame_done(progress.frame)
        self.collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        return [self._row(part, own, elapsed) for part, own in zip(data.chunk(self.seeds), losses, strict=True)]

    def _row(self, data, losses: dict[str, float], elapsed: float) -> dict:
        """One frame's metrics row of the scenarios ``data`` (one seed's) and its last update's losses."""
        progress = self.progress
        row = {"frame": progress.frame, "decisions": progress.decisions, "updates": progress.updates}
        row |= env_metrics(data, "train/") | {f"train/{k}": v for k, v in losses.items()}
        row |= {"decisions_per_s": progress.decisions / elapsed, "updates_per_s": progress.updates / elapsed}
        row |= self.algorithm.frame_metrics()
        return row

    def _run_updates(self, due: int):
        """``due`` updates of the algorithm; the last one's outputs (None: none was done)."""
        tic = time.perf_counter()
        algorithm = self.algorithm
        try:
            terms, done = algorithm.update(due, should_stop=lambda: self.signals.stop_requested)
        except NonFiniteLoss as err:
            self.progress.updates = algorithm.updates  # the parameters are those before the bad update
            raise NonFiniteLoss(f"{err}: stopped; {self._last_good_after_bad_loss()}") from None
        self.progress.owed_updates += due - done  # stopped by a signal: the rest is still owed
        self.progress.updates = algorithm.updates
        self._check_weights("after this frame's updates")
        self.update_time += time.perf_counter() - tic
        return terms

    def _last_good_after_bad_loss(self) -> str:
        """The loss was checked before its step: the weights are finite unless an earlier step broke them."""
        if not non_finite(self.algorithm.named_weights()):
            return f"last good state in {self.save('last_good.pt')}"
        return self._keep_last_good()

    # -- rows and periodic evaluations ------------------------------------------------------------
    def _tables(self) -> list[CsvTable]:
        """The metric tables, one per seed."""
        return [member.table for member in self.members]

    def _log(self, rows: list[dict]) -> None:
        """A frame's rows (one per seed): their episode means, their periodic evaluation (here, or
        sent to the worker: the rows are then held until it is in), written in frame order."""
        for k, (table, row) in enumerate(zip(self._tables(), rows, strict=True)):
            self._episode_means(table.rows + [held.rows[k] for held in self.held], row)
        if self.jump_start is not None:  # the guide's frames this episode, and its curriculum's next stage
            for row, frames in zip(rows, self.jump_start.frames_now(), strict=True):
                row["jump_start_frames"] = frames
            if "episode/reward" in rows[0]:
                self.jump_start.episode_done([row["episode/reward"] for row in rows])
        held = HeldRows(self.progress.frame, rows)
        if self._evaluates(held.frame):
            if self.evaluation_worker is None:
                self._fill_evaluation(
                    held, periodic_evaluation(self.algorithm.actor, self.eval_env, self.run, self.seeds)
                )
            else:
                held.actor_state = {k: v.detach().clone() for k, v in self.algorithm.actor.state_dict().items()}
                self.evaluation_worker.submit(held.frame, held.actor_state)
        self.held.append(held)
        if self.bar is not None:
            self.bar.update(rows[0])  # the frame is done: the bar moves now, the rows follow
        self._write_held_rows(wait=False)

    @staticmethod
    def _fill_evaluation(held: HeldRows, results: list[dict]) -> None:
        for row, result in zip(held.rows, results, strict=True):
            row |= {f"eval/{k}": v for k, v in result.items()}
        held.actor_state = None

    def _write_held_rows(self, wait: bool) -> None:
        """Write the held rows whose evaluations are in, in order; ``wait``: all of them (the run's
        end, done or stopped), waiting for the worker or computing them here."""
        while self.held:
            held = self.held[0]
            if held.actor_state is not None:
                results = self._held_evaluation(held, wait)
                if results is None:
                    return
                self._fill_evaluation(held, results)
            self.held.pop(0)
            for table, row in zip(self._tables(), held.rows, strict=True):
                table.append(row)
            if self.dashboard is not None:
                self.dashboard.log_metrics({k: v for k, v in held.rows[0].items() if k != "frame"}, step=held.frame)

    def _held_evaluation(self, held: HeldRows, wait: bool) -> list[dict] | None:
        """The periodic evaluation of ``held``: the worker's (None: not yet, and not ``wait``), or,
        when the worker cannot deliver, computed here from the actor's weights at that frame."""
        if self.evaluation_worker is not None:
            try:
                return self.evaluation_worker.policy(held.frame, wait)
            except Unfinished:
                pass
        if self.snapshot_actor is None:
            self.snapshot_actor = copy.deepcopy(self.algorithm.actor)
        self.snapshot_actor.load_state_dict(held.actor_state)
        return periodic_evaluation(self.snapshot_actor, self.eval_env, self.run, self.seeds)

    def _episode_means(self, rows: list[dict], row: dict) -> None:
        """At an episode's last frame, ``row`` gains the episode's means (``rows``: the frames before)."""
        frames_per_episode = self.run.scenario.frames_per_episode
        if self.progress.frame % frames_per_episode == 0:  # an episode ended: its means
            episode = rows[max(0, len(rows) - frames_per_episode + 1) :] + [row]
            for key in [k for k in row if k.startswith("train/")]:
                values = [r[key] for r in episode if key in r]
                row[f"episode/{key[6:]}"] = sum(values) / len(values)

    def _evaluates(self, frame: int) -> bool:
        """Whether a periodic evaluation follows ``frame``."""
        return self._reaches(frame, self.run.train.eval_every_decisions) or frame == self.total_frames

    def _reaches(self, frame: int, every: int) -> bool:
        """Whether ``frame``'s decisions reach a multiple of ``every`` (decisions summed over the scenarios)."""
        return frame * self.decisions_per_frame // every > (frame - 1) * self.decisions_per_frame // every

    def _stops(self) -> bool:
        """A periodic checkpoint when due; whether the run stops here (a signal, or stop_after_frames)."""
        if self._reaches(self.progress.frame, self.run.train.checkpoint_every_decisions):
            self.save("last.pt")
        if self.signals.stop_requested:
            self.stopped_by = self.signals.received
        elif self.stop_after_frames is not None and self.progress.frame >= self.stop_after_frames:
            self.stopped_by = "stop_after_frames"
        return bool(self.stopped_by)

    def _checkpoint_or_stop(self) -> bool:
        if not self._stops():
            return False
        path = self.save("last.pt")
        if self.seeds > 1:
            resume = "\"resume='<seed folder>/checkpoints/last.pt'\" \"hydra.run.dir='<seed folder>'\""
            print(
                f"\n{self.stopped_by} received: every seed's checkpoint written to <seed folder>/checkpoints/"
                f"last.pt under {self.out}; continue a seed as a single run with python -m uavvlc.train {resume}"
            )
            return True
        print(
            f"\n{self.stopped_by} received: checkpoint written to {path}; continue it with "
            f"python -m uavvlc.train \"resume='{path}'\" (the run's config comes from the checkpoint; "
            "add \"hydra.run.dir='<this run folder>'\" to continue in the same folder)"
        )
        return True

    def _final_evaluations(self, final: Path) -> list[dict]:
        """[D14] on ``final_eval_envs`` held-out scenarios, per seed: the learned policy beside the
        references (heuristic, ceiling [D17], random on the agents' part; the same for every seed:
        once). A signal stops it at its next step: no evaluation then (``final_eval`` null), the
        training and ``final.pt`` are whole."""
        if self.stopped_by:
            return []
        env, seed, actor = self.final_env, self.run.train.eval_seed, self.algorithm.actor

        def should_stop() -> bool:
            return self.signals.stop_requested

        try:
            if self.seeds == 1:
                learned = [evaluate(actor, env, seed, should_stop)]
            else:
                learned = evaluate_seeds(actor, env, seed, self.seeds, should_stop)
            references = self._reference_evaluations(should_stop)
            return [{"final": result} | references for result in learned]
        except EvaluationStopped:
            self.stopped_by = self.signals.received
        if self.seeds > 1:
            print(f"\n{self.stopped_by} received during the final evaluation: every seed's final.pt is whole")
            return []
        print(
            f"\n{self.stopped_by} received during the final evaluation: training is complete and {final} "
            f'is whole; evaluate it with python -m uavvlc.evaluate "policy=checkpoint:{final}", or redo '
            f"the final evaluation with python -m uavvlc.train \"resume='{final}'\" \"hydra.run.dir='{self.out}'\""
        )
        return []


def own_checkpoint(member: SeedRun, final: Path | None) -> Path | None:
    """The seed's checkpoint of the one named ``final``; after non-finite numbers (None) its last good one."""
    if final is not None:
        return member.out / "checkpoints" / final.name
    good = member.out / "checkpoints" / "last_good.pt"
    return good if good.is_file() else None
