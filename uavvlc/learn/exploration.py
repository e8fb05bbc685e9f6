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
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import AdditiveGaussianModule

from uavvlc.env.streams import BlockGenerator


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
