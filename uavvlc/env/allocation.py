"""Slot-level resource allocation: association with the J_K cap, CoMP, power (SPEC 4).

Shared by the env and the heuristic policy; batched over leading dimensions, links ``[..., F, M]``
(or any layout of ``uavvlc.env.layout.LinkDims``: the env passes ``BATCH_LAST``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.actions import power_from_command
from uavvlc.env.layout import LINKS, LinkDims, float_mask

# subtracted from the key of a user once picked, to put it below every other key: the keys are
# preferences (the env's actions are clipped to [-1, 1]), far smaller in size
_PICKED = 2.0**100
_LARGEST_PREFERENCE = 2.0**80  # associate() clamps to this (and reads NaN as 0: never a candidate)


@dataclass
class Selection:
    """The association of one step, as the env uses it."""

    association: torch.Tensor  # rho as 0/1 floats, [..., F, M]
    served: torch.Tensor | None  # int64 [..., F, J]: a superset of each UAV's served users; None: all users


def associate(
    cfg: ScenarioConfig, preference: torch.Tensor, gain: torch.Tensor, dims: LinkDims = LINKS
) -> torch.Tensor:
    """Association ``rho`` (bool ``[..., F, M]``) from the raw preferences ``u_assoc``.

    A UAV serves at most ``max_users_per_uav`` users among those in its field of view
    (``gain > 0``) with a positive preference: the largest preferences, ties to the lowest user
    index (a stable sort). With CoMP off, a user picked by several UAVs keeps only the link with
    the largest gain (ties: the lowest UAV index).
    """
    preference = torch.nan_to_num(preference, nan=0.0).clamp(-_LARGEST_PREFERENCE, _LARGEST_PREFERENCE)
    return select_links(cfg, preference, gain, dims).association.bool()


def select_links(
    cfg: ScenarioConfig, preference: torch.Tensor, gain: torch.Tensor, dims: LinkDims = LINKS
) -> Selection:
    """:func:`associate`, as 0/1 floats, with the indices of the picked users.

    The preferences must be finite and far below 2^100 in size (the env's are in [-1, 1]).
    """
    candidate = float_mask(torch.gt, gain, 0.0) * float_mask(torch.gt, preference, 0.0)
    served = None
    if cfg.max_users_per_uav < preference.shape[dims.user]:
        candidate, served = _top_preferences(candidate, preference, cfg.max_users_per_uav, dims)
    if not cfg.comp:
        candidate = keep_strongest_link(candidate, gain, dims)
    return Selection(candidate, served)


def _top_preferences(
    candidate: torch.Tensor, preference: torch.Tensor, cap: int, dims: LinkDims
) -> tuple[torch.Tensor, torch.Tensor]:
    """Keep each UAV's ``cap`` candidates of largest preference (ties: lowest user index).

    ``cap`` rounds of "pick the first maximum": a maximum over the user axis, then the lowest
    user index among the users that attain it, found as a maximum of ``M - index`` over them
    (exact ties included, in any float dtype). On CPU, with the batch last, these maxima cost a
    few passes over the links, where a sort, ``topk`` or ``argmax`` over the user axis costs
    10-100x more. Returns the kept candidates and the ``cap`` picked users of each UAV
    (candidates or not), which hold every served user.
    """
    num_users = preference.shape[dims.user]
    key = preference * candidate + (candidate - 1.0)  # candidates: u_assoc > 0; the others: -1
    reverse_index = num_users - dims.user_index(num_users, key)  # M - m >= 1: larger for lower m
    picks = []
    for _ in range(cap):
        best = key.amax(dims.user, keepdim=True)
        first = (float_mask(torch.eq, key, best) * reverse_index).amax(dims.user, keepdim=True)
        key.sub_(float_mask(torch.eq, reverse_index, first), alpha=_PICKED)  # never picked again
        picks.append(first)
    picked = float_mask(torch.lt, key, -0.5 * _PICKED)
    served = (num_users - torch.cat(picks, dims.user)).long()
    return candidate * picked, served


def keep_strongest_link(association: torch.Tensor, gain: torch.Tensor, dims: LinkDims = LINKS) -> torch.Tensor:
    """Where a user is picked by several UAVs, keep the largest-gain link (ties: lowest UAV).

    Returns the type it is given: bool, or 0/1 floats.
    """
    mask = association.to(gain.dtype)
    masked = gain * mask + (mask - 1.0)  # the gain on picked links, -1 elsewhere
    best = masked.amax(dims.uav, keepdim=True)
    num_uavs = gain.shape[dims.uav]
    reverse_index = num_uavs - dims.uav_index(num_uavs, masked)  # the first maximum, as in associate
    first = (float_mask(torch.eq, masked, best) * reverse_index).amax(dims.uav, keepdim=True)
    kept = mask * float_mask(torch.eq, reverse_index, first)
    return kept.bool() if association.dtype == torch.bool else kept


def allocate_power(
    cfg: ScenarioConfig, power_action: torch.Tensor, association: torch.Tensor, dims: LinkDims = LINKS
) -> torch.Tensor:
    """Link powers (W) ``[..., F, M]``: the raw map with the floor, then per-UAV and total budgets."""
    return apply_power_budgets(cfg, power_from_command(cfg, power_action) * association, dims)


def apply_power_budgets(cfg: ScenarioConfig, power: torch.Tensor, dims: LinkDims = LINKS) -> torch.Tensor:
    """Scale each UAV's links down to its budget, then all links down to the total budget."""
    per_uav = power.sum(dims.user, keepdim=True)
    power = power * (cfg.max_uav_power / per_uav.clamp_min(cfg.max_uav_power))
    total = power.sum((dims.uav, dims.user), keepdim=True)
    return power.mul_(cfg.max_total_power / total.clamp_min(cfg.max_total_power))
