"""A run's metrics rows on their way to disk: each frame's rows (one per seed) gain their episode's
means, wait for their periodic evaluation (computed here, or by the evaluation worker beside
training) and every earlier frame's, then go to each seed's table and the dashboard, in frame order.
A checkpoint holds the rows still waiting, as they are, to be finished on resume."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

from uavvlc.learn.evaluation.video import evaluation_video
from uavvlc.learn.evaluation.worker import Unfinished, periodic_evaluation


@dataclass
class HeldRows:
    """A frame's metrics rows (one per seed) held back until its periodic evaluation is in (and
    every earlier frame's)."""

    frame: int
    rows: list[dict]
    actor_state: dict | None = None  # the actor's weights at the frame: its evaluation is pending

    def state_dict(self) -> dict:
        return asdict(self)


class FrameRows:
    """The rows held back, and how they are finished; ``actor``: the trained policy (its weights are
    copied at a frame whose evaluation is pending)."""

    def __init__(self, run, members, eval_env, actor):
        self.run, self.members, self.eval_env, self.actor = run, members, eval_env, actor
        self.held: list[HeldRows] = []
        self.worker = None  # the evaluation worker, while training runs with one
        self.dashboards = None  # the run's open dashboards (Dashboards), while fit runs
        self.snapshot_actor = None  # a copy of the actor, for a held evaluation computed here

    def add_episode_means(self, frame: int, rows: list[dict]) -> None:
        """Each seed's row gains its episode's means at the episode's last frame."""
        for k, (table, row) in enumerate(zip(self.members.tables, rows, strict=True)):
            self.episode_means(frame, table.rows + [held.rows[k] for held in self.held], row)

    def hold(self, frame: int, rows: list[dict], evaluates: bool) -> None:
        """A frame's rows, held with their periodic evaluation (computed here, or sent to the worker:
        the rows are then held until it is in)."""
        held = HeldRows(frame, rows)
        if evaluates and self.run.logger.video:  # the evaluation's first scenario, as a GIF
            path = evaluation_video(self.actor, self.eval_env, self.run.train.eval_seed, self.members[0].out, frame)
            if self.dashboards is not None:
                self.dashboards.video(path, frame)
        if evaluates:
            if self.worker is None:
                self.fill(held, periodic_evaluation(self.actor, self.eval_env, self.run, len(self.members)))
            else:
                held.actor_state = {k: v.detach().clone() for k, v in self.actor.state_dict().items()}
                self.worker.submit(held.frame, held.actor_state)
        self.held.append(held)

    def episode_means(self, frame: int, rows: list[dict], row: dict) -> None:
        """At an episode's last frame, ``row`` gains the episode's means (``rows``: the frames before)."""
        frames_per_episode = self.run.scenario.frames_per_episode
        if frame % frames_per_episode == 0:
            episode = rows[max(0, len(rows) - frames_per_episode + 1) :] + [row]
            for key in [k for k in row if k.startswith("train/")]:
                values = [r[key] for r in episode if key in r]
                row[f"episode/{key[6:]}"] = sum(values) / len(values)

    @staticmethod
    def fill(held: HeldRows, results: list[dict]) -> None:
        for row, result in zip(held.rows, results, strict=True):
            row |= {f"eval/{k}": v for k, v in result.items()}
        held.actor_state = None

    def write(self, wait: bool, should_stop=None) -> None:
        """Write the held rows whose evaluations are in, in order; ``wait``: all of them (the run's
        end, done or stopped), waiting for the worker or computing them here; ``should_stop``
        answering true while waiting for the worker raises ``EvaluationStopped`` (a signal)."""
        while self.held:
            held = self.held[0]
            if held.actor_state is not None:
                results = self.evaluation(held, wait, should_stop)
                if results is None:
                    return
                self.fill(held, results)
            self.append(self.held.pop(0))

    def write_unfinished(self) -> list[int]:
        """Every held row, written as it is (those whose evaluation is not in: without its ``eval/``
        columns, the checkpoint keeping what finishes them); the frames written so."""
        frames = [held.frame for held in self.held if held.actor_state is not None]
        while self.held:
            self.append(self.held.pop(0))
        return frames

    def append(self, held: HeldRows) -> None:
        for table, row in zip(self.members.tables, held.rows, strict=True):
            table.append(row)
        if self.dashboards is not None:  # a run with dashboards trains one seed (not_batched)
            self.dashboards.row(held.rows[0])

    def evaluation(self, held: HeldRows, wait: bool, should_stop=None) -> list[dict] | None:
        """The periodic evaluation of ``held``: the worker's (None: not yet, and not ``wait``), or,
        when the worker cannot deliver, computed here from the actor's weights at that frame."""
        if self.worker is not None:
            try:
                return self.worker.policy(held.frame, wait, should_stop)
            except Unfinished:
                pass
        if self.snapshot_actor is None:
            self.snapshot_actor = copy.deepcopy(self.actor)
        self.snapshot_actor.load_state_dict(held.actor_state)
        return periodic_evaluation(self.snapshot_actor, self.eval_env, self.run, len(self.members))

    def seed_state(self, k: int, seed_actor_state) -> list[dict]:
        """Seed k's held rows, as a single run holds them (its row, its actor's weights)."""
        out = []
        for held in self.held:
            state = None if held.actor_state is None else seed_actor_state(held.actor_state, k)
            out.append(HeldRows(held.frame, [held.rows[k]], state).state_dict())
        return out

    def load(self, states: list[dict]) -> None:
        self.held = [HeldRows(**held) for held in states]

    def resubmit(self) -> None:
        """A resumed checkpoint's pending evaluations, to the worker."""
        for held in self.held:
            if held.actor_state is not None:
                self.worker.submit(held.frame, held.actor_state)
