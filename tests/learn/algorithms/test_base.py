"""What every family takes from the seam's base class (``uavvlc/learn/algorithms/base.py``): the
residual design's actors start near zero (their last layer scaled) where the plain design's do
not; ``design.critic_layer_norm`` (RLPD) reaches every critic and no actor."""

import pytest
import torch
from torch import nn

from runs import algorithm_env, algorithm_for
from uavvlc.learn.networks.stacked import StackedMLP
from uavvlc.policies import ACTION


def deterministic_actions(algorithm, env) -> torch.Tensor:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return algorithm.actor(env.reset()).get(ACTION)


@pytest.mark.parametrize("algo", ["modified", "ddpg", "masac", "mappo"])
def test_a_residual_starts_near_zero_and_the_plain_design_does_not(algo):
    extra = ["algo.rollout_frames=2"] if algo == "mappo" else []
    residual, env = algorithm_env(f"algo={algo}", "design.residual=heuristic", *extra)
    plain, plain_env_ = algorithm_env(f"algo={algo}", *extra)
    assert deterministic_actions(residual, env).abs().max() < 0.05
    assert deterministic_actions(plain, plain_env_).abs().max() > 0.2


def layer_norms(module: nn.Module) -> set[bool]:
    return {m.layer_norm for m in module.modules() if isinstance(m, StackedMLP)}


CRITICS = {"modified": ("local_critic", "global_critic"), "masac": ("qvalue_network",), "mappo": ("critic_network",)}


@pytest.mark.parametrize("algo", list(CRITICS))
def test_critic_layer_norm_reaches_every_critic_and_no_actor(algo):
    extra = ["algo.rollout_frames=2"] if algo == "mappo" else []
    algorithm, _, _ = algorithm_for(f"algo={algo}", "design.critic_layer_norm=true", *extra)
    for name in CRITICS[algo]:
        assert layer_norms(getattr(algorithm.loss, name)) == {True}, name
    assert layer_norms(algorithm.loss.actor_network) == {False}
    plain, _, _ = algorithm_for(f"algo={algo}", *extra)
    assert all(layer_norms(getattr(plain.loss, name)) == {False} for name in CRITICS[algo])
