"""Motion of UAVs and users, slot by slot (``uavvlc/env/kinematics.py``, SPEC 2): the motion limits
over long random rollouts, v_max per axis, uniform acceleration while unsaturated, the user
mobility models and Gauss-Markov's memory; and the sparse confinement (only the entities near the
boundary corrected) against confining everyone."""

import math

import pytest
import torch

from helpers import F64, action_for, make_env, random_rollout, start_from, step_with
from layouts import DOUBLE
from uavvlc.config import ScenarioConfig
from uavvlc.env.kinematics import confine_uav, reflect_users, uav_slot, user_slot


@pytest.mark.parametrize("motion", ["constant_acceleration", "constant_velocity", "constant_velocity_bounded"])
def test_motion_limits_hold_over_long_random_rollouts(motion):
    cfg = dict(motion=motion, decisions_per_frame=2, frames_per_episode=1000)
    env = make_env(16, **cfg)
    td = random_rollout(env, 250)
    state = td["next", "state"]
    vel, acc, pos = state["uav_velocity"], state["uav_acceleration"], state["uav_position"]
    # per axis |v| <= v_max, except right after a boundary hit: dropping the outward part of the
    # velocity can turn speed from one axis into the other (the norm only shrinks)
    assert (vel.norm(dim=-1) <= 10.0 * math.sqrt(3) + 1e-4).all()
    no_hit = td["next", "info", "boundary_hits"].squeeze(-1) == 0
    assert (vel[no_hit].abs() <= 10.0 + 1e-5).all()
    assert (acc.abs() <= 2.0 + 1e-6).all()
    horizontal = (pos[..., :2] - 25.0).norm(dim=-1)
    assert (horizontal <= 50.0 + 1e-3).all()
    assert (pos[..., 2] >= 5.0).all() and (pos[..., 2] <= 100.0).all()
    users = state["user_position"]
    assert ((users[..., :2] - 25.0).norm(dim=-1) <= 50.0 + 1e-3).all()
    assert (users[..., 2] == 0).all()
    assert (state["user_velocity"][..., :2].norm(dim=-1) <= 5.0 * math.sqrt(2) + 1e-4).all()
    assert td["next", "info", "boundary_hits"].sum() > 0  # the limits were actually exercised
    if motion != "constant_acceleration":
        assert (acc == 0).all()


def test_velocity_saturates_at_v_max_per_axis_under_full_throttle():
    # from rest at 2 m/s^2 a UAV reaches 10 m/s after 5 s; it starts at the centre, low, climbing
    # along the vertical (95 m of room: 5 s of acceleration cover 25 m, 1 s more at 10 m/s)
    env = make_env(1, num_uavs=1, num_users=1, decisions_per_frame=1, frames_per_episode=100, **F64)
    td = start_from(env, uav_position=torch.tensor([[[25.0, 25.0, 5.0]]]))
    speeds = []
    for _ in range(60):  # 6 s
        td = step_with(env, td, action_for(env.cfg, 1, accel=torch.tensor([0.0, 0.0, 1.0])))
        speeds.append(td["state", "uav_velocity"][0, 0, 2].item())
    assert speeds[10] == pytest.approx(2.2, abs=1e-9)  # 1.1 s of 2 m/s^2
    assert speeds[48] < 10.0 and speeds[49] == pytest.approx(10.0, abs=1e-9)  # 5 s
    assert max(speeds) == 10.0 and speeds[-1] == 10.0  # clipped, exactly
    assert td["state", "uav_position"][0, 0, 2].item() == pytest.approx(5.0 + 25.0 + 10.0, abs=1e-4)


def test_gauss_markov_user_velocity_is_stationary_with_memory():
    # v' = alpha_u v + sqrt(1 - alpha_u^2) sigma_u eps per frame: from rest the per-axis spread
    # tends to sigma_u = 2 m/s (the 5 m/s clip is 2.5 sigma, rarely hit) and the lag-1 (one frame)
    # correlation to alpha_u = 0.8; with memory 0 the frames are independent
    for memory in (0.8, 0.0):
        scenario = dict(decisions_per_frame=1, slots_per_frame=1, frames_per_episode=100, **F64)
        env = make_env(256, num_uavs=1, num_users=8, gauss_markov_memory=memory, **scenario)
        vel = random_rollout(env, 60)["next", "state", "user_velocity"][..., :2]  # [B, frames, M, 2]
        steady = vel[:, 20:]  # after the start from rest has faded (0.8^20 ~ 0.01)
        assert steady.std().item() == pytest.approx(2.0, rel=0.05)
        a, b = steady[:, :-1].flatten(), steady[:, 1:].flatten()
        lag1 = torch.corrcoef(torch.stack([a, b]))[0, 1].item()
        assert lag1 == pytest.approx(memory, abs=0.03)


def test_uniform_acceleration_is_exact_while_unsaturated():
    env = make_env(1, num_uavs=1, num_users=1, decisions_per_frame=1, **F64)  # one step = one frame
    td = start_from(env, uav_position=torch.tensor([[[25.0, 25.0, 50.0]]]))
    out = step_with(env, td, action_for(env.cfg, 1, accel=1.0))
    t = 0.1  # 100 slots of 1 ms
    torch.testing.assert_close(out["state", "uav_velocity"], torch.full((1, 1, 3), 2.0 * t, dtype=torch.float64))
    moved = out["state", "uav_position"] - td["state", "uav_position"]
    torch.testing.assert_close(moved, torch.full((1, 1, 3), 0.5 * 2.0 * t**2, dtype=torch.float64))


def test_user_mobility_models():
    for mobility in ("gauss_markov", "random_walk", "static"):
        env = make_env(8, user_mobility=mobility, decisions_per_frame=2)
        vel = random_rollout(env, 6)["next", "state", "user_velocity"]
        assert (vel[..., 2] == 0).all()
        assert (vel.abs() <= 5.0 + 1e-6).all()
        if mobility == "static":
            assert (vel == 0).all()
        else:
            assert vel.abs().max() > 0.1
            # redrawn only at frame starts: the speeds of steps 1, 3, 5 are those of steps 0, 2, 4
            # (a reflection at the disk's edge may turn a velocity, never change its speed)
            speed = vel.norm(dim=-1)
            torch.testing.assert_close(speed[:, 1::2], speed[:, 0::2])
            assert not torch.allclose(speed[:, 2], speed[:, 0])


def boundary_states(cfg: ScenarioConfig, batch: int, count: int, seed: int):
    """Positions ``[batch, count, 3]`` on both sides of the rim, ceiling and floor, fast outwards."""
    gen = torch.Generator().manual_seed(seed)
    angle = torch.rand(batch, count, generator=gen, dtype=DOUBLE) * 2 * math.pi
    radius = cfg.area_radius * (1 + (torch.rand(batch, count, generator=gen, dtype=DOUBLE) - 0.7) * 1e-3)
    z = cfg.altitude_min + (cfg.altitude_max - cfg.altitude_min) * torch.rand(batch, count, generator=gen, dtype=DOUBLE)
    z[:, ::3] = cfg.altitude_max + (torch.rand(batch, count, generator=gen, dtype=DOUBLE)[:, ::3] - 0.5) * 1e-3
    position = torch.stack(
        [cfg.area_center_x + radius * angle.cos(), cfg.area_center_y + radius * angle.sin(), z], dim=-1
    )
    velocity = (torch.rand(batch, count, 3, generator=gen, dtype=DOUBLE) * 2 - 1) * cfg.max_velocity_axis
    velocity[..., :2] += 5.0 * torch.stack([angle.cos(), angle.sin()], dim=-1)  # outwards
    return position, velocity.clamp(-cfg.max_velocity_axis, cfg.max_velocity_axis)


def test_sparse_confinement_equals_confining_everyone():
    cfg = ScenarioConfig(dtype="float64")
    dt, vmax = cfg.slot_duration, cfg.max_velocity_axis
    position, velocity = boundary_states(cfg, 64, 3, seed=0)
    acceleration = torch.rand(64, 3, 3, generator=torch.Generator().manual_seed(1), dtype=DOUBLE) * 4 - 2
    new_velocity = (velocity + acceleration * dt).clamp(-vmax, vmax)
    want_position, want_velocity, want_hit = confine_uav(
        cfg, position + (velocity + new_velocity) * (0.5 * dt), new_velocity
    )
    got_position, got_velocity, got_hit = uav_slot(cfg, position, velocity, acceleration)
    assert want_hit.any() and not want_hit.all()
    assert torch.equal(got_hit, want_hit)
    assert torch.equal(got_position, want_position) and torch.equal(got_velocity, want_velocity)

    position, velocity = boundary_states(cfg, 64, 9, seed=2)
    position[..., 2] = 0.0
    velocity[..., 2] = 0.0
    before = velocity.clone()
    want_position, want_velocity = reflect_users(cfg, position + velocity * dt, velocity)
    got_position, got_velocity = user_slot(cfg, position, velocity)
    assert not torch.equal(want_velocity, velocity)  # some users were reflected
    assert torch.equal(got_position, want_position) and torch.equal(got_velocity, want_velocity)
    assert torch.equal(velocity, before)  # the input is left alone
