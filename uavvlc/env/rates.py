"""NOMA interference, SINR, rates, outage and rewards (SPEC 5, 6; docs/model.md).

Everything here is per slot and batched: gains ``[..., F, M]`` (any leading dims, e.g.
``[B, S]``), association and power broadcastable to them. ``dims`` names another layout of the
link axes (the env passes ``uavvlc.env.layout.BATCH_LAST``: ``[S, F, M, B]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.channel import gain_straight_down
from uavvlc.env.layout import LINKS, LinkDims, float_mask, log2_


@dataclass
class LinkState:
    """Per-slot link quantities, all ``[..., F, M]``."""

    interference_intra: torch.Tensor  # A^2
    interference_inter: torch.Tensor  # A^2
    sinr: torch.Tensor
    link_rate: torch.Tensor  # b/s


def link_state(
    cfg: ScenarioConfig,
    gain: torch.Tensor,
    association: torch.Tensor,
    power: torch.Tensor,
    dims: LinkDims = LINKS,
    served: torch.Tensor | None = None,
) -> LinkState:
    """Interference, SINR and rate of every link. ``association`` is bool or 0/1 floats.

    ``served`` (optional, int64 ``[..., F, J]``) holds, for each UAV, users among which are all
    that it serves (``allocation.select_links`` returns them); by default they are found here.
    """
    ch = cfg.channel
    association = association.to(gain.dtype)
    heard_gain = ch.responsivity**2 * (gain * gain)  # mu^2 h^2: A^2 heard per W sent over the link
    # NOMA with SIC [D9]: m hears, over its own channel, the signals of the users of its UAV
    # whose gain is strictly larger (they are decoded after m's); weaker users' are cancelled.
    # Only served users carry power and a UAV serves at most J_K of them, so compare each user
    # with those J_K links (gathered) instead of with all M users.
    if served is None:
        served = _served_links(cfg, association, dims)
    if served is None:  # every user may be served: compare with all of them
        served_gain, served_power = gain, power
    else:
        served_gain = _gather(gain, served, dims.user)
        served_power = _gather(power, served, dims.user)
    # a new axis j after the user axis m: [..., F, m, j, *batch], h_j > h_m
    stronger = float_mask(torch.gt, served_gain.unsqueeze(dims.user - 1), gain.unsqueeze(dims.user))
    interference_intra = heard_gain * (stronger * served_power.unsqueeze(dims.user - 1)).sum(dims.user)
    # inter-cell: every UAV that does not serve m, at its whole power, over m's channel to it
    uav_power = power.sum(dims.user, keepdim=True)  # [..., F, 1]
    leak = heard_gain * uav_power * (1.0 - association)
    interference_inter = torch.sub(leak.sum(dims.uav, keepdim=True), leak).clamp_min_(0.0)
    disturbance = interference_intra + ch.noise_power
    if ch.inter_cell_interference:
        disturbance += interference_inter
    sinr = power * heard_gain / disturbance
    link_rate = log2_(sinr + 1.0).mul_(0.5 * ch.bandwidth) * association
    return LinkState(interference_intra, interference_inter, sinr, link_rate)


def _served_links(cfg: ScenarioConfig, association: torch.Tensor, dims: LinkDims) -> torch.Tensor | None:
    """Indices ``[..., F, J]`` of a superset of each UAV's served users, J = J_K; None if J_K >= M."""
    if cfg.max_users_per_uav >= association.shape[dims.user]:
        return None
    # association never exceeds the cap (see allocation.associate): the top-J_K of the 0/1
    # mask hold every served user (and, when fewer are served, some unserved ones with p = 0)
    return association.to(torch.uint8).topk(cfg.max_users_per_uav, dim=dims.user, sorted=False).indices


def _gather(values: torch.Tensor, index: torch.Tensor, dim: int) -> torch.Tensor:
    """``values`` at ``index`` along ``dim`` (negative), broadcasting all other dims of the two."""
    ndim = max(values.dim(), index.dim())
    value_shape = (1,) * (ndim - values.dim()) + tuple(values.shape)
    index_shape = (1,) * (ndim - index.dim()) + tuple(index.shape)
    # the common shape of all other dims (plain Python: torch.broadcast_shapes costs ~20 us)
    common = [max(v, i) for v, i in zip(value_shape, index_shape, strict=True)]
    common[dim] = value_shape[dim]
    values = values.expand(common)
    common[dim] = index_shape[dim]
    return values.gather(dim, index.expand(common))


def in_outage(cfg: ScenarioConfig, user_rate: torch.Tensor) -> torch.Tensor:
    """0/1 per user ``[..., M]``: below the minimum rate."""
    return float_mask(torch.lt, user_rate, cfg.min_user_rate)


def outage_share(cfg: ScenarioConfig, user_rate: torch.Tensor, dims: LinkDims = LINKS) -> torch.Tensor:
    """Share of users ``[..., M]`` below the minimum rate, ``[...]``."""
    return in_outage(cfg, user_rate).mean(dims.entity)


def reference_rate(cfg: ScenarioConfig) -> float:
    """R_ref of the local reward [D13], b/s.

    ``channel`` (default): ``B_w/2 log2(1 + mu^2 h_0^2 p_max_uav / (B_w sigma^2))`` with ``h_0`` the
    gain straight above a user at ``z_min``, the best link any UAV can offer (about 146 Mb/s with
    the defaults). ``paper``: eq. 16 literally, ``B_w/2 log2(1 + p_max_uav / (B_w sigma^2))``
    (no channel gain; about 524 Mb/s).
    """
    ch = cfg.channel
    if cfg.reward_rate_reference == "paper":
        signal = cfg.max_uav_power
    else:
        signal = ch.responsivity**2 * gain_straight_down(ch, cfg.altitude_min) ** 2 * cfg.max_uav_power
    return ch.bandwidth / 2.0 * math.log2(1.0 + signal / ch.noise_power)


def local_reward(
    cfg: ScenarioConfig, link_rate: torch.Tensor, power: torch.Tensor, outage: torch.Tensor, dims: LinkDims = LINKS
) -> torch.Tensor:
    """r_f ``[..., F]`` from step-mean link rates and powers ``[..., F, M]`` and outage ``[...]``."""
    rate_term = link_rate.sum(dims.user) / reference_rate(cfg)
    power_term = power.sum(dims.user) / cfg.max_uav_power
    return cfg.alpha * rate_term - (1.0 - cfg.alpha) * power_term - cfg.outage_penalty * outage.unsqueeze(dims.entity)


def interference_penalty(
    cfg: ScenarioConfig, links: LinkState, association: torch.Tensor, dims: LinkDims = LINKS
) -> torch.Tensor:
    """[D12] -(1/M) sum over served links of log2(1 + I / (B_w sigma^2)), ``[...]``.

    ``I`` is the interference that enters the link's SINR: ``I_intra``, plus ``I_inter`` only with
    ``channel.inter_cell_interference`` (revision 2: interference that affects no rate is no cost).
    """
    interference = links.interference_intra
    if cfg.channel.inter_cell_interference:
        interference = interference + links.interference_inter
    per_link = interference_level(cfg, interference)
    return -(per_link * association).sum((dims.uav, dims.user)) / cfg.num_users


def interference_level(cfg: ScenarioConfig, interference):
    """log2(1 + I / (B_w sigma^2)): interference in bits, as in [D12] and the observations."""
    if isinstance(interference, torch.Tensor):
        return log2_((interference / cfg.channel.noise_power).add_(1.0))
    return math.log2(1.0 + interference / cfg.channel.noise_power)


def largest_interference(cfg: ScenarioConfig, largest_gain: float) -> float:
    """mu^2 h^2 p_total at the largest gain: no link can hear more (A^2)."""
    return cfg.channel.responsivity**2 * largest_gain**2 * cfg.max_total_power
