"""One training run (SPEC 8): an :class:`Experiment` built from a run config, then :meth:`fit`.

The loop reads top to bottom: collect one frame (K decisions of every scenario), store it, update,
log the frame's row, evaluate every ``eval_every_decisions``, checkpoint, and honour a signal; at
the end, the whole-episode evaluation of the learned policy and of the references ([D14]) and
``summary.json``. The parts are built by small ``_setup_*`` methods (as BenchMARL's
``Experiment``); :meth:`state_dict` is the checkpoint and :meth:`load_state_dict` the resume.

What is learned and how is the algorithm's (:mod:`uavvlc.learn.algorithms`, reached through its
seam only) and its training loop's (:mod:`uavvlc.learn.run.loops`: off- or on-policy, owning the
data and the updates). Seeds (``train.seeds = S``, :meth:`Experiment.of_seeds`) are a dimension
of the one loop, not a second one: the run's :attr:`members` (:class:`~uavvlc.learn.run.members.Members`)
are its seeds, one for a single run, and cut every per-seed slice; every row, evaluation,
checkpoint and summary is written per member. Seed k's checkpoint is exactly a single run's
(resumable as one); a single run is a run of one member.
"""

from __future__ import annotations

import json
import shutil
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from uavvlc.learn.algorithms import NonFiniteLoss, make_algorithm
from uavvlc.learn.config import RunConfig, control_split, run_frames
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.designs.jump_start import JumpStart
from uavvlc.learn.evaluation.episodes import EvaluationStopped, evaluate_seeds
from uavvlc.learn.evaluation.progress import FinalProgress
from uavvlc.learn.evaluation.reference_cache import cached_references, store_references
from uavvlc.learn.evaluation.references import reference_evaluations
from uavvlc.learn.evaluation.worker import EvaluationWorker, Unfinished, available_cores, no_room
from uavvlc.learn.records import checkpoint
from uavvlc.learn.records.dashboard import Dashboards, ProgressBar
from uavvlc.learn.records.metrics import CsvTable, env_metrics
from uavvlc.learn.records.run_folder import RecordWriteError, write_text_atomic
from uavvlc.learn.records.summary import run_summary
from uavvlc.learn.run.guards import NonFiniteWeights, StopSignals, non_finite
from uavvlc.learn.run.loops import make_loop
from uavvlc.learn.run.members import Members, SeedRun
from uavvlc.learn.run.rows import FrameRows
from uavvlc.learn.run.torchrl_adapter import collector_carrier, restore_collector_carrier
from uavvlc.policies import REFERENCE_POLICIES


@dataclass
class Progress:
    """The run's counters (a checkpoint's ``progress``)."""

    frame: int = 0
    decisions: int = 0
    updates: int = 0
    owed_updates: float = 0.0  # fractional updates carried to the next frame
    update_time_s: float = 0.0  # seconds spent in updates, over the run's every part (a resume goes on counting)


# what a checkpoint must hold for a resume (load_state_dict), beside its algorithm's and loop's entries
CHECKPOINT_KEYS = ("progress", "rows", "carrier", "env_rng", "torch_rng")


class Experiment:
    """Env, algorithm (networks, loss, exploration), its training loop (data, updates), collector and
    logging of one run."""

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
        own = members or [SeedRun(run, self.out, CsvTable(self.out / "metrics.csv"), dict(run_files or {}))]
        self.members = Members(own, run.train.num_envs)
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
        """A single run's metric table (its first member's)."""
        return self.members[0].table

    @property
    def run_files(self) -> dict:
        return self.members[0].run_files

    @property
    def seed_values(self) -> list[int]:
        return self.members.seeds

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

    def _setup_task(self) -> None:
        """The envs: training's (seed k's block from seed k's stream), and every seed's policy on the
        same held-out scenarios (each block from ``eval_seed``); the references' once."""
        run, hp, members = self.run, self.run.train, self.members
        # under partial control [D15] each env is wrapped by HeuristicControl (the agents' part only)
        self.split = control_split(run.control, run.scenario)
        held_out = members.held_out_seed(hp.eval_seed)
        self.env = make_env(run, self.seeds * hp.num_envs, seed=members.training_seed())
        self.eval_env = make_env(run, self.seeds * hp.eval_envs, seed=held_out)
        self.final_env = make_env(run, self.seeds * hp.final_eval_envs, seed=held_out)
        self.reference_env = members.reference_env(
            self.final_env, lambda: make_env(run, hp.final_eval_envs, seed=hp.eval_seed)
        )

    def _setup_algorithm(self) -> None:
        """The run's algorithm (its networks, loss and exploration, the seeds stacked in them) and the
        loop that trains it (its data and updates)."""
        self.algorithm = make_algorithm(self.run, self.env, self.anneal_frames, self.seed_values)
        self.loop = make_loop(self.algorithm, self.env)
        # jump-start [SPEC 8b]: the heuristic guides each training episode's first frames (collection only)
        self.jump_start = None
        if self.run.design.jump_start:
            policy = self.algorithm.collection_policy()
            self.jump_start = JumpStart(policy, self.env, self.split, self.run.design, self.seeds)

    def _setup_run_state(self, signals: StopSignals | None) -> None:
        self.signals = signals or StopSignals()  # uavvlc.train's, entered before the run is set up
        self.stopped_by: str | None = None  # a signal's name, or stop_after_frames
        self.start: float | None = None  # when the training loop started (perf_counter)
        self.resume_state: dict | None = None  # a checkpoint to continue from (load_state_dict)
        self.last_verified: Path | None = None  # the newest checkpoint whose weights were finite (seed 0's)
        self.rows = FrameRows(self.run, self.members, self.eval_env, self.algorithm.actor)
        self.evaluations: list[dict] = []  # the final evaluation's, once made (a second signal's summary keeps it)
        self.bar = None  # while the loop runs

    def _setup_collector(self) -> None:
        remaining = max(1, self.total_frames - self.progress.frame)
        per_batch = self.seeds * self.decisions_per_frame  # the collector counts every seed's decisions
        random_decisions = max(0, self.loop.random_decisions - self.progress.decisions)
        self.collector = self.loop.make_collector(
            self.algorithm.collection_policy() if self.jump_start is None else self.jump_start,
            frames_per_batch=per_batch,
            total_frames=remaining * per_batch,
            init_random_frames=self.seeds * random_decisions,
            postproc=AgentDone.from_env(self.env),  # the per-agent episode end the critics' targets read
        )

    # -- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """A single run's checkpoint (a batched run's: :meth:`seed_state_dict` of each seed)."""
        return self.seed_state_dict(0)

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's checkpoint, exactly a single run's (``train.seeds=1`` in its config)."""
        member, members, algorithm = self.members[k], self.members, self.algorithm
        return {
            **algorithm.seed_state_dict(k),
            **self.loop.seed_state_dict(k),
            **({} if self.jump_start is None else {"jump_start": self.jump_start.stage_state(k)}),
            "progress": asdict(self.progress),
            "rows": member.table.rows,
            "held_rows": self.rows.seed_state(k, algorithm.seed_actor_state),
            "carrier": members.carrier(collector_carrier(self.collector), k).to_dict(),
            "env_rng": members.env_generator(self.env, k).get_state(),
            "torch_rng": algorithm.streams.generators[k].get_state(),
            "config": OmegaConf.to_container(OmegaConf.structured(member.run)),
            "run_files": member.run_files,
        }

    def load_state_dict(self, state: dict) -> None:
        """Continue exactly where ``state`` was taken (call before :meth:`fit`): a single run's
        checkpoint (a batched run resumes seed by seed, each as a single run; ``train.seeds=1`` with
        ``resume=``). A checkpoint that lacks a part or does not fit this run raises
        :class:`~uavvlc.learn.records.checkpoint.CheckpointError` here, before anything is written."""
        required = [*self.algorithm.required_keys(), *self.loop.required_keys()]
        required += ["jump_start"] if self.jump_start is not None else []
        needed = [key for key in (*required, *CHECKPOINT_KEYS) if key not in state]
        if needed:
            raise checkpoint.CheckpointError(f"not a whole uavvlc checkpoint: it has no {', '.join(needed)}")
        try:
            self.algorithm.load_state_dict(state)
            self.loop.load_state_dict(state)
            if self.jump_start is not None:
                self.jump_start.load_stage_state(state["jump_start"])
            self.progress = Progress(**state["progress"])
            self.members[0].table = CsvTable(self.out / "metrics.csv", state["rows"])  # written when fit starts
            self.rows.load(state.get("held_rows", []))  # finished in fit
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

    def _keep_periodic(self) -> None:
        """``train.checkpoint_keep`` > 0: the periodic checkpoint just written also as
        ``frame_<F>.pt`` in each seed's folder, the newest ``checkpoint_keep`` of them kept."""
        keep = self.run.train.checkpoint_keep
        if keep == 0:
            return
        for member in self.members:
            folder = member.out / "checkpoints"
            kept = folder / f"frame_{self.progress.frame:07d}.pt"
            checkpoint.copy_atomic(folder / "last.pt", kept)
            for old in sorted(folder.glob("frame_*.pt"))[:-keep]:
                old.unlink(missing_ok=True)

    def _check_weights(self, when: str) -> None:
        bad = non_finite(self.algorithm.named_weights())
        if not bad:
            return
        kept = self._keep_last_good()
        raise NonFiniteWeights(f"non-finite weights {when} (after update {self.loop.updates}): {bad[:5]}; {kept}")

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
        with self.signals, self._dashboards():
            with self._evaluations_beside_training():
                evaluations, final = self._train_and_evaluate()
            return self._write_summary(evaluations, final)

    def _train_and_evaluate(self) -> tuple[list[dict], Path]:
        """Training, then the final evaluation; every end but done writes its summary here."""
        try:
            final = self._train()
            self.evaluations = evaluations = self._final_evaluations(final)
            self._write_held_rows(final)
            return evaluations, final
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
            self._unfinished_rows_said(self.last_verified)  # no more waiting
            self._write_summary(self.evaluations, self.last_verified)
            raise

    def _write_held_rows(self, final: Path) -> None:
        """The rows still held, while the worker is there to deliver their evaluations (it computed
        them during the final evaluation; after it, the run would redo them); a signal while waiting
        writes them as they are and says how to finish them."""
        try:
            self.rows.write(wait=True, should_stop=lambda: self.signals.stop_requested)
        except EvaluationStopped:
            self._unfinished_rows_said(final)
        if self.signals.stop_requested:  # a signal now is the run's end too, said so (never exit 0)
            self.stopped_by = self.stopped_by or self.signals.received

    def _unfinished_rows_said(self, kept: Path | None) -> None:
        frames = self.rows.write_unfinished()
        if frames:
            print(
                f"{self.signals.received} while waiting for the periodic evaluations of frame(s) "
                f"{', '.join(map(str, frames))}: their rows are written without them; resume={kept} computes them"
            )

    @contextmanager
    def _dashboards(self):
        """The run's dashboards, open until its summary is written (a resumed run's new ones first
        given the checkpoint's rows): every row of ``metrics.csv`` reaches them, whatever ends the run."""
        resumed_at = None if self.resume_state is None else self.progress.frame
        dashboards = Dashboards(self.run, self.out, resumed_at)
        failed = True
        try:
            for row in self.table.rows:  # a resumed run's rows so far (none for a new run)
                dashboards.row(row)
            self.rows.dashboards = dashboards
            yield
            failed = False
        finally:
            self.rows.dashboards = None
            dashboards.close(failed)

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
            references = cached_references(self.run) is None  # the worker computes them unless cached
            with EvaluationWorker(self.run, self.seeds, references) as self.rows.worker:
                self.rows.resubmit()
                yield
        finally:
            self.rows.worker = None

    def _reference_evaluations(self, should_stop) -> dict:
        """The references (heuristic, ceiling, random): the cache's, the worker's, else computed here."""
        cached = cached_references(self.run)
        if cached is not None:
            return cached
        references = None
        if self.rows.worker is not None:
            try:
                references = self.rows.worker.reference_results(should_stop)
            except Unfinished:
                pass
        if references is None:
            progress = FinalProgress(self.run, "references (heuristic, ceiling, random)", len(REFERENCE_POLICIES))
            with progress:
                references = reference_evaluations(
                    self.reference_env, self.split, self.run.train.eval_seed, progress.ticking(should_stop)
                )
        store_references(self.run, references)
        return references

    def _train(self) -> Path:
        """The loop, to the end or a stop; returns the checkpoint it leaves (final.pt or last.pt)."""
        if self.resume_state is None:
            self.loop.collect_demonstrations()
        self._setup_collector()
        self._resume_streams()
        remaining = self.total_frames - self.progress.frame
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
            self.bar.close()
            self.bar = None

    def _write_summary(self, evaluations: list[dict], final: Path | None, error: str | None = None) -> dict:
        """Every seed's ``summary.json`` (whole or not at all); returns a single run's, or the batch's
        (each seed's, and their mean final evaluation)."""
        self.rows.write(wait=True)  # rows still held (an error between checkpoints)
        elapsed = time.perf_counter() - self.start if self.start is not None else 0.0
        timing = {"elapsed_s": elapsed, "update_time_s": self.progress.update_time_s}
        summaries = []
        for k, member in enumerate(self.members):
            own = evaluations[k] if evaluations else {}
            summary = run_summary(
                member.table.rows,
                own,
                own_checkpoint(member, final),
                timing,
                self.stopped_by,
                error,
                self.loop.policy_updates,
            )
            member.out.mkdir(parents=True, exist_ok=True)
            write_text_atomic(member.out / "summary.json", json.dumps(summary, indent=2))
            summaries.append(summary)
        if self.rows.dashboards is not None:  # a run with dashboards trains one seed (not_batched)
            self.rows.dashboards.summary(summaries[0])
        return self.members.summary(summaries)

    def _failure_summary(self, error: str, kept: Path | None) -> str:
        """The summaries of a run that ``error`` ended (``kept``: the checkpoint it leaves); returns
        ``error``, with what could not be written when the disk refused the summary too."""
        try:
            self.rows.write(wait=True)
        except Exception as err:  # noqa: BLE001 (the rows are lost, not the summary)
            self.rows.held.clear()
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
        self.members.env_generator(self.env, 0).set_state(resume["env_rng"])
        self.algorithm.streams.generators[0].set_state(resume["torch_rng"])

    def _train_on(self, data, start: float) -> list[dict]:
        """Store one frame, run the updates it is owed, and return its metrics rows (one per seed)."""
        progress, loop = self.progress, self.loop
        loop.store(data)  # n-step windows: n - 1 steps late
        progress.decisions += data.numel() // self.seeds
        progress.frame += 1
        due = loop.due_updates(progress, self.decisions_per_frame)
        terms = self._run_updates(due) if due is not None else None
        losses = [{} for _ in range(self.seeds)] if terms is None else loop.summarize(terms)
        self.algorithm.frame_done(progress.frame)
        self.collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        blocks = self.members.blocks(data)
        return [self._row(part, own, elapsed) for part, own in zip(blocks, losses, strict=True)]

    def _row(self, data, losses: dict[str, float], elapsed: float) -> dict:
        """One frame's metrics row of the scenarios ``data`` (one seed's) and its last update's losses."""
        progress = self.progress
        row = {"frame": progress.frame, "decisions": progress.decisions, "updates": progress.updates}
        row |= env_metrics(data, "train/") | {f"train/{k}": v for k, v in losses.items()}
        row |= {"decisions_per_s": progress.decisions / elapsed, "updates_per_s": progress.updates / elapsed}
        row |= self.algorithm.frame_metrics()
        return row

    def _run_updates(self, due: int):
        """``due`` updates of the loop; the last one's outputs (None: none was done)."""
        tic = time.perf_counter()
        loop = self.loop
        try:
            terms, done = loop.update(due, should_stop=lambda: self.signals.stop_requested)
        except NonFiniteLoss as err:
            self.progress.updates = loop.updates  # the parameters are those before the bad update
            raise NonFiniteLoss(f"{err}: stopped; {self._last_good_after_bad_loss()}") from None
        self.progress.owed_updates += due - done  # stopped by a signal: the rest is still owed
        self.progress.updates = loop.updates
        self._check_weights("after this frame's updates")
        self.progress.update_time_s += time.perf_counter() - tic
        return terms

    def _last_good_after_bad_loss(self) -> str:
        """The loss was checked before its step: the weights are finite unless an earlier step broke them."""
        if not non_finite(self.algorithm.named_weights()):
            return f"last good state in {self.save('last_good.pt')}"
        return self._keep_last_good()

    def _log(self, rows: list[dict]) -> None:
        """A frame's rows (one per seed): their episode means, the jump-start's columns, their
        periodic evaluation, then written in frame order once it is in (:mod:`uavvlc.learn.run.rows`)."""
        frame = self.progress.frame
        self.rows.add_episode_means(frame, rows)
        if self.jump_start is not None:  # the guide's frames this episode, and its curriculum's next stage
            for row, frames in zip(rows, self.jump_start.frames_now(), strict=True):
                row["jump_start_frames"] = frames
            if "episode/reward" in rows[0]:
                self.jump_start.episode_done([row["episode/reward"] for row in rows])
        self.rows.hold(frame, rows, self._evaluates(frame))
        if self.bar is not None:
            self.bar.update(rows[0])  # the frame is done: the bar moves now, the rows follow
        self.rows.write(wait=False)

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
            self._keep_periodic()
        if self.signals.stop_requested:
            self.stopped_by = self.signals.received
        elif self.stop_after_frames is not None and self.progress.frame >= self.stop_after_frames:
            self.stopped_by = "stop_after_frames"
        return bool(self.stopped_by)

    def _checkpoint_or_stop(self) -> bool:
        if not self._stops():
            return False
        path = self.save("last.pt")
        print(self.members.stopped_in_training(self.stopped_by, path, self.out))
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
            with FinalProgress(self.run, "the learned policy", 1) as progress:
                learned = evaluate_seeds(actor, env, seed, self.seeds, progress.ticking(should_stop))
            references = self._reference_evaluations(should_stop)
            return [{"final": result} | references for result in learned]
        except EvaluationStopped:
            self.stopped_by = self.signals.received
        print(self.members.stopped_in_final_evaluation(self.stopped_by, final, self.out))
        return []


def own_checkpoint(member: SeedRun, final: Path | None) -> Path | None:
    """The seed's checkpoint of the one named ``final``; after non-finite numbers (None) its last good one."""
    if final is not None:
        return member.out / "checkpoints" / final.name
    good = member.out / "checkpoints" / "last_good.pt"
    return good if good.is_file() else None
