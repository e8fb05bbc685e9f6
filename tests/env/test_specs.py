"""The env's TorchRL specs (``uavvlc/env/specs.py``): ``check_env_specs`` at several sizes, and the
shapes a rollout writes."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from helpers import make_env


@pytest.mark.parametrize("num_uavs,num_users", [(3, 9), (5, 15), (1, 1)])
@pytest.mark.parametrize("batch", [1, 7])
def test_check_env_specs(num_uavs, num_users, batch):
    env = make_env(batch, num_uavs=num_uavs, num_users=num_users, frames_per_episode=1, decisions_per_frame=4)
    check_env_specs(env, seed=1)
    td = env.rollout(3)
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    assert td["agents", "observation"].shape == (batch, 3, num_uavs, obs_dim)
    assert td["agents", "action"].shape == (batch, 3, num_uavs, 3 + 2 * num_users)
    assert td["next", "agents", "reward"].shape == (batch, 3, num_uavs, 1)
    assert td["next", "global_reward"].shape == (batch, 3, 1)
    assert td["next", "done"].shape == (batch, 3, 1)
    assert td["next", "info", "association"].dtype == torch.bool
    assert td["next", "info", "user_rate"].shape == (batch, 3, num_users)
    assert td["next", "agents", "observation"].abs().max() <= 1.0
