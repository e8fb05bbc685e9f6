"""Samples of the SAC and PPO families' ``TanhNormal`` policies, each seed's from its own stream.

A batched run (``train.seeds = S``) samples its ``S`` seeds' actions in one distribution over the
seed-major batch. TorchRL's ``TanhNormal`` draws the whole sample from torch's global generator;
here block k (seed k's part of the batch) is drawn from generator k of a
:class:`~uavvlc.env.streams.BlockGenerator`, with the draw ``torch.distributions.Normal.rsample``
makes (``torch.empty(shape).normal_()``) on the block's own shape, and the same arithmetic after
it, so seed k's numbers are those its run alone draws. Without streams (None) each function is the
library's own call.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, exploration_type

from uavvlc.env.streams import BlockGenerator


def reparameterized(dist, streams: BlockGenerator | None, sample_shape=()) -> tuple[torch.Tensor, torch.Tensor]:
    """The pre-tanh sample of ``dist`` (a ``TanhNormal``) and its tanh-and-affine image: ``loc + eps
    scale`` with ``eps`` per seed (the batch's first dim after ``sample_shape`` is seed-major)."""
    normal = dist.root_dist
    shape = torch.Size(sample_shape) + dist.base_dist.batch_shape + dist.base_dist.event_shape
    eps = streams.standard_normal(shape, len(sample_shape), dtype=normal.loc.dtype, device=normal.loc.device)
    preimage = normal.loc + eps * normal.scale
    return preimage, dist.transforms[0](preimage)


def rsample_and_log_prob(dist, streams: BlockGenerator | None, sample_shape=()) -> tuple[torch.Tensor, torch.Tensor]:
    """``dist.rsample_and_log_prob(sample_shape)`` (TorchRL's ``TanhNormal``: the log-probability
    of the exact normal value drawn), each seed's noise from its stream."""
    if streams is None:
        return dist.rsample_and_log_prob(sample_shape)
    # TorchRL's operations in TorchRL's order: the same autograd graph, so its backward accumulates
    # the gradients in the same order (and rounds them alike)
    preimage, sample = reparameterized(dist, streams, sample_shape)
    log_prob = dist.base_dist.log_prob(preimage)
    jacobian = dist.transforms[0].log_abs_det_jacobian(preimage, sample)
    events = len(dist.event_shape)
    if events:  # summed over the event's dims, as torch's distributions sum them
        jacobian = jacobian.reshape(jacobian.shape[: jacobian.dim() - events] + (-1,)).sum(-1)
    return sample, log_prob - jacobian


class SeedSampledActor(TensorDictModuleBase):
    """A ``ProbabilisticActor`` whose random actions (``ExplorationType.RANDOM``, collecting) are drawn
    per seed from ``streams``; otherwise (evaluation's deterministic action, or no streams) the
    actor itself. It writes what the actor writes: the distribution's parameters, the action and
    its log-probability (``dist.log_prob`` of the action, as the actor computes it)."""

    def __init__(self, actor, streams: BlockGenerator | None):
        super().__init__()
        self.actor, self.streams = actor, streams
        self.in_keys, self.out_keys = list(actor.in_keys), list(actor.out_keys)
        self.action_key, self.log_prob_key = actor.dist_sample_keys[0], actor.log_prob_keys[0]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.streams is None or exploration_type() is not ExplorationType.RANDOM:  # the library's own choice
            return self.actor(tensordict)
        dist = self.actor.get_dist(tensordict)
        with torch.no_grad():  # a collected action carries no gradient
            _, action = reparameterized(dist, self.streams)
            tensordict.set(self.action_key, action)
            tensordict.set(self.log_prob_key, dist.log_prob(action))
        return tensordict
