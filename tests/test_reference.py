"""Plain checks of the scalar reference (``tests/reference.py``) against SPEC's figures and rules:
the reference the differential tests (``tests/env/test_dynamics.py``) hold the env to."""

from __future__ import annotations

import math

import pytest

import reference as ref
from uavvlc.config import ScenarioConfig


def cfg_of(**kw):
    base = {"dtype": "float64", "user_mobility": "static"}
    base.update(kw)
    return ScenarioConfig(**base).validate()


def state_of(uavs, users, *, uav_vel=None, uav_acc=None, user_vel=None, slot=0):
    return {
        "uav_position": [list(map(float, p)) for p in uavs],
        "uav_velocity": uav_vel or [[0.0] * 3 for _ in uavs],
        "uav_acceleration": uav_acc or [[0.0] * 3 for _ in uavs],
        "user_position": [list(map(float, p)) for p in users],
        "user_velocity": user_vel or [[0.0] * 3 for _ in users],
        "slot": slot,
    }


def action_of(cfg, assoc, pow_, acc=None):
    """assoc / pow_: [F][M] raw values."""
    acc = acc or [[0.0] * 3 for _ in range(cfg.num_uavs)]
    return [list(acc[f]) + list(assoc[f]) + list(pow_[f]) for f in range(cfg.num_uavs)]


def u_for_power(p, p_max=12.0):
    return 2.0 * p / p_max - 1.0


def test_gain_straight_above_20m():
    cfg = cfg_of()
    h = ref.channel_gain(cfg, [25.0, 25.0, 20.0], [25.0, 25.0, 0.0])
    assert h == pytest.approx(2.387e-7, rel=2e-4)
    assert cfg.channel.concentrator_gain == pytest.approx(3.0)


def test_snr_and_rate_4w_no_interference():
    cfg = cfg_of(num_uavs=1, num_users=1, slots_per_frame=10, decisions_per_frame=10)
    st = state_of([[25, 25, 20]], [[25, 25, 0]])
    out = ref.reference_step(cfg, st, action_of(cfg, [[1.0]], [[u_for_power(4.0)]]))
    assert out["association"] == [[True]]
    assert out["power"][0][0] == pytest.approx(4.0)
    assert out["sinr"][0][0] == pytest.approx(32.0, rel=2e-3)
    assert out["link_rate"][0][0] == pytest.approx(50.4e6, rel=2e-3)
    assert out["total_rate"] == pytest.approx(out["link_rate"][0][0])
    assert out["interference_intra"] == [[0.0]] and out["interference_inter"] == [[0.0]]


def test_outside_cone_is_exactly_zero_and_edge():
    cfg = cfg_of()
    # 63.4 deg off the vertical
    assert ref.channel_gain(cfg, [25.0, 25.0, 10.0], [45.0, 25.0, 0.0]) == 0.0
    # 59 deg: inside
    x = 10.0 * math.tan(math.radians(59.0))
    assert ref.channel_gain(cfg, [25.0, 25.0, 10.0], [25.0 + x, 25.0, 0.0]) > 0.0
    x = 10.0 * math.tan(math.radians(61.0))
    assert ref.channel_gain(cfg, [25.0, 25.0, 10.0], [25.0 + x, 25.0, 0.0]) == 0.0


def test_out_of_cone_user_not_eligible():
    cfg = cfg_of(num_uavs=1, num_users=2, slots_per_frame=1, decisions_per_frame=1)
    st = state_of([[25, 25, 10]], [[45, 25, 0], [26, 25, 0]])
    out = ref.reference_step(cfg, st, action_of(cfg, [[1.0, 0.5]], [[0.0, 0.0]]))
    assert out["association"] == [[False, True]]
    assert out["power"][0][0] == 0.0
    assert out["served_users"] == 1


def test_reference_rate_and_bounds():
    # [D13] channel (default): straight above a user at z_min = 5 m with 12 W, by hand:
    # h_0 = (1 + 1) * 1e-4 / (2 pi 25) * 1 * 3 = 3.8197e-6, SNR = 0.53^2 h_0^2 12 / 2e-15 = 24,592
    cfg = cfg_of()
    h0 = 2e-4 / (2 * math.pi * 25.0) * 3.0
    assert h0 == pytest.approx(3.8197e-6, rel=1e-4)
    assert ref.reference_rate(cfg) == pytest.approx(10e6 * math.log2(1 + 0.53**2 * h0**2 * 12 / 2e-15))
    assert ref.reference_rate(cfg) == pytest.approx(145.8e6, rel=1e-3)  # SPEC: about 146 Mb/s
    paper = cfg_of(reward_rate_reference="paper")  # eq. 16 literally: about 524 Mb/s
    assert ref.reference_rate(paper) == pytest.approx(10e6 * math.log2(1 + 12 / 2e-15))
    assert ref.reference_rate(paper) == pytest.approx(524.5e6, rel=1e-3)
    h_lo, h_hi = ref.gain_bounds(cfg)
    assert h_hi == pytest.approx(ref.channel_gain(cfg, [0, 0, 5.0], [0, 0, 0]))
    x = 100.0 * math.tan(math.radians(60.0)) * (1 - 1e-9)
    assert h_lo == pytest.approx(ref.channel_gain(cfg, [0, 0, 100.0], [x, 0, 0]), rel=1e-6)


def test_association_cap_and_ties_lowest_user_index():
    cfg = cfg_of(num_uavs=1, num_users=5, max_users_per_uav=3)
    gains = [[1e-7] * 5]
    act = [[0, 0, 0] + [1.0, 0.5, 1.0, 1.0, 1.0] + [0.0] * 5]
    rho, _ = ref.allocate(cfg, gains, act)
    assert rho == [[True, False, True, True, False]]
    act = [[0, 0, 0] + [0.0, -0.5, 0.2, 0.0, 0.1] + [0.0] * 5]
    rho, _ = ref.allocate(cfg, gains, act)
    assert rho == [[False, False, True, False, True]]  # u_assoc > 0 only


def test_comp_off_keeps_largest_gain_ties_lowest_uav():
    cfg = cfg_of(num_uavs=3, num_users=2, comp=False)
    gains = [[1e-7, 2e-7], [3e-7, 2e-7], [2e-7, 1e-7]]
    act = [[0, 0, 0, 1.0, 1.0, 0.0, 0.0] for _ in range(3)]
    rho, p = ref.allocate(cfg, gains, act)
    assert rho == [[False, True], [True, False], [False, False]]
    assert p[2] == [0.0, 0.0]
    cfg = cfg_of(num_uavs=3, num_users=2, comp=True)
    rho, _ = ref.allocate(cfg, gains, act)
    assert rho == [[True, True]] * 3


def test_power_clip_and_budgets():
    cfg = cfg_of(num_uavs=4, num_users=3)
    gains = [[1e-7] * 3 for _ in range(4)]
    # UAV 0: u_pow = -1 -> 0 clipped to p_min; UAV 1: 3 x 12 W -> per-UAV scale 1/3
    act = [
        [0, 0, 0, 1, -1, -1, -1.0, 0, 0],
        [0, 0, 0, 1, 1, 1, 1.0, 1.0, 1.0],
        [0, 0, 0, 1, 1, 1, 1.0, 1.0, 1.0],
        [0, 0, 0, 1, 1, 1, 1.0, 1.0, 1.0],
    ]
    rho, p = ref.allocate(cfg, gains, act)
    assert p[0][1:] == [0.0, 0.0]
    total = 0.1 + 3 * 12.0
    s = 36.0 / total
    assert p[0][0] == pytest.approx(0.1 * s)
    for f in (1, 2, 3):
        assert p[f] == [pytest.approx(4.0 * s)] * 3
    assert sum(map(sum, p)) == pytest.approx(36.0)


def test_noma_weaker_user_hears_stronger():
    cfg = cfg_of(num_uavs=1, num_users=3, slots_per_frame=1, decisions_per_frame=1)
    # user 0 straight below (strongest), user 1 off-axis, user 2 at user 0's spot (equal gain)
    st = state_of([[25, 25, 20]], [[25, 25, 0], [35, 25, 0], [25, 25, 0]])
    act = action_of(cfg, [[1.0, 1.0, 1.0]], [[u_for_power(2.0), u_for_power(3.0), u_for_power(4.0)]])
    out = ref.reference_step(cfg, st, act)
    h = out["channel_gain"][0]
    assert h[0] == h[2] > h[1]
    mu2 = 0.53**2
    assert out["interference_intra"][0][0] == 0.0  # equal gains do not interfere
    assert out["interference_intra"][0][2] == 0.0
    assert out["interference_intra"][0][1] == pytest.approx(mu2 * h[1] ** 2 * (2.0 + 4.0))
    gamma1 = mu2 * 3.0 * h[1] ** 2 / (out["interference_intra"][0][1] + 2e-15)
    assert out["sinr"][0][1] == pytest.approx(gamma1)
    assert out["link_rate"][0][1] == pytest.approx(10e6 * math.log2(1 + gamma1))


def test_inter_cell_interference_and_comp_rate_sum():
    for ici in (False, True):
        cfg = cfg_of(
            num_uavs=2,
            num_users=2,
            slots_per_frame=1,
            decisions_per_frame=1,
            channel={"inter_cell_interference": ici},
        )
        st = state_of([[20, 25, 30], [30, 25, 30]], [[22, 25, 0], [28, 25, 0]])
        # UAV 0 serves both users, UAV 1 serves user 1 only
        act = action_of(cfg, [[1.0, 1.0], [-1.0, 1.0]], [[u_for_power(3.0)] * 2, [0.0, u_for_power(5.0)]])
        out = ref.reference_step(cfg, st, act)
        h = out["channel_gain"]
        mu2 = 0.53**2
        # user 0 is not served by UAV 1: it hears all of UAV 1's power
        assert out["interference_inter"][0][0] == pytest.approx(mu2 * h[1][0] ** 2 * 5.0)
        assert out["interference_inter"][0][1] == 0.0  # user 1 is served by UAV 1 too
        assert out["interference_inter"][1][1] == 0.0
        assert out["interference_inter"][1][0] == pytest.approx(mu2 * h[0][0] ** 2 * 6.0)
        assert out["comp_users"] == 1 and out["served_users"] == 2
        assert out["user_rate"][1] == pytest.approx(out["link_rate"][0][1] + out["link_rate"][1][1])
        i00 = out["interference_intra"][0][0] + (out["interference_inter"][0][0] if ici else 0.0)
        assert out["sinr"][0][0] == pytest.approx(mu2 * 3.0 * h[0][0] ** 2 / (i00 + 2e-15))
        # [D12] rev. 2: the global reward counts the interference that enters each served link's
        # SINR: I_inter only with the switch on
        g = 0.0
        for f, m in ((0, 0), (0, 1), (1, 1)):
            i = out["interference_intra"][f][m] + (out["interference_inter"][f][m] if ici else 0.0)
            g += math.log2(1 + i / 2e-15)
        assert out["global_reward"] == pytest.approx(-g / 2)
        if not ici:  # user 0 (UAV 0's weaker user) hears user 1's 3 W; UAV 1's only user hears nothing
            assert out["interference_intra"][1][1] == 0.0
            intra = mu2 * h[0][0] ** 2 * 3.0 if h[0][1] > h[0][0] else mu2 * h[0][1] ** 2 * 3.0
            assert out["global_reward"] == pytest.approx(-math.log2(1 + intra / 2e-15) / 2)


def test_local_reward_and_outage():
    cfg = cfg_of(num_uavs=1, num_users=2, slots_per_frame=3, decisions_per_frame=1, alpha=0.6)
    st = state_of([[25, 25, 20]], [[25, 25, 0], [26, 25, 0]])
    out = ref.reference_step(cfg, st, action_of(cfg, [[1.0, -1.0]], [[0.0, 0.0]]))
    assert out["outage_fraction"] == pytest.approx(0.5)
    r = 0.6 * out["link_rate"][0][0] / ref.reference_rate(cfg) - 0.4 * 6.0 / 12.0 - 2.0 * 0.5  # kappa = 2
    assert out["reward"][0] == pytest.approx(r)
    cfg2 = cfg_of(num_uavs=1, num_users=2, slots_per_frame=3, decisions_per_frame=1, alpha=0.6, global_reward="team")
    out2 = ref.reference_step(cfg2, st, action_of(cfg2, [[1.0, -1.0]], [[0.0, 0.0]]))
    assert out2["global_reward"] == pytest.approx(out2["reward"][0])


def test_outage_per_slot_user_leaves_cone_mid_step():
    # UAV flying fast away: user near the cone edge leaves it during the step
    cfg = cfg_of(num_uavs=1, num_users=1, slots_per_frame=10, decisions_per_frame=1, motion="constant_velocity")
    z = 10.0
    x_edge = z * math.tan(math.radians(60.0))
    st = state_of([[25.0, 25.0, z]], [[25.0 + x_edge - 0.025, 25.0, 0.0]])
    # v_x = -10 m/s: moves 1 cm per slot away from the user -> in cone for slots 0..2
    act = action_of(cfg, [[1.0]], [[0.0]], acc=[[-1.0, 0.0, 0.0]])
    out = ref.reference_step(cfg, st, act)
    assert out["association"] == [[True]]
    assert out["outage_fraction"] == pytest.approx(0.7)
    assert 0 < out["link_rate"][0][0]
    assert out["uav_velocity"][0] == [-10.0, 0.0, 0.0]
    assert out["uav_position"][0][0] == pytest.approx(25.0 - 0.1)


def test_constant_acceleration_frame_start_and_mid_frame():
    cfg = cfg_of(num_uavs=1, num_users=1, slots_per_frame=20, decisions_per_frame=2)
    st = state_of([[25, 25, 50]], [[25, 25, 0]], uav_vel=[[1.0, 0.0, 0.0]])
    act = action_of(cfg, [[0.0]], [[0.0]], acc=[[0.5, -1.0, 1.2]])
    out = ref.reference_step(cfg, st, act)
    assert out["uav_acceleration"] == [[1.0, -2.0, 2.0]]
    t = 10 * 1e-3
    assert out["uav_velocity"][0] == pytest.approx([1.0 + t, -2 * t, 2 * t])
    assert out["uav_position"][0] == pytest.approx([25 + t + 0.5 * t * t, 25 - t * t, 50 + t * t])
    assert out["slot"] == 10
    # mid-frame: u_acc ignored, acceleration carried
    out2 = ref.reference_step(cfg, {**st, "slot": 10}, act)
    assert out2["uav_acceleration"] == [[0.0, 0.0, 0.0]]
    assert out2["uav_position"][0] == pytest.approx([25 + t, 25, 50])
    assert out2["observation"][0][-2:] == [0.0, 1.0]  # next step is a frame start
    assert out["observation"][0][-2:] == [0.5, 0.0]


def test_bounded_constant_velocity_changes_by_one_frame_of_acceleration():
    # [D3b]: v = clip(v_prev + a_max N delta u, ±v_max): a frame of 100 slots of 1 ms at 2 m/s^2
    # changes each axis by at most 0.2 m/s; the velocity is then held (a = 0) for the frame
    cfg = cfg_of(num_uavs=1, num_users=1, motion="constant_velocity_bounded", decisions_per_frame=10)
    st = state_of([[25, 25, 50]], [[25, 25, 0]], uav_vel=[[1.0, 0.0, 9.9]], uav_acc=[[2.0, 2.0, 2.0]])
    act = action_of(cfg, [[0.0]], [[0.0]], acc=[[0.5, -1.0, 1.0]])
    out = ref.reference_step(cfg, st, act)
    assert out["uav_velocity"][0] == pytest.approx([1.1, -0.2, 10.0])
    assert out["uav_acceleration"] == [[0.0, 0.0, 0.0]]
    t = 10 * 1e-3  # the step's 10 slots at the new velocity
    assert out["uav_position"][0] == pytest.approx([25 + 1.1 * t, 25 - 0.2 * t, 50 + 10.0 * t])
    # mid-frame the command is ignored and the velocity held (any acceleration in the state dropped)
    out2 = ref.reference_step(cfg, {**st, "uav_velocity": out["uav_velocity"], "slot": 10}, act)
    assert out2["uav_velocity"][0] == pytest.approx([1.1, -0.2, 10.0])
    assert out2["uav_acceleration"] == [[0.0, 0.0, 0.0]]
    # unbounded constant velocity jumps to v_max * u at once
    free = cfg_of(num_uavs=1, num_users=1, motion="constant_velocity", decisions_per_frame=10)
    assert ref.reference_step(free, st, act)["uav_velocity"][0] == pytest.approx([5.0, -10.0, 10.0])


def test_velocity_saturates_per_axis():
    cfg = cfg_of(num_uavs=1, num_users=1, slots_per_frame=10, decisions_per_frame=1)
    st = state_of([[25, 25, 50]], [[25, 25, 0]], uav_vel=[[9.995, -9.999, 0.0]])
    out = ref.reference_step(cfg, st, action_of(cfg, [[0.0]], [[0.0]], acc=[[1, -1, 0]]))
    assert out["uav_velocity"][0] == [10.0, -10.0, 0.0]


def test_confinement_rim_and_ceiling():
    cfg = cfg_of(num_uavs=1, num_users=1, slots_per_frame=10, decisions_per_frame=1)
    # 1 cm inside the rim (direction 45 deg), flying outward at 10 m/s, 5 mm below the ceiling
    r = 50.0 - 0.01
    c = math.sqrt(0.5)
    st = state_of(
        [[25 + r * c, 25 + r * c, 99.995]],
        [[25, 25, 0]],
        uav_vel=[[10 * c + 1.0, 10 * c - 1.0, 10.0]],
    )
    out = ref.reference_step(cfg, st, action_of(cfg, [[0.0]], [[0.0]]))
    q = out["uav_position"][0]
    assert math.hypot(q[0] - 25, q[1] - 25) == pytest.approx(50.0, abs=1e-9)
    assert q[2] == 100.0
    vx, vy, vz = out["uav_velocity"][0]
    assert vz == 0.0
    ux, uy = (q[0] - 25) / 50.0, (q[1] - 25) / 50.0
    assert vx * ux + vy * uy == pytest.approx(0.0, abs=1e-9)  # outward radial part removed
    assert math.hypot(vx, vy) == pytest.approx(math.sqrt(2.0), rel=1e-3)  # tangential part kept
    # the crossing slot (rim and ceiling at once) counts once; then, put on the rim with a
    # tangential velocity, it leaves again every slot by O((v dt)^2 / r) and is put back
    assert out["boundary_hits"] == 10


def test_confinement_counts_per_uav_slot():
    cfg = cfg_of(num_uavs=2, num_users=1, slots_per_frame=10, decisions_per_frame=1)
    st = state_of(
        [[25.0, 25.0, 5.002], [25.0, 25.0, 50.0]],
        [[25, 25, 0]],
        uav_vel=[[0.0, 0.0, -1.0], [0.0, 0.0, 0.0]],
    )
    out = ref.reference_step(cfg, st, action_of(cfg, [[0.0], [0.0]], [[0.0], [0.0]], acc=[[0, 0, -1], [0, 0, 0]]))
    # UAV 0 reaches the floor in slot 1 and is pushed into it (a_z < 0) every slot after
    assert out["uav_position"][0][2] == 5.0
    assert out["uav_velocity"][0][2] == 0.0
    assert out["boundary_hits"] == 9


def test_user_reflection_and_velocity_redraw():
    cfg = cfg_of(
        num_uavs=1,
        num_users=1,
        slots_per_frame=10,
        decisions_per_frame=1,
        user_mobility="gauss_markov",
        gauss_markov_memory=1.0,
    )
    st = state_of([[25, 25, 50]], [[25 + 49.996, 25, 0]], user_vel=[[7.0, 1.0, 0.0]])
    out = ref.reference_step(cfg, st, action_of(cfg, [[0.0]], [[0.0]]))
    # redraw: v unchanged then clipped per axis to 5; reflected at the rim after 1 slot
    ux, uy, uz = out["user_velocity"][0]
    assert uz == 0.0
    assert math.hypot(ux, uy) == pytest.approx(math.hypot(5.0, 1.0))
    assert ux < 0
    w = out["user_position"][0]
    assert math.hypot(w[0] - 25, w[1] - 25) < 50.0
    # static: zero velocity at a frame start
    cfg_s = cfg_of(num_uavs=1, num_users=1, slots_per_frame=10, decisions_per_frame=1)
    out = ref.reference_step(cfg_s, st, action_of(cfg_s, [[0.0]], [[0.0]]))
    assert out["user_velocity"][0] == [0.0, 0.0, 0.0]
    assert out["user_position"][0] == st["user_position"][0]


def test_random_redraws_not_implemented():
    st = state_of([[25, 25, 50]], [[25, 25, 0]])
    for kw in ({"user_mobility": "gauss_markov"}, {"user_mobility": "random_walk"}):
        cfg = cfg_of(num_uavs=1, num_users=1, **kw)
        with pytest.raises(NotImplementedError):
            ref.reference_step(cfg, st, action_of(cfg, [[0.0]], [[0.0]]))
        # mid-frame: no draw needed
        ref.reference_step(cfg, {**st, "slot": cfg.slots_per_decision}, action_of(cfg, [[0.0]], [[0.0]]))


def test_observation_layout_and_range():
    cfg = cfg_of(num_uavs=2, num_users=3)
    st = state_of(
        [[25, 25, 5], [70, 25, 100]],
        [[25, 25, 0], [0, 25, 0], [74, 30, 0]],
        uav_vel=[[10, -5, 0], [0, 0, -10]],
        user_vel=[[5, -2.5, 0], [0, 0, 0], [1, 1, 0]],
        slot=30,
    )
    obs = ref.observation(cfg, st)
    assert len(obs) == 2 and all(len(o) == ref.observation_size(cfg) for o in obs)
    o = obs[1]
    assert o[0:6] == [0.0, 0.0, 0.05, 0.9, 0.0, 1.0]
    assert o[6:12] == [1.0, -0.5, 0.0, 0.0, 0.0, -1.0]
    assert o[12:14] == [0.0, 1.0]
    assert o[14:20] == [0.0, 0.0, -0.5, 0.0, 0.98, 0.1]
    assert o[20:26] == [1.0, -0.5, 0.0, 0.0, 0.2, 0.2]
    gains = o[26:32]
    assert gains[0] == 1.0  # straight down from z_min: h_hi
    assert gains[1] == -1.0  # 25 m off at 5 m altitude: out of cone
    assert gains == obs[0][26:32]
    assert o[32:38] == [0.0] * 6
    assert o[38:] == [0.3, 0.0]
    assert all(-1.0 <= x <= 1.0 for x in o)
    assert ref.interference_feature(cfg, 0.0) == 0.0
    _, h_hi = ref.gain_bounds(cfg)
    worst = 0.53**2 * h_hi**2 * cfg.max_total_power
    assert ref.interference_feature(cfg, worst) == pytest.approx(1.0)
