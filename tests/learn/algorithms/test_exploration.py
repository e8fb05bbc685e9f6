"""Exploration noise of a batched run (``uavvlc/learn/algorithms/exploration.py``): each seed's block
is TorchRL's Gaussian noise drawn from that seed's stream."""

import torch
from tensordict import TensorDict
from torchrl.modules import AdditiveGaussianModule

from helpers import SEEDS, make_env
from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.algorithms.exploration import SeedGaussianNoise
from uavvlc.learn.networks.ddpg import ACTION


def test_seed_noise_is_the_librarys_noise_from_each_seeds_stream():
    env = make_env(batch_size=2)
    spec = env.full_action_spec_unbatched
    action = torch.rand(3 * 2, *env.full_action_spec[ACTION].shape[1:]) * 2 - 1
    noise = SeedGaussianNoise(spec=spec, sigma_init=0.3, action_key=ACTION, generator=BlockGenerator.seeded(SEEDS))
    noisy = noise(TensorDict({ACTION: action.clone()}, batch_size=[6])).get(ACTION)
    library = AdditiveGaussianModule(spec=spec, sigma_init=0.3, action_key=ACTION)
    for k, seed in enumerate(SEEDS):
        torch.manual_seed(seed)
        own = library(TensorDict({ACTION: action.chunk(3)[k].clone()}, batch_size=[2])).get(ACTION)
        assert torch.equal(noisy.chunk(3)[k], own)
