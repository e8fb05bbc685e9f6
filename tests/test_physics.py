"""The SPEC's sanity figures and the invariants of motion, allocation and rewards."""

import math

import pytest
import torch

from helpers import action_for, make_env, start_from, step_with
from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env.channel import channel_gain

F64 = {"dtype": "float64"}


def one_link(altitude=20.0, offset=0.0, **scenario):
    """One UAV right above (or ``offset`` m beside) one user at the disk's centre."""
    env = make_env(1, num_uavs=1, num_users=1, user_mobility="static", **F64, **scenario)
    td = start_from(
        env,
        uav_position=torch.tensor([[[25.0 + offset, 25.0, altitude]]]),
        user_position=torch.tensor([[[25.0, 25.0, 0.0]]]),
    )
    return env, td


def test_channel_gain_straight_down_20m():
    _, td = one_link(20.0)
    assert td["info", "channel_gain"].item() == pytest.approx(2.387e-7, rel=1e-3)


def test_channel_gain_is_exactly_zero_outside_the_cone():
    cfg = ScenarioConfig(**F64)
    uav = torch.tensor([[25.0, 25.0, 10.0]], dtype=torch.float64)
    inside = 10.0 * math.tan(math.radians(59.9))
    outside = 10.0 * math.tan(math.radians(60.1))
    users = torch.tensor([[25.0 + inside, 25.0, 0.0], [25.0 + outside, 25.0, 0.0]], dtype=torch.float64)
    gain = channel_gain(cfg.channel, uav, users)
    assert gain[0, 0] > 0 and gain[0, 1] == 0.0


def test_snr_and_rate_at_4_watts():
    env, td = one_link(20.0)
    power_action = 2 * 4.0 / env.cfg.max_uav_power - 1  # p = p_max (u + 1) / 2 = 4 W
    out = step_with(env, td, action_for(env.cfg, 1, assoc=1.0, power=power_action))
    assert out["info", "power"].item() == pytest.approx(4.0)
    assert out["info", "sinr"].item() == pytest.approx(32.0, rel=0.02)
    assert out["info", "link_rate"].item() == pytest.approx(50.4e6, rel=0.01)
    assert out["info", "interference_intra"].item() == 0.0


def test_lone_user_has_no_interference():
    env, td = one_link(30.0, offset=5.0, channel={"inter_cell_interference": True})
    out = step_with(env, td, action_for(env.cfg, 1, assoc=1.0, power=1.0))
    assert out["info", "interference_intra"].item() == 0.0
    assert out["info", "interference_inter"].item() == 0.0
    assert out["info", "sinr"].item() > 0


def random_rollout(env, steps, generator_seed=0):
    torch.manual_seed(generator_seed)
    return env.rollout(steps, break_when_any_done=False)


def test_strongest_user_of_each_uav_hears_no_intra_cell_interference():
    env = make_env(8, num_uavs=3, num_users=9, decisions_per_frame=100, **F64)
    info = random_rollout(env, 40)["next", "info"]
    gain, assoc, intra = info["channel_gain"], info["association"], info["interference_intra"]
    served_gain = torch.where(assoc, gain, torch.zeros_like(gain))
    strongest = served_gain.argmax(-1, keepdim=True)
    has_users = assoc.any(-1, keepdim=True)
    # with one slot per step the step-start gain is the gain of the (only) slot
    strongest_intra = intra.gather(-1, strongest)
    assert (strongest_intra[has_users] == 0).all()
    # and a weaker served user of a UAV with a stronger served user does hear some
    weaker = assoc & (gain < served_gain.max(-1, keepdim=True).values)
    assert (intra[weaker] > 0).all() and weaker.any()


def test_comp_off_serves_each_user_once_with_the_best_channel():
    cfg = dict(num_uavs=3, num_users=6, comp=False, **F64)
    env = make_env(16, **cfg)
    td = start_from(
        env,
        uav_position=torch.tensor([[25.0, 25.0, 30.0], [30.0, 25.0, 40.0], [20.0, 28.0, 35.0]]).expand(16, 3, 3),
    )
    out = step_with(env, td, action_for(env.cfg, 16, assoc=1.0, power=0.0))
    assoc, gain = out["info", "association"], out["info", "channel_gain"]
    assert (assoc.sum(-2) <= 1).all()
    best = gain.argmax(-2)
    served = assoc.any(-2)
    assert torch.equal(assoc.to(torch.int64).argmax(-2)[served], best[served])
    # with CoMP on, the same actions serve users several times
    env_on = make_env(16, num_uavs=3, num_users=6, **F64)
    out_on = step_with(env_on, td, action_for(env_on.cfg, 16, assoc=1.0, power=0.0))
    assert (out_on["info", "association"].sum(-2) >= 2).any()
    assert (out_on["info", "comp_users"] >= 1).any() and (out["info", "comp_users"] == 0).all()


def test_association_cap_and_field_of_view():
    env = make_env(6, num_uavs=2, num_users=12, max_users_per_uav=3)
    info = random_rollout(env, 30)["next", "info"]
    assert (info["association"].sum(-1) <= 3).all()
    assert (info["channel_gain"][info["association"]] > 0).all()


def test_power_floor_and_budgets_hold():
    env = make_env(16, num_uavs=3, num_users=9, max_uav_power=12.0, max_total_power=20.0)
    info = random_rollout(env, 60)["next", "info"]
    power, assoc = info["power"], info["association"]
    assert (power[~assoc] == 0).all()
    assert (power.sum(-1) <= 12.0 * (1 + 1e-6)).all()
    assert (info["total_power"] <= 20.0 * (1 + 1e-6)).all()
    assert torch.allclose(info["total_power"].squeeze(-1), power.sum((-2, -1)))
    # the floor holds on links the budgets did not scale
    unscaled = (power.sum((-2, -1), keepdim=True) < 20.0 * (1 - 1e-6)) & (power.sum(-1, keepdim=True) < 12 - 1e-4)
    assert (power[assoc & unscaled] >= 0.1 - 1e-6).all()


def test_budget_scaling_is_exact():
    env = make_env(1, num_uavs=3, num_users=9, max_total_power=20.0, **F64)
    td = start_from(env, uav_position=torch.tensor([[[25.0, 25.0, 60.0], [26.0, 25.0, 60.0], [25.0, 26.0, 60.0]]]))
    out = step_with(env, td, action_for(env.cfg, 1, assoc=1.0, power=1.0))  # 3 users x 12 W per UAV
    power = out["info", "power"]
    # 12 W each, then 36 W scaled down to 20 W
    assert torch.allclose(power.sum(-1), torch.full((1, 3), 20.0 / 3, dtype=torch.float64))
    assert torch.allclose(power[out["info", "association"]], torch.tensor(20.0 / 9, dtype=torch.float64))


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


def test_acceleration_changes_only_at_frame_starts():
    env = make_env(4, decisions_per_frame=5, frames_per_episode=4)
    td = random_rollout(env, 20)
    acc = td["next", "state", "uav_acceleration"]
    changed = (acc[:, 1:] != acc[:, :-1]).any(-1).any(-1)  # [B, steps-1]: step i+1 differs from i
    step_index = torch.arange(1, 20)
    assert not changed[:, step_index % 5 != 0].any()
    assert changed[:, step_index % 5 == 0].all()
    # and it equals a_max * u_acc of the frame's first action
    first = td["agents", "action"][:, ::5, :, :3].clamp(-1, 1) * 2.0
    torch.testing.assert_close(acc[:, ::5], first)


def test_constant_velocity_sets_velocity_at_frame_start():
    env = make_env(2, motion="constant_velocity", decisions_per_frame=5, **F64)
    td = start_from(env, uav_position=torch.tensor([[25.0, 25.0, 50.0]]).expand(2, 3, 3).clone())
    out = step_with(env, td, action_for(env.cfg, 2, accel=0.5))
    torch.testing.assert_close(out["state", "uav_velocity"], torch.full((2, 3, 3), 5.0, dtype=torch.float64))
    torch.testing.assert_close(
        out["state", "uav_position"] - td["state", "uav_position"],
        torch.full((2, 3, 3), 5.0 * 0.02, dtype=torch.float64),  # N/K = 20 slots of 1 ms at 5 m/s
    )
    assert (out["state", "uav_acceleration"] == 0).all()


def test_bounded_constant_velocity_changes_by_at_most_one_frame_of_acceleration():
    # [D3b]: at a frame start v = clip(v + 2 m/s^2 * 0.1 s * u, ±10): at most 0.2 m/s per axis
    env = make_env(16, motion="constant_velocity_bounded", decisions_per_frame=5, **F64)
    td = random_rollout(env, 40)  # 8 frames
    vel = td["next", "state", "uav_velocity"]  # [B, steps, F, 3]
    no_hit = (td["next", "info", "boundary_hits"] == 0).squeeze(-1)
    before = torch.cat([torch.zeros_like(vel[:, :1]), vel[:, :-1]], 1)
    change = (vel - before).abs()
    step_index = torch.arange(40)
    assert (change[:, step_index % 5 == 0][no_hit[:, step_index % 5 == 0]] <= 0.2 + 1e-9).all()
    assert change[:, step_index % 5 == 0].max() > 0.15  # the bound is reached, not undercut
    assert (change[:, step_index % 5 != 0][no_hit[:, step_index % 5 != 0]] == 0).all()  # held
    command = td["agents", "action"][:, 0, :, :3].clamp(-1, 1)
    torch.testing.assert_close(vel[:, 0], 0.2 * command)  # from rest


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


def test_lambertian_order_from_the_half_power_angle():
    from uavvlc.config import ChannelConfig

    # [D5]: m_L = -ln 2 / ln cos(Phi_half); 30 deg gives 4.82, 60 deg gives order 1
    assert ChannelConfig(half_power_angle_deg=30.0).effective_lambertian_order == pytest.approx(4.818, abs=1e-3)
    assert ChannelConfig(half_power_angle_deg=60.0).effective_lambertian_order == pytest.approx(1.0)
    assert ChannelConfig(lambertian_order=3.0).effective_lambertian_order == 3.0
    # and the gain uses it: straight down cos = 1, so h scales with (m_L + 1)
    _, narrow = one_link(20.0, channel={"half_power_angle_deg": 30.0})
    ratio = narrow["info", "channel_gain"].item() / 2.387e-7
    assert ratio == pytest.approx((4.818 + 1) / 2, rel=1e-3)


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


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("rate_reference", ["channel", "paper"])
def test_rewards_follow_spec_6(alpha, rate_reference):
    env = make_env(8, alpha=alpha, reward_rate_reference=rate_reference, **F64)
    td = random_rollout(env, 12)
    nxt = td["next"]
    info = nxt["info"]
    cfg = env.cfg
    noise = cfg.channel.bandwidth * cfg.channel.noise_psd
    if rate_reference == "paper":  # eq. 16 literally
        r_ref = cfg.channel.bandwidth / 2 * math.log2(1 + cfg.max_uav_power / noise)
    else:  # [D13]: the best link, 12 W straight above a user at 5 m: h_0 = 2e-4 * 3 / (2 pi 25)
        h0 = 2e-4 * 3.0 / (2 * math.pi * 25.0)
        r_ref = cfg.channel.bandwidth / 2 * math.log2(1 + 0.53**2 * h0**2 * cfg.max_uav_power / noise)
    expected = (
        alpha * info["link_rate"].sum(-1) / r_ref
        - (1 - alpha) * info["power"].sum(-1) / cfg.max_uav_power
        - 2.0 * info["outage_fraction"]  # kappa = 2 [D11]
    )
    torch.testing.assert_close(nxt["agents", "reward"].squeeze(-1), expected)
    if alpha == 0.0:  # the agents' only aims are low power and the minimum rates
        assert (nxt["agents", "reward"] <= 0).all()
    # the global reward penalises served links' interference in bits and is never positive
    assert (nxt["global_reward"] <= 0).all()


def test_team_global_reward_is_sum_of_local_rewards():
    env = make_env(4, global_reward="team")
    nxt = random_rollout(env, 5)["next"]
    torch.testing.assert_close(nxt["global_reward"], nxt["agents", "reward"].sum(-2))


def test_outage_fraction_counts_users_below_min_rate():
    env = make_env(8, min_user_rate=1e7, decisions_per_frame=100, **F64)
    info = random_rollout(env, 10)["next", "info"]
    expected = (info["user_rate"] < 1e7).double().mean(-1, keepdim=True)
    torch.testing.assert_close(info["outage_fraction"], expected)  # one slot per step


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


BAD_CONFIGS = [
    ({"num_uavs": 0}, "num_uavs"),
    ({"num_users": 0}, "num_users"),
    ({"decisions_per_frame": 7}, "decisions_per_frame"),
    ({"alpha": 1.5}, "alpha"),
    ({"alpha": -0.1}, "alpha"),
    ({"altitude_min": 100.0, "altitude_max": 100.0}, "altitude_max"),
    ({"min_link_power": -1.0}, "min_link_power"),
    ({"max_uav_power": -1.0}, "max_uav_power"),
    ({"max_total_power": -2.0}, "max_total_power"),
    ({"user_mobility": "levy"}, "user_mobility"),
    ({"motion": "teleport"}, "motion"),
]


@pytest.mark.parametrize("overrides,key", BAD_CONFIGS)
def test_bad_config_raises_one_error_naming_key_and_allowed_values(overrides, key):
    with pytest.raises(ConfigError, match=rf"scenario\.{key}=.*allowed") as err:
        make_env(1, **overrides)
    assert "allowed" in str(err.value)


def test_bad_config_lists_every_problem_at_once():
    with pytest.raises(ConfigError) as err:
        ScenarioConfig(num_uavs=0, alpha=2.0, motion="x").validate()
    message = str(err.value)
    assert "num_uavs" in message and "alpha" in message and "constant_velocity" in message


def test_unknown_key_from_node_raises():
    with pytest.raises(ConfigError, match="num_uav"):
        ScenarioConfig.from_node({"num_uav": 3})


def test_paper_preset():
    cfg = ScenarioConfig.paper()
    assert (cfg.decisions_per_frame, cfg.slots_per_frame, cfg.frames_per_episode) == (100, 100, 500)
    assert cfg.slots_per_decision == 1 and cfg.decisions_per_episode == 50_000
