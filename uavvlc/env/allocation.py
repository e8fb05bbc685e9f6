"""Slot-level resource allocation: association with the J_K cap, CoMP, power (SPEC 4).

Shared by the env and the heuristic policy; batched over leading dimensions, links ``[..., F, M]``.
"""

from __future__ import annotations

import torch

from uavvlc.config import ScenarioConfig


def associate(cfg: ScenarioConfig, preference: torch.Tensor, gain: torch.Tensor) -> torch.Tensor:
    """Association ``rho`` (bool ``[..., F, M]``) from the raw preferences ``u_assoc``.

    A UAV serves at most ``max_users_per_uav`` users among those in its field of view
    (``gain > 0``) with a positive preference: the largest preferences, ties to the lowest user
    index (a stable sort). With CoMP off, a user picked by several UAVs keeps only the link with
    the largest gain (ties: the lowest UAV index).
    """
    candidate = (gain > 0) & (preference > 0)
    num_users = preference.shape[-1]
    if cfg.max_users_per_uav < num_users:
        key = torch.where(candidate, preference, torch.full_like(preference, -torch.inf))
        order = torch.sort(key, dim=-1, descending=True, stable=True).indices
        rank = torch.empty_like(order).scatter_(
            -1, order, torch.arange(num_users, device=order.device).expand_as(order)
        )
        candidate = candidate & (rank < cfg.max_users_per_uav)
    if not cfg.comp:
        candidate = keep_strongest_link(candidate, gain)
    return candidate


def keep_strongest_link(association: torch.Tensor, gain: torch.Tensor) -> torch.Tensor:
    """Where a user is picked by several UAVs, keep the largest-gain link (ties: lowest UAV)."""
    masked = torch.where(association, gain, torch.full_like(gain, -1.0))
    best_uav = masked.argmax(dim=-2, keepdim=True)  # first maximum: the lowest index
    uav_index = torch.arange(gain.shape[-2], device=gain.device).view(-1, 1)
    return association & (uav_index == best_uav)


def allocate_power(cfg: ScenarioConfig, power_action: torch.Tensor, association: torch.Tensor) -> torch.Tensor:
    """Link powers (W) ``[..., F, M]``: the raw map with the floor, then per-UAV and total budgets."""
    p_max = cfg.max_uav_power
    power = (p_max * (power_action + 1.0) * 0.5).clamp(cfg.min_link_power, p_max)
    power = power * association
    return apply_power_budgets(cfg, power)


def apply_power_budgets(cfg: ScenarioConfig, power: torch.Tensor) -> torch.Tensor:
    """Scale each UAV's links down to its budget, then all links down to the total budget."""
    per_uav = power.sum(-1, keepdim=True)
    power = power * (cfg.max_uav_power / per_uav.clamp_min(cfg.max_uav_power))
    total = power.sum((-2, -1), keepdim=True)
    return power * (cfg.max_total_power / total.clamp_min(cfg.max_total_power))
