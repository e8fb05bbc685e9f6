"""The kinds of training loop, behind one interface the :class:`~uavvlc.learn.run.experiment.Experiment`
calls: what a collected frame becomes, when updates are due and running them, and the loop's own
checkpoint entries (seed by seed). Which kind trains a run is its algorithm's capability
(``AlgoConfig.on_policy``, ``needs_differentiable_env``), never its name.

- :class:`~uavvlc.learn.run.off_policy.OffPolicyLoop`: replay, n-step windows, demonstrations,
  ``train.updates_per_decision`` owed updates on replayed batches (the DDPG, SAC and TD3 families);
- :class:`~uavvlc.learn.run.on_policy.OnPolicyLoop`: a rollout of ``algo.rollout_frames`` frames,
  then ``algo.epochs`` passes of minibatches, then dropped (the PPO family);
- :class:`~uavvlc.learn.run.analytic.AnalyticLoop`: a family that learns through the physics
  (SPEC 8c; ``needs_differentiable_env``): its collector steps the differentiable env with the
  actor in the graph, and a window of frames is one actor step, then the critic's passes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from tensordict import TensorDictBase
from torchrl.collectors import Collector

from uavvlc.learn.algorithms import Algorithm
from uavvlc.learn.run.update import Updater


class TrainingLoop(ABC):
    """What every kind of loop answers; the algorithm's hooks are called from here only."""

    def __init__(self, algorithm: Algorithm, env):
        self.algorithm, self.env, self.run = algorithm, env, algorithm.run
        self.updater = Updater.of(algorithm, env.device)

    @property
    def updates(self) -> int:
        return self.updater.updates

    @property
    def policy_updates(self) -> int:
        """Updates that stepped the policy (fewer than ``updates`` with a critic burn-in or a policy delay)."""
        return self.updater.policy_updates

    @property
    @abstractmethod
    def random_decisions(self) -> int:
        """Uniform random decisions (per seed) collected before the policy acts (TorchRL's ``init_random_frames``)."""

    def make_collector(self, policy, frames_per_batch: int, total_frames: int, init_random_frames: int, postproc):
        """What the run iterates over, a frame ``[S B, K]`` at a time: TorchRL's ``Collector``."""
        return Collector(
            self.env,
            policy,
            frames_per_batch=frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            postproc=postproc,
            auto_register_policy_transforms=False,
        )

    def collect_demonstrations(self) -> None:
        """Before a fresh run's first frame: anything collected before training (none by default)."""
        return None

    @abstractmethod
    def store(self, data: TensorDictBase) -> None:
        """A collected frame ``[S B, K]`` into the loop's data."""

    @abstractmethod
    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        """The updates this frame owes (None: none yet)."""

    @abstractmethod
    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """Up to ``due`` updates; the last outputs of each stage, merged (None: none done), and how
        many were done (fewer when ``should_stop()`` turns true between updates)."""

    def summarize(self, outputs: TensorDictBase) -> list[dict[str, float]]:
        return self.algorithm.summarize(outputs)

    # -- checkpoints -----------------------------------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entries of the loop, exactly its single run's."""
        return {"updater": self.updater.seed_state_dict(k)}

    def load_state_dict(self, state: dict) -> None:
        self.updater.load_state_dict(state["updater"])

    def required_keys(self) -> list[str]:
        return ["updater"]


def merged_outputs(last: dict[str, TensorDictBase], order: list[str]) -> TensorDictBase | None:
    """The last outputs of every stage that stepped in a frame, one table, in stage order."""
    parts = [last[name] for name in order if name in last]
    if not parts:
        return None
    merged = parts[0].clone(False)
    for part in parts[1:]:
        merged.update(part)
    return merged
