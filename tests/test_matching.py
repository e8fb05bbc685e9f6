"""Matchings of users to UAVs with a per-UAV cap (``uavvlc/matching.py``, the heuristic's tools): the
maximum matching is maximum-cardinality, ties by the largest total weight, batched; the greedy
one respects the capacity and the eligibility and is maximal."""

import itertools

import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from uavvlc.matching import greedy_match, max_matching


def brute_force(weight, eligible, capacity):
    """(pairs, total weight) of the best matching, by enumerating every user's UAV (or none)."""
    num_uavs, num_users = weight.shape
    best = (-1, -float("inf"))
    for choice in itertools.product(range(-1, num_uavs), repeat=num_users):
        load = [0] * num_uavs
        pairs, total = 0, 0.0
        for user, uav in enumerate(choice):
            if uav < 0:
                continue
            if not eligible[uav, user]:
                break
            load[uav] += 1
            pairs, total = pairs + 1, total + weight[uav, user].item()
        else:
            if max(load) <= capacity:
                best = max(best, (pairs, total))
    return best


@settings(max_examples=150, deadline=None)
@given(
    num_uavs=st.integers(1, 3),
    num_users=st.integers(1, 6),
    capacity=st.integers(1, 3),
    density=st.sampled_from([0.3, 0.6, 1.0]),
    seed=st.integers(0, 2**31 - 1),
)
def test_max_matching_is_maximum_then_heaviest(num_uavs, num_users, capacity, density, seed):
    generator = torch.Generator().manual_seed(seed)
    weight = torch.randn(num_uavs, num_users, generator=generator, dtype=torch.float64)
    eligible = torch.rand(num_uavs, num_users, generator=generator) < density
    matched = max_matching(weight, eligible, capacity)
    assert not (matched & ~eligible).any()
    assert (matched.sum(-1) <= capacity).all() and (matched.sum(-2) <= 1).all()
    pairs, total = brute_force(weight, eligible, capacity)
    assert matched.sum().item() == pairs
    assert abs(weight[matched].sum().item() - total) < 1e-9


def test_max_matching_beats_greedy_where_greedy_blocks_and_is_batched():
    # user 0 sees both UAVs and prefers UAV 0; user 1 sees only UAV 0; one user per UAV
    weight = torch.tensor([[2.0, 1.0], [1.0, 0.0]])
    eligible = torch.tensor([[True, True], [True, False]])
    assert greedy_match(weight, eligible, 1).sum() == 1
    assert torch.equal(max_matching(weight, eligible, 1), torch.tensor([[False, True], [True, False]]))
    generator = torch.Generator().manual_seed(1)
    weights = torch.randn(8, 3, 9, generator=generator)
    eligibles = torch.rand(8, 3, 9, generator=generator) < 0.5
    batched = max_matching(weights, eligibles, 3)
    for b in range(8):
        assert torch.equal(batched[b], max_matching(weights[b], eligibles[b], 3))


def test_greedy_match_respects_capacity_eligibility_and_is_maximal():
    generator = torch.Generator().manual_seed(0)
    score = torch.rand(64, 4, 11, generator=generator)
    eligible = torch.rand(64, 4, 11, generator=generator) < 0.5
    matched = greedy_match(score, eligible, capacity=2)
    assert (matched.sum(-1) <= 2).all() and (matched.sum(-2) <= 1).all()
    assert not (matched & ~eligible).any()
    unmatched = ~matched.any(-2, keepdim=True)
    room = matched.sum(-1, keepdim=True) < 2
    assert not (eligible & unmatched & room).any()  # no user left that a UAV with room could take
