"""The critic diagnostics (``uavvlc/learn/evaluation/diagnostics.py``): measured discounted returns and
action saturation."""

import torch

from helpers import make_env
from uavvlc.learn.evaluation.diagnostics import action_saturation, discounted_returns


def test_discounted_returns_by_hand():
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    expected = torch.tensor([[1 + 0.5 * 2 + 0.25 * 3], [2 + 0.5 * 3], [3.0]])
    torch.testing.assert_close(discounted_returns(rewards, 0.5), expected)


def test_action_saturation_counts_each_part_over_the_steady_state():
    env = make_env(2, num_uavs=2, num_users=3, frames_per_episode=10)  # steady state: the last frame
    k = env.cfg.decisions_per_frame
    actions = torch.zeros(10 * k, 2, 2, 3 + 2 * 3)
    actions[:-k] = 1.0  # saturated before the steady state: not counted
    actions[-k:, :, :, 0] = -1.0  # one of the three acceleration entries
    actions[-k:, :, 0, 3:6] = 0.995  # agent 0's association entries
    actions[-k:, :, :, 6] = 0.98  # below the threshold
    out = action_saturation(actions, env)
    assert out == {"saturated_acceleration": 1 / 3, "saturated_association": 1 / 2, "saturated_power": 0.0}
