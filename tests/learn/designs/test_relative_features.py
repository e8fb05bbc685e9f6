"""The relative-features design (``uavvlc/learn/designs/relative_features.py``, SPEC 8b): the features
by hand, and the designed env extends the observation only."""

import math

import torch
from torchrl.envs.utils import check_env_specs

from helpers import make_env, one_uav_one_user
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.config import DesignConfig
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.designs.relative_features import RelativeFeatures


def test_relative_features_by_hand():
    env, td = one_uav_one_user()
    features = RelativeFeatures(env).features(td)  # [1, 1, 3]
    cone = 10.0 * math.tan(math.radians(60.0))
    torch.testing.assert_close(features[0, 0], torch.tensor([10.0 / 100.0, 0.0, 10.0 / cone - 1.0]))


def test_relative_features_env_extends_the_observation_only():
    env = make_env(2, num_uavs=2, num_users=3)
    designed = with_control(env, ControlSplit(3), DesignConfig(relative_features=True))
    check_env_specs(designed)
    td = designed.rollout(3, break_when_any_done=False)
    plain_dim = env.full_observation_spec["agents", "observation"].shape[-1]
    obs = td["next", "agents", "observation"]
    assert obs.shape[-1] == plain_dim + 9
    torch.testing.assert_close(obs[..., plain_dim:], RelativeFeatures(env).features(td["next"]))
