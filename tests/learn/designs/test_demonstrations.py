"""Learning from the heuristic's demonstrations (``uavvlc/learn/designs/demonstrations.py``): under the
waypoint design, the demonstrator writes the heuristic's target as its waypoint command."""

import torch

from helpers import make_env
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.config import DesignConfig
from uavvlc.learn.designs.waypoint import WaypointMotion
from uavvlc.policies import HeuristicPolicy


def test_demonstrator_writes_the_heuristics_target_as_its_waypoint_command():
    from uavvlc.learn.designs.demonstrations import Demonstrator

    env = make_env(3, num_uavs=2, num_users=4, user_mobility="static")
    td = env.reset()
    design = DesignConfig(waypoint="users")
    split = ControlSplit(4, "agents", "heuristic")
    action = Demonstrator(env, split, design).action(td)
    assert action.shape == (3, 2, 3)  # the agents' part: the motion only
    heuristic = HeuristicPolicy(env)
    target = heuristic.cluster_targets(td["state", "uav_position"], td["state", "user_position"])
    torch.testing.assert_close(WaypointMotion(env, "users", 25.0).target(td, action), target)
