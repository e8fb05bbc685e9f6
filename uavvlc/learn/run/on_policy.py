"""The on-policy loop (the PPO family): it keeps the frames of one rollout (``algo.rollout_frames``
frames of every scenario, in time order), and once it is in hands it to the family
(``process_batch``: GAE), then runs ``algo.epochs`` passes over each seed's part in minibatches of
``algo.minibatch_size`` decisions, each seed's shuffled in its own stream, and drops it (the next
rollout comes from the updated policy). A round is not split by a signal (it is short); a
checkpoint holds the rollout collected so far."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from uavvlc.learn.run.loop import TrainingLoop, merged_outputs


class OnPolicyLoop(TrainingLoop):
    """Rounds of epochs over a rollout; see the module docstring."""

    def __init__(self, algorithm, env):
        super().__init__(algorithm, env)
        self.seeds, self.num_envs = algorithm.seeds, self.run.train.num_envs
        self.rollout: list[TensorDictBase] = []  # this round's frames [S B, K] each, in time order

    @property
    def random_decisions(self) -> int:
        return 0  # every decision from the policy, with its log-probability

    def store(self, data: TensorDictBase) -> None:
        self.rollout.append(data)

    @property
    def minibatches(self) -> int:
        """Minibatches per epoch: a seed's rollout decisions over ``algo.minibatch_size`` (at least one)."""
        algo = self.run.algo
        decisions = algo.rollout_frames * self.num_envs * self.run.scenario.decisions_per_frame
        return max(1, decisions // algo.minibatch_size)

    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        """A round once the rollout is in: ``epochs`` passes of :attr:`minibatches` updates."""
        if len(self.rollout) < self.run.algo.rollout_frames:
            return None
        return self.run.algo.epochs * self.minibatches

    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """The round: the family's processing of the rollout ``[S B, T]``, then the epochs (``due``
        updates), each seed's minibatch of the same position side by side ``[S, n]``."""
        data = self.algorithm.process_batch(torch.cat(self.rollout, dim=1))
        per_seed = data.reshape(self.seeds, -1)  # seed k's rollout, flattened as its single run's
        size = min(self.run.algo.minibatch_size, per_seed.shape[1])
        streams, last = self.algorithm.device_streams, {}
        for _ in range(self.run.algo.epochs):
            orders = [
                torch.randperm(
                    per_seed.shape[1], device=data.device, generator=None if streams is None else streams.generators[k]
                )
                for k in range(self.seeds)
            ]
            for position in range(self.minibatches):
                parts = [per_seed[k][order[position * size : (position + 1) * size]] for k, order in enumerate(orders)]
                last |= self.updater.update(parts[0] if self.seeds == 1 else torch.stack(parts))
        self.rollout = []
        return merged_outputs(last, [stage.name for stage in self.updater.stages]), due

    # -- checkpoints -----------------------------------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entries: its part of the rollout collected so far (a single run's ``[B, frames K]``)."""
        rollout = None
        if self.rollout:
            rows = slice(k * self.num_envs, (k + 1) * self.num_envs)
            rollout = torch.cat(self.rollout, dim=1)[rows].to_dict()
        return {**super().seed_state_dict(k), "rollout": rollout}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        rollout, frames = state["rollout"], self.run.scenario.decisions_per_frame
        self.rollout = []
        if rollout is not None:
            data = TensorDict(rollout).auto_batch_size_(batch_dims=2)  # [B, frames K]
            self.rollout = list(data.split(frames, dim=1))

    def required_keys(self) -> list[str]:
        return [*super().required_keys(), "rollout"]
