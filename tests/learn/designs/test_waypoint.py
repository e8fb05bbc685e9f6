"""The waypoint design (``uavvlc/learn/designs/waypoint.py``, SPEC 8b): the users', the UAV's and the
cone's waypoints and their commands' inverses; the designed env flies the heuristic's controller
to the target."""

import math

import torch
from torchrl.envs.utils import check_env_specs

from helpers import make_env, one_uav_one_user
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.config import DesignConfig
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.designs.waypoint import WaypointMotion
from uavvlc.policies import HeuristicPolicy


def test_users_waypoint_targets_the_cluster_and_its_command_inverts_it():
    env, td = one_uav_one_user()
    waypoint = WaypointMotion(env, "users", 25.0)
    command = torch.tensor([[[0.2, -0.4, -1.0]]])
    target = waypoint.target(td, command)  # the cluster of one user is the user: (35, 25)
    torch.testing.assert_close(target, torch.tensor([[[35.0 + 5.0, 25.0 - 10.0, 5.0]]]))
    torch.testing.assert_close(waypoint.command(td, target), command)
    far = waypoint.target(td, torch.tensor([[[1.0, 1.0, 3.0]]]))  # the disk and the altitude bound it
    assert far[0, 0, 2] == env.cfg.altitude_max and (far[0, 0, :2] - 25.0).norm() <= env.cfg.area_radius + 1e-4


def test_uav_waypoint_is_an_offset_from_the_uav():
    env, td = one_uav_one_user()
    waypoint = WaypointMotion(env, "uav", 20.0)
    target = waypoint.target(td, torch.tensor([[[0.5, 0.0, -0.1]]]))
    torch.testing.assert_close(target, torch.tensor([[[35.0, 25.0, 8.0]]]))


def test_waypoint_env_flies_the_heuristics_controller_to_the_target():
    env, td = one_uav_one_user()
    designed = with_control(env, ControlSplit(1), DesignConfig(waypoint="users"))
    check_env_specs(designed)
    td = designed.reset(td.select("state").clone(), set_state=True)
    command = torch.tensor([[[0.0, 0.0, -1.0]]])
    plain = make_env(1, num_uavs=1, num_users=1, user_mobility="static", max_users_per_uav=1)
    expected_motion = HeuristicPolicy(plain).fly_to(torch.tensor([[[35.0, 25.0, 5.0]]]), td["state", "uav_position"],
                                                    td["state", "uav_velocity"])  # fmt: skip
    ref = plain.reset(td.select("state").clone(), set_state=True)
    action = torch.cat([command, torch.tensor([[[1.0, 0.0]]])], -1)
    out = designed.step(td.set(("agents", "action"), action))["next"]
    ref = plain.step(ref.set(("agents", "action"), torch.cat([expected_motion, action[..., 3:]], -1)))["next"]
    torch.testing.assert_close(out["state", "uav_position"], ref["state", "uav_position"])
    torch.testing.assert_close(out["agents", "reward"], ref["agents", "reward"])


def test_cone_waypoint_offsets_are_in_cone_radii_at_the_target_altitude():
    env, td = one_uav_one_user()
    waypoint = WaypointMotion(env, "cone", 25.0)
    command = torch.tensor([[[0.5, -0.5, -0.5]]])  # altitude 5 + 95 * 0.25 = 28.75 m
    altitude = 5.0 + 95.0 * 0.25
    radius = altitude * math.tan(math.radians(60.0))
    target = waypoint.target(td, command)
    torch.testing.assert_close(target, torch.tensor([[[35.0 + 0.5 * radius, 25.0 - 0.5 * radius, altitude]]]))
    torch.testing.assert_close(waypoint.command(td, target), command)
