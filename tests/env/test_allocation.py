"""Slot-level allocation (``uavvlc/env/allocation.py``, SPEC 4): association under the J_K cap and
the field of view, CoMP off serving each user once on its best channel, the power floor and
budgets; and its fast path (mask-based top-J selection, batch-last layout) against a plain
stable-sort formulation, with exact ties, NaN and large preferences."""

import pytest
import torch

from helpers import F64, action_for, make_env, random_rollout, start_from, step_with
from layouts import random_links, to_batch_first, to_batch_last
from uavvlc.config import ScenarioConfig
from uavvlc.env.allocation import associate, keep_strongest_link, select_links
from uavvlc.env.layout import BATCH_LAST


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
