"""Each seed's parameters as tensors of their own, over the stacked weights of a batched run.

A batched run (``train.seeds = S``) keeps its networks' weights stacked, ``[S G, ...]`` seed-major
(:mod:`uavvlc.learn.networks.stacked`), so that one batched matmul runs every seed. Its optimizer steps
:class:`SeedParameters`: one leaf tensor per seed and weight, each a view of that seed's slice of
the stacked weight (the same memory). Adam is elementwise, yet a fused kernel rounds the tail of a
tensor that fills no whole vector register apart from the rest: over the stacked tensor, a seed's
elements would sit elsewhere in it than in a run of its own and could round differently. Over the
views every seed's tensors are shaped, stepped and rounded as a run of one seed's, and the
optimizer's state of seed k is exactly what that run's would be (``uavvlc.learn.networks.seed_state``).
"""

from __future__ import annotations

import torch
from torch import nn


class SeedParameters:
    """Per-seed leaf views of stacked parameters (``[S G, ...]`` each, seed-major); one seed: the
    parameters themselves."""

    def __init__(self, stacked: list[nn.Parameter], seeds: int):
        self.stacked, self.seeds = list(stacked), int(seeds)
        for param in self.stacked:
            if param.shape[0] % self.seeds:
                raise ValueError(f"SeedParameters: a weight {list(param.shape)} does not split into {seeds} seeds")
        if self.seeds == 1:  # a run of one seed steps its parameters themselves
            self.views = [self.stacked]
            return
        with torch.no_grad():
            # views[k][i]: seed k's slice of stacked weight i, a leaf sharing its memory
            self.views = [
                [nn.Parameter(p.data.unflatten(0, (self.seeds, -1))[k]) for p in self.stacked]
                for k in range(self.seeds)
            ]

    def parameters(self) -> list[nn.Parameter]:
        """Every seed's views, seed-major: seed k's are ``[k P, (k + 1) P)`` of the ``S P``."""
        return [view for seed in self.views for view in seed]

    def zero_grad(self) -> None:
        """No gradient on the stacked weights or their views (before a backward)."""
        for param in self.stacked:
            param.grad = None
        for seed in self.views:
            for view in seed:
                view.grad = None

    def share_grads(self) -> None:
        """Each view's gradient: its seed's slice of the stacked weight's (after a backward)."""
        if self.seeds == 1:
            return
        for index, param in enumerate(self.stacked):
            if param.grad is None:
                continue
            grads = param.grad.unflatten(0, (self.seeds, -1))
            for seed in range(self.seeds):
                self.views[seed][index].grad = grads[seed]
