"""One update as TorchRL's sota scripts make it for the families on TorchRL's losses (SAC, PPO): the
loss's terms summed, one backward, the whole gradient clipped to a norm, one Adam step over
parameter groups (each its own learning rate)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavvlc.learn.algorithms.base import check_finite
from uavvlc.learn.networks.ddpg import ACTION


class SummedLossUpdater:
    """Adam over ``groups`` (``[{"params": [...], "lr": ...}, ...]``), fused on CPU and CUDA; the
    checkpoint's ``updater`` entry."""

    def __init__(self, groups: list[dict], max_grad_norm: float, device, names: list):
        self.parameters = [p for group in groups for p in group["params"]]
        self.optimizer = torch.optim.Adam(groups, fused=torch.device(device).type in ("cpu", "cuda"))
        self.max_grad_norm, self.names = float(max_grad_norm), list(names)
        self.updates = 0

    def step(self, total: torch.Tensor, terms: TensorDictBase) -> None:
        """Step on ``total`` (the summed losses of ``terms``), unless it is not finite (raised first)."""
        check_finite(total, terms, self.names)
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.parameters, self.max_grad_norm)
        self.optimizer.step()
        self.updates += 1

    def state_dict(self) -> dict:
        return {"optimizer": self.optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])


def mean_action_norm(actor, batch: TensorDictBase) -> torch.Tensor:
    """``mean ||a||^2`` of the actor's deterministic action (its distribution's, ``tanh`` of its
    location) on ``batch``'s observations, with gradient: residual learning's action penalty."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = actor(batch.select(*actor.in_keys).clone()).get(ACTION)
    return action.pow(2).sum(-1).mean()
