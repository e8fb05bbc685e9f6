"""Exploration noise of a batched run (``train.seeds``): TorchRL's Gaussian noise, each seed's from its stream.

:class:`SeedGaussianNoise` is TorchRL's ``AdditiveGaussianModule`` (the same buffers, annealing,
state dict and projection onto the action spec) whose noise for block k of the batch (seed k's
scenarios, seed-major) is drawn from generator k of a
:class:`~uavvlc.env.streams.BlockGenerator`: ``torch.normal`` on the block, as the library draws
it on a run of one seed's whole batch from torch's global generator. Without a generator it is
the library's module itself (tested: the same actions from the same states).
"""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import AdditiveGaussianModule

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.config import TrainConfig
from uavvlc.learn.networks.ddpg import ACTION


class SeedGaussianNoise(AdditiveGaussianModule):
    """``AdditiveGaussianModule`` with one random stream per seed (``generator``; None: torch's global)."""

    def __init__(self, *args, generator: BlockGenerator | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.generator = generator

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.generator is None:
            return super().forward(tensordict)
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        action = tensordict.get(self.action_key)
        # the library's draw (mean, std expanded to the action's shape), block by block
        mean, std = self.mean.expand(action.shape), self.std.expand(action.shape)
        noisy = action + self.generator.normal(mean, std) * self.sigma
        return tensordict.set(self.action_key, self.spec[self.action_key].project(noisy))


def make_exploration(
    hp: TrainConfig, spec, anneal_frames: int, generator: BlockGenerator | None = None
) -> AdditiveGaussianModule:
    """The run's Gaussian exploration (``train.exploration_sigma_*``, annealed over ``anneal_frames``):
    TorchRL's ``AdditiveGaussianModule`` for one seed, :class:`SeedGaussianNoise` on ``generator``'s
    streams for a batched run."""
    args = dict(
        spec=spec,
        sigma_init=float(hp.exploration_sigma_init),
        sigma_end=float(hp.exploration_sigma_end),
        annealing_num_steps=anneal_frames,
        action_key=ACTION,
    )
    return AdditiveGaussianModule(**args) if generator is None else SeedGaussianNoise(**args, generator=generator)


def annealed_sigma(hp: TrainConfig, frame: int, anneal_frames: int) -> float:
    """The exploration's sigma after ``frame`` frames: ``train.exploration_sigma_init`` to
    ``train.exploration_sigma_end``, linearly over ``anneal_frames`` frames, then held."""
    done = min(1.0, frame / anneal_frames)
    return hp.exploration_sigma_init + (hp.exploration_sigma_end - hp.exploration_sigma_init) * done


class GaussianExploration:
    """What a family that explores with TorchRL's Gaussian noise answers the loop: its ``noise``
    (:func:`make_exploration`, each seed's from its stream), in its checkpoint; it collects with its
    actor plus the noise, anneals the noise's sigma every frame (:func:`annealed_sigma`) and logs it.
    A mixin before :class:`~uavvlc.learn.algorithms.base.Algorithm` (``class F(GaussianExploration, Algorithm)``)."""

    checkpoint_keys = ("loss", "noise")

    def __init__(self, run, env, anneal_frames: int, seeds: list[int] | None = None):
        super().__init__(run, env, anneal_frames, seeds)
        spec = env.full_action_spec_unbatched
        self.noise = make_exploration(self.hp, spec, anneal_frames, generator=self.device_streams)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "noise": self.noise.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.noise.load_state_dict(state["noise"])

    def collection_policy(self):
        return TensorDictSequential(self.actor, self.noise)

    def frame_done(self, frame: int) -> None:
        self.noise.sigma.fill_(annealed_sigma(self.hp, frame, self.anneal_frames))

    def frame_metrics(self) -> dict[str, float]:
        return {"exploration_sigma": float(self.noise.sigma)}
