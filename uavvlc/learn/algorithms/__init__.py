"""The algorithm families behind one seam (:class:`~uavvlc.learn.algorithms.base.Algorithm`), by
``algo.family``: the loop builds its run's with :func:`make_algorithm` and names none of them.

- ``ddpg``: the paper's five (modified, modified_team, maddpg, dec_maddpg, ddpg), one loss module
  (:mod:`.ddpg`);
- ``sac``: masac and isac on TorchRL's ``SACLoss`` (:mod:`.sac`);
- ``ppo``: mappo and ippo on TorchRL's ``ClipPPOLoss`` with GAE (:mod:`.ppo`).

How to add one: docs/algorithms.md.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch

from uavvlc.learn.algorithms.base import Algorithm, NonFiniteLoss
from uavvlc.learn.algorithms.ddpg import DdpgFamily
from uavvlc.learn.algorithms.ppo import PpoFamily
from uavvlc.learn.algorithms.sac import SacFamily
from uavvlc.learn.config import RunConfig

FAMILIES: dict[str, type[Algorithm]] = {"ddpg": DdpgFamily, "sac": SacFamily, "ppo": PpoFamily}


def algorithm_class(run: RunConfig) -> type[Algorithm]:
    """The family that trains ``run``'s algorithm (its ``algo.family``, checked by validate_run)."""
    return FAMILIES[run.algo.family]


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
    ``seeds``: a batched run's, its env ``len(seeds)`` blocks of ``train.num_envs`` scenarios.
    Its networks, losses and optimizers are in the scenario's dtype (:func:`scenario_dtype`)."""
    with scenario_dtype(run):
        return algorithm_class(run)(run, env, anneal_frames, seeds)


def make_actor(run: RunConfig, env, seeds: int = 1):
    """``run``'s trained policy's module alone (:meth:`Algorithm.make_actor`), in the scenario's dtype."""
    with scenario_dtype(run):
        return algorithm_class(run).make_actor(run, env, seeds=seeds)


__all__ = [
    "FAMILIES",
    "Algorithm",
    "NonFiniteLoss",
    "algorithm_class",
    "make_actor",
    "make_algorithm",
    "scenario_dtype",
]
