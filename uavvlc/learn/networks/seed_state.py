"""One seed's part of a batched run's state, in a single run's format, and back (``train.seeds``).

A batched run's networks stack ``S`` seeds' weights seed-major on dim 0 (``[S G, ...]``,
:mod:`uavvlc.learn.networks.stacked`), and its optimizers step per-seed views of them, seed-major
(:class:`~uavvlc.learn.networks.seed_parameters.SeedParameters`: seed k's ``P`` tensors are the optimizer's
``k P .. (k + 1) P - 1``). So seed k's loss and optimizer states are slices of the batched ones,
shaped exactly as a single run of that seed has them: :func:`seed_loss_state` and
:func:`seed_optimizer_state` cut them out (a seed's checkpoint is a single run's, resumable as
one), and :func:`load_seed_loss_states` puts single runs' weights together (a batched run's
initial weights are those the seeds' single runs draw).
"""

from __future__ import annotations

import copy

import torch


def _stacked(batched: torch.Tensor, single: torch.Tensor, seeds: int) -> bool:
    """Whether ``batched`` holds ``seeds`` copies of ``single``'s shape along dim 0 (a network's weight)."""
    return seeds > 1 and single.dim() > 0 and batched.shape == (seeds * single.shape[0], *single.shape[1:])


def seed_slice(value: torch.Tensor, seeds: int, seed: int) -> torch.Tensor:
    """Seed ``seed``'s block of a seed-major tensor ``[S G, ...]`` (a view ``[G, ...]``)."""
    return value.unflatten(0, (seeds, -1))[seed]


def seed_loss_state(batched: dict, template: dict | None, seeds: int, seed: int) -> dict:
    """Seed ``seed``'s loss state in the format of ``template`` (a single run's ``loss.state_dict()``);
    a run of one seed's is ``batched`` itself."""
    if seeds == 1:
        return batched
    out = {}
    for key, single in template.items():
        value = batched[key]
        if isinstance(value, torch.Tensor) and _stacked(value, single, seeds):
            value = seed_slice(value, seeds, seed)
        out[key] = value.clone() if isinstance(value, torch.Tensor) else copy.deepcopy(value)
    return out


@torch.no_grad()
def load_seed_loss_states(loss, states: list[dict]) -> None:
    """Seed k's weights (online and target) of a batched ``loss`` from ``states[k]``, a single run's
    ``loss.state_dict()``; what the seeds share (the action bounds) must be equal in all of them."""
    seeds = len(states)
    for key, target in loss.state_dict(keep_vars=True).items():
        for seed, state in enumerate(states):
            single = state[key]
            if _stacked(target, single, seeds):
                seed_slice(target, seeds, seed).copy_(single)
            elif not torch.equal(target, single):
                raise ValueError(f"load_seed_loss_states: {key} differs between the seeds and is not stacked")


def seed_optimizer_state(batched: dict, sizes: list[int], seeds: int, seed: int) -> dict:
    """Seed ``seed``'s part of a batched run's ``optimizer.state_dict()``, a single run's: group g of
    ``sizes[g]`` parameters per seed holds every seed's, seed-major (seed k's ``k P_g .. (k + 1) P_g
    - 1`` within the group), and a single run numbers its parameters ``0 ..`` group after group."""
    state, groups, single_first, batched_first = {}, [], 0, 0
    for group, size in zip(batched["param_groups"], sizes, strict=True):
        for index in range(size):
            own = batched_first + seed * size + index
            if own in batched["state"]:
                state[single_first + index] = copy.deepcopy(batched["state"][own])
        groups.append({**group, "params": list(range(single_first, single_first + size))})
        single_first, batched_first = single_first + size, batched_first + seeds * size
    return {"state": state, "param_groups": groups}
