"""Soft target updates of the losses that keep their target networks as module copies (the paper's
family, SAC): ``target <- (1 - w) target + w online``, as TorchRL's ``SoftUpdate`` moves them."""

from __future__ import annotations

import torch


class SoftTargetUpdate:
    """TorchRL's ``SoftUpdate`` for such a loss: ``target <- (1 - tau) target + tau online``.

    One ``lerp_`` per stacked weight tensor (about 20 for ``modified``), where TorchRL's updater
    walks its parameter tensordicts key by key (about 3 ms a call at the quick sizes).
    """

    def __init__(self, loss, tau: float):
        """``loss``: its ``online_networks()`` and ``target_networks()`` (alike by name), its ``seeds``."""
        self.tau = float(tau)
        online, target = loss.online_networks(), loss.target_networks()
        pairs = [
            (t, o) for name in online for t, o in zip(target[name].parameters(), online[name].parameters(), strict=True)
        ]
        # a batched run (train.seeds): one lerp_ per seed's block, so that every seed's numbers are
        # rounded as its own run rounds them (a vectorized kernel rounds a tensor's tail apart)
        seeds = loss.seeds
        self.pairs = [(t_k, o_k) for t, o in pairs for t_k, o_k in zip(t.chunk(seeds), o.chunk(seeds), strict=True)]

    @torch.no_grad()
    def step(self) -> None:
        for target, online in self.pairs:
            target.lerp_(online, self.tau)
