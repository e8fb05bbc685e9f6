"""Per-seed random streams of a batched run: block k of every draw is what seed k's own stream gives."""

import torch
from tensordict import TensorDict
from torchrl.modules import AdditiveGaussianModule

from helpers import make_env
from uavvlc.env import UavVlcEnv
from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.algorithms.exploration import SeedGaussianNoise
from uavvlc.learn.networks.ddpg import ACTION

SEEDS = (11, 12, 13)


def test_block_k_of_every_draw_is_its_own_generators():
    blocks = BlockGenerator.seeded(SEEDS)
    like = torch.empty(4, 2, 5).transpose(1, 2)  # a non-contiguous layout, as a batch-first view
    draws = [blocks.rand((6, 2)), blocks.randn((6, 3)), blocks.randn_like(torch.empty(3 * 4, 2, 5).transpose(1, 2))]
    for k, seed in enumerate(SEEDS):
        own = torch.Generator().manual_seed(seed)
        assert torch.equal(draws[0].chunk(3)[k], torch.rand((2, 2), generator=own))
        assert torch.equal(draws[1].chunk(3)[k], torch.randn((2, 3), generator=own))
        assert torch.equal(draws[2].chunk(3)[k], torch.empty_like(like).normal_(generator=own))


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


def test_a_batched_env_starts_each_block_as_its_seeds_env():
    batched = UavVlcEnv(batch_size=3 * 2, seed=list(SEEDS)).reset()
    for k, seed in enumerate(SEEDS):
        own = UavVlcEnv(batch_size=2, seed=seed).reset()
        for key in ("uav_position", "user_position"):
            assert torch.equal(batched.get(("state", key)).chunk(3)[k], own.get(("state", key)))
