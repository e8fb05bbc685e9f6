"""The designs that change what the agents see or choose (SPEC 8b): waypoints and relative features."""

import math

import torch
from torchrl.envs.utils import check_env_specs

from helpers import make_env, start_from
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.config import DesignConfig
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.designs.relative_features import RelativeFeatures
from uavvlc.learn.designs.waypoint import WaypointMotion
from uavvlc.policies import HeuristicPolicy


def one_uav_one_user(**scenario):
    env = make_env(1, num_uavs=1, num_users=1, user_mobility="static", max_users_per_uav=1, **scenario)
    td = start_from(
        env,
        uav_position=torch.tensor([[[25.0, 25.0, 10.0]]]),
        uav_velocity=torch.tensor([[[1.0, 0.0, -0.5]]]),
        user_position=torch.tensor([[[35.0, 25.0, 0.0]]]),
    )
    return env, td


def test_relative_features_by_hand():
    env, td = one_uav_one_user()
    features = RelativeFeatures(env).features(td)  # [1, 1, 3]
    cone = 10.0 * math.tan(math.radians(60.0))
    torch.testing.assert_close(features[0, 0], torch.tensor([10.0 / 100.0, 0.0, 10.0 / cone - 1.0]))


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


def test_relative_features_env_extends_the_observation_only():
    env = make_env(2, num_uavs=2, num_users=3)
    designed = with_control(env, ControlSplit(3), DesignConfig(relative_features=True))
    check_env_specs(designed)
    td = designed.rollout(3, break_when_any_done=False)
    plain_dim = env.full_observation_spec["agents", "observation"].shape[-1]
    obs = td["next", "agents", "observation"]
    assert obs.shape[-1] == plain_dim + 9
    torch.testing.assert_close(obs[..., plain_dim:], RelativeFeatures(env).features(td["next"]))


def test_behaviour_cloning_term_is_weight_times_mean_squared_distance():
    from helpers import transitions
    from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
    from uavvlc.learn.compose import load_group_option
    from uavvlc.learn.config import TrainConfig
    from uavvlc.learn.designs.demonstrations import DEMONSTRATION_ACTION

    torch.manual_seed(0)
    env = make_env(4, num_uavs=2, num_users=2)
    hp = TrainConfig(actor_hidden=[8], local_critic_hidden=[8], global_critic_hidden=[8])
    loss = build_loss(env, load_group_option("algo", "modified", DdpgConfig), hp, bc_weight=2.5)
    batch = transitions(env, 3)
    demos = batch[:5].select(("agents", "observation")).clone()
    demos[DEMONSTRATION_ACTION] = torch.rand(5, 2, env.cfg.action_dim) * 2 - 1
    with_bc = loss.actor_loss(batch, demos)
    plain = loss.actor_loss(batch)
    policy = loss.online_networks()["actor"](demos["agents", "observation"]).tanh()  # [5, F, A]
    by_hand = (policy - demos[DEMONSTRATION_ACTION]).pow(2).sum(-1).mean()
    torch.testing.assert_close(with_bc["loss_bc"], by_hand)
    torch.testing.assert_close(with_bc["loss_actor"], plain["loss_actor"] + 2.5 * by_hand)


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


def test_cone_waypoint_offsets_are_in_cone_radii_at_the_target_altitude():
    env, td = one_uav_one_user()
    waypoint = WaypointMotion(env, "cone", 25.0)
    command = torch.tensor([[[0.5, -0.5, -0.5]]])  # altitude 5 + 95 * 0.25 = 28.75 m
    altitude = 5.0 + 95.0 * 0.25
    radius = altitude * math.tan(math.radians(60.0))
    target = waypoint.target(td, command)
    torch.testing.assert_close(target, torch.tensor([[[35.0 + 0.5 * radius, 25.0 - 0.5 * radius, altitude]]]))
    torch.testing.assert_close(waypoint.command(td, target), command)
