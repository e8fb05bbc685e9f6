"""NOMA interference, SINR, rates, outage and rewards (SPEC 5, 6; docs/model.md).

Everything here is per slot and batched: gains ``[..., F, M]`` (any leading dims, e.g.
``[B, S]``), association and power broadcastable to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from uavvlc.config import ScenarioConfig


@dataclass
class LinkState:
    """Per-slot link quantities, all ``[..., F, M]``."""

    interference_intra: torch.Tensor  # A^2
    interference_inter: torch.Tensor  # A^2
    sinr: torch.Tensor
    link_rate: torch.Tensor  # b/s


def link_state(cfg: ScenarioConfig, gain: torch.Tensor, association: torch.Tensor, power: torch.Tensor) -> LinkState:
    ch = cfg.channel
    mu_sq = ch.responsivity**2
    gain_sq = gain * gain
    # NOMA with SIC [D9]: m hears, over its own channel, the signals of the users of its UAV
    # whose gain is strictly larger (they are decoded after m's); weaker users' are cancelled.
    # Only served users carry power and a UAV serves at most J_K of them, so compare each user
    # with those J_K links (gathered) instead of with all M users.
    served = _served_links(cfg, association)  # [..., F, J]
    leading = torch.broadcast_shapes(gain.shape[:-1], served.shape[:-1])
    served = served.expand(*leading, served.shape[-1])
    served_gain = gain.expand(*leading, gain.shape[-1]).gather(-1, served)
    served_power = power.expand(*leading, power.shape[-1]).gather(-1, served)
    stronger = served_gain.unsqueeze(-2) > gain.unsqueeze(-1)  # [..., F, m, j]: h_j > h_m
    heard = (stronger * served_power.unsqueeze(-2)).sum(-1)
    interference_intra = mu_sq * gain_sq * heard
    # inter-cell: every UAV that does not serve m, at its whole power, over m's channel to it
    uav_power = power.sum(-1, keepdim=True)  # [..., F, 1]
    leak = gain_sq * uav_power * ~association
    interference_inter = mu_sq * (leak.sum(-2, keepdim=True) - leak).clamp_min(0.0)
    disturbance = interference_intra + ch.noise_power
    if ch.inter_cell_interference:
        disturbance = disturbance + interference_inter
    sinr = mu_sq * power * gain_sq / disturbance
    link_rate = (0.5 * ch.bandwidth) * torch.log2(1.0 + sinr) * association
    return LinkState(interference_intra, interference_inter, sinr, link_rate)


def _served_links(cfg: ScenarioConfig, association: torch.Tensor) -> torch.Tensor:
    """Indices ``[..., F, J]`` of a superset of each UAV's served users, J = min(J_K, M)."""
    num_users = association.shape[-1]
    if cfg.max_users_per_uav >= num_users:
        return torch.arange(num_users, device=association.device).expand(association.shape)
    # association never exceeds the cap (see allocation.associate): the top-J_K of the 0/1
    # mask hold every served user (and, when fewer are served, some unserved ones with p = 0)
    return association.to(torch.uint8).topk(cfg.max_users_per_uav, dim=-1, sorted=False).indices


def outage_share(cfg: ScenarioConfig, user_rate: torch.Tensor) -> torch.Tensor:
    """Share of users ``[..., M]`` below the minimum rate, ``[...]``."""
    return (user_rate < cfg.min_user_rate).to(user_rate.dtype).mean(-1)


def local_reward(
    cfg: ScenarioConfig, link_rate: torch.Tensor, power: torch.Tensor, outage: torch.Tensor
) -> torch.Tensor:
    """r_f ``[..., F]`` from step-mean link rates and powers ``[..., F, M]`` and outage ``[...]``."""
    rate_term = link_rate.sum(-1) / cfg.reference_rate
    power_term = power.sum(-1) / cfg.max_uav_power
    return cfg.alpha * rate_term - (1.0 - cfg.alpha) * power_term - cfg.outage_penalty * outage.unsqueeze(-1)


def interference_penalty(cfg: ScenarioConfig, links: LinkState, association: torch.Tensor) -> torch.Tensor:
    """[D12] -(1/M) sum over served links of log2(1 + (I_intra + I_inter) / (B_w sigma^2)), ``[...]``."""
    per_link = interference_level(cfg, links.interference_intra + links.interference_inter)
    return -(per_link * association).sum((-2, -1)) / cfg.num_users


def interference_level(cfg: ScenarioConfig, interference):
    """log2(1 + I / (B_w sigma^2)): interference in bits, as in [D12] and the observations."""
    if isinstance(interference, torch.Tensor):
        return torch.log2(1.0 + interference / cfg.channel.noise_power)
    return math.log2(1.0 + interference / cfg.channel.noise_power)


def largest_interference(cfg: ScenarioConfig, largest_gain: float) -> float:
    """mu^2 h^2 p_total at the largest gain: no link can hear more (A^2)."""
    return cfg.channel.responsivity**2 * largest_gain**2 * cfg.max_total_power
