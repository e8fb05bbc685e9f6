"""The env's fast paths against plain formulations: batch-last link layout, mask-based top-J
selection, sparse confinement, and the rollout that writes each step into its result."""

import math

import pytest
import torch

from helpers import make_env
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.env.allocation import allocate_power, associate, keep_strongest_link, select_links
from uavvlc.env.channel import channel_gain
from uavvlc.env.kinematics import confine_uav, reflect_users, uav_slot, user_slot
from uavvlc.env.layout import BATCH_LAST, LINKS, float_mask
from uavvlc.env.rates import interference_penalty, link_state, local_reward, outage_share

F64 = torch.float64


def to_batch_last(x: torch.Tensor) -> torch.Tensor:
    """[B, ...] -> [..., B]."""
    return x.movedim(0, -1).contiguous()


def to_batch_first(x: torch.Tensor) -> torch.Tensor:
    return x.movedim(-1, 0)


def sort_associate(cfg: ScenarioConfig, preference: torch.Tensor, gain: torch.Tensor) -> torch.Tensor:
    """The association by a stable sort and argmax, batch-first (the env's former code)."""
    candidate = (gain > 0) & (preference > 0)
    num_users = preference.shape[-1]
    if cfg.max_users_per_uav < num_users:
        key = torch.where(candidate, preference, torch.full_like(preference, -torch.inf))
        order = torch.sort(key, dim=-1, descending=True, stable=True).indices
        rank = torch.empty_like(order).scatter_(-1, order, torch.arange(num_users).expand_as(order))
        candidate = candidate & (rank < cfg.max_users_per_uav)
    if not cfg.comp:
        masked = torch.where(candidate, gain, torch.full_like(gain, -1.0))
        best = masked.argmax(dim=-2, keepdim=True)
        candidate = candidate & (torch.arange(gain.shape[-2]).view(-1, 1) == best)
    return candidate


def random_links(batch: int, num_uavs: int, num_users: int, seed: int, ties: bool = True):
    """Preferences (with exact ties and clipped values) and gains (with out-of-view zeros and ties)."""
    gen = torch.Generator().manual_seed(seed)
    preference = (torch.rand(batch, num_uavs, num_users, generator=gen, dtype=F64) * 2.4 - 1.2).clamp(-1, 1)
    gain = torch.rand(batch, num_uavs, num_users, generator=gen, dtype=F64) * 1e-7
    gain = gain * (torch.rand(batch, num_uavs, num_users, generator=gen) > 0.3)
    if ties:
        preference[:, :, ::2] = preference[:, :, :1]  # equal preferences within a UAV
        gain[:, 1::2] = gain[:, :1]  # equal gains across UAVs (CoMP-off ties)
    return preference, gain


def test_float_mask_is_the_comparison_as_floats():
    a = torch.tensor([[1.0, 2.0, 3.0]], dtype=torch.float32)
    b = torch.tensor([[2.0], [3.0]], dtype=torch.float32)
    mask = float_mask(torch.gt, a, b)
    assert mask.dtype == torch.float32 and mask.shape == (2, 3)
    assert torch.equal(mask, (a > b).float())
    assert torch.equal(float_mask(torch.ge, a, 2.0), (a >= 2.0).float())


@pytest.mark.parametrize("cap", [1, 2, 3, 9])
@pytest.mark.parametrize("comp", [True, False])
def test_association_matches_stable_sort_in_both_layouts(cap, comp):
    cfg = ScenarioConfig(num_uavs=4, num_users=7, max_users_per_uav=cap, comp=comp, dtype="float64")
    for seed in range(4):
        preference, gain = random_links(64, 4, 7, seed, ties=seed % 2 == 0)
        want = sort_associate(cfg, preference, gain)
        assert torch.equal(associate(cfg, preference, gain), want)
        picked = select_links(cfg, to_batch_last(preference), to_batch_last(gain), BATCH_LAST)
        assert torch.equal(to_batch_first(picked.association).bool(), want)
        if cap < 7:  # the picked users hold every served one, each once
            served = to_batch_first(picked.served)
            assert served.shape == (64, 4, cap)
            assert (served.sort(-1).values.diff(dim=-1) > 0).all()
            hit = torch.zeros_like(want).scatter_(-1, served, True)
            assert not (want & ~hit).any()


def test_association_public_api_handles_nan_and_large_preferences():
    cfg = ScenarioConfig(num_uavs=1, num_users=4, max_users_per_uav=2)
    gain = torch.ones(1, 4)
    preference = torch.tensor([[float("nan"), float("inf"), 0.5, 3.0]])
    assert associate(cfg, preference, gain).tolist() == [[False, True, False, True]]


def test_keep_strongest_link_keeps_the_type_and_the_first_maximum():
    gain = torch.tensor([[1.0, 2.0], [3.0, 2.0], [3.0, 0.5]])
    association = torch.tensor([[True, True], [True, True], [True, False]])
    kept = keep_strongest_link(association, gain)
    assert kept.dtype == torch.bool
    assert kept.tolist() == [[False, True], [True, False], [False, False]]
    assert torch.equal(keep_strongest_link(association.double(), gain.double()), kept.double())


def test_channel_gain_batch_last_equals_batch_first():
    cfg = ScenarioConfig(dtype="float64")
    gen = torch.Generator().manual_seed(0)
    uav = torch.rand(32, 3, 3, generator=gen, dtype=F64) * torch.tensor([50.0, 50.0, 95.0], dtype=F64)
    user = torch.rand(32, 9, 3, generator=gen, dtype=F64) * torch.tensor([50.0, 50.0, 0.0], dtype=F64)
    first = channel_gain(cfg.channel, uav, user)
    last = channel_gain(cfg.channel, to_batch_last(uav), to_batch_last(user), axis=-2)
    assert (first == 0).any() and (first > 0).any()
    assert torch.equal(to_batch_first(last), first)


@pytest.mark.parametrize("cap", [2, 9])
@pytest.mark.parametrize("inter", [True, False])
def test_link_state_and_rewards_agree_across_layouts(cap, inter):
    cfg = ScenarioConfig(
        num_uavs=3, num_users=6, max_users_per_uav=cap, dtype="float64", channel={"inter_cell_interference": inter}
    )
    preference, gain = random_links(16, 3, 6, seed=1)
    power_action = torch.rand(16, 3, 6, generator=torch.Generator().manual_seed(2), dtype=F64) * 2 - 1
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


def boundary_states(cfg: ScenarioConfig, batch: int, count: int, seed: int):
    """Positions ``[batch, count, 3]`` on both sides of the rim, ceiling and floor, fast outwards."""
    gen = torch.Generator().manual_seed(seed)
    angle = torch.rand(batch, count, generator=gen, dtype=F64) * 2 * math.pi
    radius = cfg.area_radius * (1 + (torch.rand(batch, count, generator=gen, dtype=F64) - 0.7) * 1e-3)
    z = cfg.altitude_min + (cfg.altitude_max - cfg.altitude_min) * torch.rand(batch, count, generator=gen, dtype=F64)
    z[:, ::3] = cfg.altitude_max + (torch.rand(batch, count, generator=gen, dtype=F64)[:, ::3] - 0.5) * 1e-3
    position = torch.stack(
        [cfg.area_center_x + radius * angle.cos(), cfg.area_center_y + radius * angle.sin(), z], dim=-1
    )
    velocity = (torch.rand(batch, count, 3, generator=gen, dtype=F64) * 2 - 1) * cfg.max_velocity_axis
    velocity[..., :2] += 5.0 * torch.stack([angle.cos(), angle.sin()], dim=-1)  # outwards
    return position, velocity.clamp(-cfg.max_velocity_axis, cfg.max_velocity_axis)


def test_sparse_confinement_equals_confining_everyone():
    cfg = ScenarioConfig(dtype="float64")
    dt, vmax = cfg.slot_duration, cfg.max_velocity_axis
    position, velocity = boundary_states(cfg, 64, 3, seed=0)
    acceleration = torch.rand(64, 3, 3, generator=torch.Generator().manual_seed(1), dtype=F64) * 4 - 2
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


def rollout_pair(cfg: ScenarioConfig, batch: int, steps: int, policy=None, **kwargs):
    """The same rollout through TorchRL's loop and through the env's direct one."""
    results = []
    for direct in (False, True):
        env = UavVlcEnv(cfg, batch_size=batch, seed=3)
        env.direct_rollout_bytes = 0 if direct else 1 << 62
        torch.manual_seed(0)
        results.append(env.rollout(steps, policy, break_when_any_done=False, **kwargs))
    return results


def assert_same_rollout(a, b):
    assert a.batch_size == b.batch_size and a.names == b.names
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        assert a[key].dtype == b[key].dtype and torch.equal(a[key], b[key]), key
    assert a["agents"].batch_size == b["agents"].batch_size


def test_direct_rollout_equals_torchrl_rollout_across_episode_ends():
    cfg = ScenarioConfig(decisions_per_frame=4, frames_per_episode=2)  # resets after 8 steps
    torchrl, direct = rollout_pair(cfg, batch=5, steps=19)
    assert torchrl["next", "truncated"].any()
    assert_same_rollout(torchrl, direct)


def test_direct_rollout_with_a_policy_and_a_given_start():
    cfg = ScenarioConfig(decisions_per_frame=5, dtype="float64")

    def policy(td):
        obs = td["agents", "observation"]
        return td.set(("agents", "action"), obs[..., : cfg.action_dim].tanh())

    env = make_env(4, seed=1, decisions_per_frame=5, dtype="float64")
    start = env.reset()
    torchrl, direct = rollout_pair(cfg, 4, 6, policy, auto_reset=False, tensordict=start)
    assert_same_rollout(torchrl, direct)


def test_rollout_keeps_torchrl_behaviour_with_early_stop():
    env = make_env(2, decisions_per_frame=5, frames_per_episode=1)
    env.direct_rollout_bytes = 0
    td = env.rollout(100)  # break_when_any_done defaults to True: TorchRL's loop
    assert td.shape == (2, 5)


def test_type_checks_still_run_when_enabled():
    env = make_env(2)
    env.run_type_checks = True
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "agents", "reward"].shape == (2, 3, 3, 1)


@pytest.mark.parametrize("layout", ["batch_last", "batch_middle"])
@pytest.mark.parametrize("motion", ["constant_acceleration", "constant_velocity"])
@pytest.mark.parametrize("frame_start", [True, False])
def test_step_takes_inputs_in_any_strides(layout, motion, frame_start):
    """A collector may hand in views (a slice of a buffer, an actor's permuted output): same result."""
    env = make_env(6, seed=2, motion=motion, decisions_per_frame=5, dtype="float64")
    td = env.rand_action(env.reset())
    if not frame_start:
        td = env.rand_action(env.step_mdp(env.step(td.copy())))

    def strided(x):
        if x.dim() < 3:  # a slice of a wider buffer
            wide = torch.zeros(x.shape[0], 3 * x.shape[1], dtype=x.dtype)
            wide[:, ::3] = x
            return wide[:, ::3]
        order = (1, 2, 0) if layout == "batch_last" else (1, 0, 2)  # the dims in memory order
        buffer = torch.empty([x.shape[d] for d in order], dtype=x.dtype)
        return buffer.permute(*[order.index(d) for d in range(3)]).copy_(x)

    odd = td.copy()
    for key in [("state", k) for k in td["state"].keys()] + [("agents", "action")]:
        odd.set(key, strided(td[key]))
    assert not odd["state", "uav_velocity"].is_contiguous()
    rng = env.rng.get_state()  # the same user-velocity draws at a frame start
    want = env.step(td.copy())["next"]
    env.rng.set_state(rng)
    got = env.step(odd)["next"]
    for key in want.keys(True, True):
        torch.testing.assert_close(got[key], want[key], rtol=1e-12, atol=0, msg=str(key))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_rand_action_draws_torchrl_numbers(dtype):
    from torchrl.envs import EnvBase

    env = make_env(5, dtype=dtype)
    td = env.reset()
    torch.manual_seed(4)
    ours = env.rand_action(td.copy())["agents", "action"]
    torch.manual_seed(4)
    theirs = EnvBase.rand_action(env, td.copy())["agents", "action"]
    assert ours.dtype == theirs.dtype and torch.equal(ours, theirs)
    assert env.rand_action()["agents", "action"].shape == (5, 3, env.cfg.action_dim)
