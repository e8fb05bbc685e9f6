"""The algorithm families behind one seam (:class:`~uavvlc.learn.algorithms.base.Algorithm`), by
``algo.family``: each family's config (:data:`ALGO_CONFIGS`) names its class and says what it can
do; the loops build a run's algorithm with :func:`make_algorithm` and name none of them.

- ``ddpg``: the paper's five (modified, modified_team, maddpg, dec_maddpg, ddpg), one loss module
  (:mod:`.ddpg`);
- ``sac``: masac and isac on TorchRL's ``SACLoss`` arithmetic (:mod:`.sac`);
- ``ppo``: mappo and ippo on TorchRL's ``ClipPPOLoss`` arithmetic with GAE (:mod:`.ppo`);
- ``td3``: matd3 and itd3 on TorchRL's ``TD3Loss`` (:mod:`.td3`), the example of docs/algorithms.md;
- ``shac``: shac and apg, learning through the differentiable env (:mod:`.shac`, SPEC 8c).

How to add one: docs/algorithms.md.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch

from uavvlc.learn.algorithms.base import Algorithm, NonFiniteLoss, UpdateStage, check_finite
from uavvlc.learn.algorithms.ddpg import DdpgConfig
from uavvlc.learn.algorithms.ppo import PpoConfig
from uavvlc.learn.algorithms.sac import SacConfig
from uavvlc.learn.algorithms.shac import ShacConfig
from uavvlc.learn.algorithms.td3 import Td3Config
from uavvlc.learn.config import AlgoConfig, RunConfig

#: every family's config, by ``algo.family`` (``conf/algo/<name>.yaml`` names ``<family>_schema``)
ALGO_CONFIGS: dict[str, type[AlgoConfig]] = {
    config.family_name(): config for config in (DdpgConfig, SacConfig, PpoConfig, Td3Config, ShacConfig)
}


def algorithm_class(run: RunConfig) -> type[Algorithm]:
    """The family that trains ``run``'s algorithm (its config's ``associated_class``)."""
    return type(run.algo).associated_class()


@contextmanager
def scenario_dtype(run: RunConfig):
    """Build networks in the scenario's ``scenario.dtype`` (float64 physics, float64 networks):
    torch's default dtype is that dtype inside, and what it was before outside."""
    before = torch.get_default_dtype()
    torch.set_default_dtype(getattr(torch, run.scenario.dtype))
    try:
        yield
    finally:
        torch.set_default_dtype(before)


def make_algorithm(run: RunConfig, env, anneal_frames: int, seeds: list[int] | None = None) -> Algorithm:
    """``run``'s algorithm over ``env`` (the agents' env, ``uavvlc.learn.designs.env.make_env``);
    ``seeds``: the run's seeds (more than one: a batched run, its env ``len(seeds)`` blocks of
    ``train.num_envs`` scenarios). Its networks and losses are in the scenario's dtype."""
    with scenario_dtype(run):
        return algorithm_class(run)(run, env, anneal_frames, seeds)


def make_actor(run: RunConfig, env, seeds: int = 1):
    """``run``'s trained policy's module alone (:meth:`Algorithm.make_actor`), in the scenario's dtype."""
    with scenario_dtype(run):
        return algorithm_class(run).make_actor(run, env, seeds=seeds)


__all__ = [
    "ALGO_CONFIGS",
    "Algorithm",
    "NonFiniteLoss",
    "UpdateStage",
    "algorithm_class",
    "check_finite",
    "make_actor",
    "make_algorithm",
    "scenario_dtype",
]
