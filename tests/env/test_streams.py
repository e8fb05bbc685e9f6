"""Per-seed random streams of a batched run (``uavvlc/env/streams.py``): block k of every draw is what
seed k's own stream gives, and a batched env starts each block as its seed's env."""

import torch

from helpers import SEEDS
from uavvlc.env import UavVlcEnv
from uavvlc.env.streams import BlockGenerator


def test_block_k_of_every_draw_is_its_own_generators():
    blocks = BlockGenerator.seeded(SEEDS)
    like = torch.empty(4, 2, 5).transpose(1, 2)  # a non-contiguous layout, as a batch-first view
    draws = [blocks.rand((6, 2)), blocks.randn((6, 3)), blocks.randn_like(torch.empty(3 * 4, 2, 5).transpose(1, 2))]
    for k, seed in enumerate(SEEDS):
        own = torch.Generator().manual_seed(seed)
        assert torch.equal(draws[0].chunk(3)[k], torch.rand((2, 2), generator=own))
        assert torch.equal(draws[1].chunk(3)[k], torch.randn((2, 3), generator=own))
        assert torch.equal(draws[2].chunk(3)[k], torch.empty_like(like).normal_(generator=own))


def test_a_batched_env_starts_each_block_as_its_seeds_env():
    batched = UavVlcEnv(batch_size=3 * 2, seed=list(SEEDS)).reset()
    for k, seed in enumerate(SEEDS):
        own = UavVlcEnv(batch_size=2, seed=seed).reset()
        for key in ("uav_position", "user_position"):
            assert torch.equal(batched.get(("state", key)).chunk(3)[k], own.get(("state", key)))
