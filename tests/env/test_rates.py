"""NOMA interference, SINR, rates, outage and rewards (``uavvlc/env/rates.py``, SPEC 5, 6): the SPEC's
sanity figures at 4 W, the strongest user of a UAV hears no intra-cell interference, the rewards
of SPEC 6 under both rate references, the outage fraction; and the batch-last layout's link
states and rewards equal the batch-first ones."""

import math

import pytest
import torch

from helpers import F64, action_for, make_env, one_link, random_rollout, step_with
from layouts import DOUBLE, random_links, to_batch_first, to_batch_last
from uavvlc.config import ScenarioConfig
from uavvlc.env.allocation import allocate_power, associate, select_links
from uavvlc.env.layout import BATCH_LAST, LINKS
from uavvlc.env.rates import interference_penalty, link_state, local_reward, outage_share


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


@pytest.mark.parametrize("cap", [2, 9])
@pytest.mark.parametrize("inter", [True, False])
def test_link_state_and_rewards_agree_across_layouts(cap, inter):
    cfg = ScenarioConfig(
        num_uavs=3, num_users=6, max_users_per_uav=cap, dtype="float64", channel={"inter_cell_interference": inter}
    )
    preference, gain = random_links(16, 3, 6, seed=1)
    power_action = torch.rand(16, 3, 6, generator=torch.Generator().manual_seed(2), dtype=DOUBLE) * 2 - 1
    association = associate(cfg, preference, gain)
    power = allocate_power(cfg, power_action, association)
    first = link_state(cfg, gain, association, power)

    picked = select_links(cfg, to_batch_last(preference), to_batch_last(gain), BATCH_LAST)
    power_last = allocate_power(cfg, to_batch_last(power_action), picked.association, BATCH_LAST)
    torch.testing.assert_close(to_batch_first(power_last), power, rtol=1e-12, atol=0)
    for served in (picked.served, None):
        last = link_state(cfg, to_batch_last(gain), picked.association, power_last, BATCH_LAST, served=served)
        for name in ("interference_intra", "interference_inter", "sinr", "link_rate"):
            want = getattr(first, name)
            scale = want.abs().max()
            torch.testing.assert_close(to_batch_first(getattr(last, name)), want, rtol=1e-12, atol=1e-12 * scale)
    outage = outage_share(cfg, first.link_rate.sum(-2))
    outage_last = outage_share(cfg, last.link_rate.sum(-3), BATCH_LAST)
    torch.testing.assert_close(outage_last, outage)
    reward = local_reward(cfg, first.link_rate, power, outage)
    reward_last = local_reward(cfg, last.link_rate, power_last, outage_last, BATCH_LAST)
    torch.testing.assert_close(to_batch_first(reward_last), reward, rtol=1e-12, atol=1e-12)
    penalty = interference_penalty(cfg, first, association, LINKS)
    penalty_last = interference_penalty(cfg, last, picked.association, BATCH_LAST)
    torch.testing.assert_close(penalty_last, penalty, rtol=1e-12, atol=1e-12)
