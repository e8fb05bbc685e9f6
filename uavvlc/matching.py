"""Matchings of users to UAVs with a per-UAV cap, batched over scenarios (the heuristic's tools).

:func:`max_matching` is the SPEC 10 heuristic's association: a maximum-cardinality matching
under the ``J_K`` cap (as many users served as possible), ties between maximum matchings broken
by the links' weights (the largest total). :func:`greedy_match` is a quick balanced assignment
(the heuristic's clustering): not maximum in general.
"""

from __future__ import annotations

import torch


def max_matching(weight: torch.Tensor, eligible: torch.Tensor, capacity: int) -> torch.Tensor:
    """bool ``[..., F, M]``: each user to at most one UAV, each UAV at most ``capacity`` users.

    Among the matchings with the most pairs, one of largest total ``weight`` (over eligible
    pairs only). Successive shortest paths on the flow network source -> UAV (capacity
    ``capacity``) -> user (eligible pairs, cost ``-weight``) -> sink (capacity 1): each round
    augments every scenario along its cheapest augmenting path, found by Bellman-Ford over the
    alternating structure (a simple path visits each UAV once, so ``F`` relaxations suffice),
    until no scenario has one; the flow is then of maximum size and of least cost for its size.
    """
    num_uavs, num_users = weight.shape[-2:]
    inf = torch.tensor(torch.inf, dtype=weight.dtype, device=weight.device)
    cost = torch.where(eligible, -weight, inf)
    matched = torch.zeros_like(eligible)
    for _ in range(min(num_users, num_uavs * capacity)):
        from_source = torch.where(matched.sum(-1) < capacity, 0.0, inf)  # [..., F]
        user_dist, user_pred, uav_pred = _shortest_paths(cost, eligible & ~matched, matched, from_source)
        end_dist, end_user = torch.where(matched.any(-2), inf, user_dist).min(-1)  # free users end a path
        active = torch.isfinite(end_dist)  # [...]
        if not bool(active.any()):
            break
        matched = _augment(matched, end_user, user_pred, uav_pred, active)
    return matched


def _shortest_paths(cost, open_links, matched, from_source):
    """Cheapest costs to reach each user, and the predecessors: UAV of each user, user of each UAV.

    ``uav_pred`` is -1 where the UAV is best reached from the source.
    """
    num_uavs = cost.shape[-2]
    inf = torch.tensor(torch.inf, dtype=cost.dtype, device=cost.device)
    uav_dist, uav_pred = from_source, torch.full_like(from_source, -1, dtype=torch.long)
    for step in range(num_uavs):
        # UAV -> user over a link not in the matching, at its cost
        user_dist, user_pred = torch.where(open_links, uav_dist.unsqueeze(-1) + cost, inf).min(-2)
        if step == num_uavs - 1:
            break
        # user -> its UAV back over a link of the matching, at minus its cost
        back_dist, back_pred = torch.where(matched, user_dist.unsqueeze(-2) - cost, inf).min(-1)
        better = back_dist < from_source
        uav_dist = torch.where(better, back_dist, from_source)
        uav_pred = torch.where(better, back_pred, -1)
    return user_dist, user_pred, uav_pred


def _augment(matched, end_user, user_pred, uav_pred, active):
    """Flip the links of each active scenario's path, walked back from its end user."""
    num_uavs, num_users = matched.shape[-2:]
    uav_ids = torch.arange(num_uavs, device=matched.device)
    user_ids = torch.arange(num_users, device=matched.device)
    user = end_user.unsqueeze(-1)  # [..., 1]
    active = active.unsqueeze(-1)
    for _ in range(num_uavs):
        uav = user_pred.gather(-1, user)  # [..., 1]: the UAV the path reached this user from
        row = (uav_ids == uav).unsqueeze(-1)  # [..., F, 1]
        joins = row & (user_ids == user).unsqueeze(-2)  # [..., F, M]: the link joins the matching
        previous = uav_pred.gather(-1, uav)  # the user the UAV was reached from, or -1: the source
        leaves = row & (user_ids == previous).unsqueeze(-2)  # no column matches -1
        on_path = active.unsqueeze(-1)
        matched = (matched | (joins & on_path)) & ~(leaves & on_path)
        active, user = active & (previous >= 0), previous.clamp_min(0)
        if not bool(active.any()):
            break
    return matched


def greedy_match(score: torch.Tensor, eligible: torch.Tensor, capacity: int) -> torch.Tensor:
    """Users matched to UAVs, bool ``[..., F, M]``: each user to at most one, each UAV at most ``capacity``.

    Proposal rounds, each batched over everything: every unmatched user proposes to its best
    eligible UAV that has room, and every UAV accepts its best proposers up to its room; the
    others propose again. A rejected user's UAV is full, so at most ``F + 1`` rounds are needed.
    Greedy: a user taken by its best UAV is never moved to make room, so the matching need not
    be maximum (see :func:`max_matching`).
    """
    F, M = score.shape[-2:]
    uav_index = torch.arange(F, device=score.device).view(F, 1)
    user_index = torch.arange(M, device=score.device)
    matched = torch.zeros_like(eligible)
    for _ in range(F + 1):
        room = capacity - matched.sum(-1, keepdim=True)  # [..., F, 1]
        open_link = eligible & ~matched.any(-2, keepdim=True) & (room > 0)
        proposes = open_link.any(-2, keepdim=True)  # [..., 1, M]
        if not bool(proposes.any()):
            break
        best = torch.where(open_link, score, -torch.inf).argmax(-2, keepdim=True)
        proposal = (uav_index == best) & proposes
        key = torch.where(proposal, score, -torch.inf)
        order = torch.sort(key, dim=-1, descending=True, stable=True).indices
        rank = torch.empty_like(order).scatter_(-1, order, user_index.expand_as(order))
        matched = matched | (proposal & (rank < room))
    return matched
