"""The algorithm families behind one seam (:class:`~uavvlc.learn.algorithms.base.Algorithm`), by
``algo.family``: the loop builds its run's with :func:`make_algorithm` and names none of them.

- ``ddpg``: the paper's five (modified, modified_team, maddpg, dec_maddpg, ddpg), one loss module
  (:mod:`.ddpg`);
- ``sac``: masac and isac on TorchRL's ``SACLoss`` (:mod:`.sac`);
- ``ppo``: mappo and ippo on TorchRL's ``ClipPPOLoss`` with GAE (:mod:`.ppo`).

How to add one: docs/algorithms.md.
"""

from __future__ import annotations

from uavvlc.learn.algorithms.base import Algorithm, NonFiniteLoss
from uavvlc.learn.algorithms.ddpg import DdpgFamily
from uavvlc.learn.algorithms.ppo import PpoFamily
from uavvlc.learn.algorithms.sac import SacFamily
from uavvlc.learn.config import RunConfig

FAMILIES: dict[str, type[Algorithm]] = {"ddpg": DdpgFamily, "sac": SacFamily, "ppo": PpoFamily}


def algorithm_class(run: RunConfig) -> type[Algorithm]:
    """The family that trains ``run``'s algorithm (its ``algo.family``, checked by validate_run)."""
    return FAMILIES[run.algo.family]


def make_algorithm(run: RunConfig, env, anneal_frames: int, seeds: list[int] | None = None) -> Algorithm:
    """``run``'s algorithm over ``env`` (the agents' env, ``uavvlc.learn.designs.env.make_env``);
    ``seeds``: a batched run's, its env ``len(seeds)`` blocks of ``train.num_envs`` scenarios."""
    return algorithm_class(run)(run, env, anneal_frames, seeds)


__all__ = ["FAMILIES", "Algorithm", "NonFiniteLoss", "algorithm_class", "make_algorithm"]
