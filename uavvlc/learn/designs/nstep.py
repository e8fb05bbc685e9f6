"""Multi-step value targets (SPEC 8b, ``train.n_step``): each backup reaches ``n`` decisions ahead.

With one-step targets a critic's values reach only as far ahead as its target network has been
backed up: about ``updates * tau / policy_delay`` decisions. At 10 decisions per frame that is a
fraction of a second at the presets' budgets (docs/results/learning/), where a UAV needs seconds to
reach its users. ``n``-step targets ``sum_(k<m) gamma^k r_(t+k) + gamma^m Q'(s_(t+m), pi'(s_(t+m)))``
(``m = n``, or fewer where the episode ends within the window) move every backup ``n`` decisions.

:class:`NStepReturns` is the collector's postproc after :class:`~uavvlc.learn.designs.agent_done.AgentDone`:
it keeps the last ``n - 1`` steps of every scenario between batches (TorchRL's postproc
``MultiStep`` has no such memory and its replay-buffer ``MultiStepTransform`` needs a time-shaped
storage), so every transition gets its full window, ``n - 1`` decisions late. It rewrites the
rewards (the agents' and the global one) as the windows' discounted sums, the ``"next"`` entries as
the window's last, and writes ``steps_to_next_obs`` (``m``, at the root and per agent), which
TorchRL's ``TD0Estimator`` reads to discount the bootstrap by ``gamma ** m``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import Transform

STEPS = "steps_to_next_obs"
AGENT_STEPS = ("agents", STEPS)
REWARDS = (("agents", "reward"), "global_reward")


class NStepReturns(Transform):
    """``n``-step transitions from a collector's ``[B, T]`` batches (see the module docstring)."""

    def __init__(self, n_steps: int, gamma: float):
        super().__init__()
        if n_steps < 1:
            raise ValueError(f"train.n_step={n_steps}: allowed an integer >= 1")
        self.n_steps, self.gamma = int(n_steps), float(gamma)
        self.pending: TensorDictBase | None = None  # the last n - 1 steps of every scenario

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        data = tensordict if self.pending is None else torch.cat([self.pending, tensordict], dim=1)
        ready = data.shape[1] - (self.n_steps - 1)  # windows that end within data
        self.pending = data[:, max(ready, 0) :].clone()
        if ready <= 0:  # n - 1 > the steps held (n > a frame's decisions): no window ends yet
            return with_steps(data[:, :0].clone(), data.get(("next", "done"))[:, :0].long())
        out = data[:, :ready].clone()
        dtype = out.get(("next", "agents", "reward")).dtype
        done = data.get(("next", "done")).to(dtype)  # [B, L, 1]
        alive = torch.ones_like(done[:, :ready])
        steps = torch.zeros_like(alive)
        sums = {key: torch.zeros_like(out.get(("next", key))) for key in REWARDS}
        for k in range(self.n_steps):  # a window stops after the step that ends its episode
            for key in REWARDS:
                reward = data.get(("next", key))[:, k : k + ready]
                sums[key] += (self.gamma**k) * _like(alive, reward) * reward
            steps += alive
            alive = alive * (1.0 - done[:, k : k + ready])
        last = torch.arange(ready, device=steps.device).view(1, ready) + steps.squeeze(-1).long() - 1  # [B, ready]
        out.set("next", _gather_time(data.get("next"), last))
        for key, value in sums.items():
            out.set(("next", key), value)
        return with_steps(out, steps.long())

    def state_dict(self, *args, **kwargs) -> dict:
        return {"pending": None if self.pending is None else self.pending.to_dict()}

    def load_state_dict(self, state: dict, *args, **kwargs) -> None:
        pending = state.get("pending")
        self.pending = None if pending is None else TensorDict(pending, batch_size=_time_batch(pending))


def with_steps(out: TensorDictBase, steps: torch.Tensor) -> TensorDictBase:
    """``out`` with its windows' lengths ``steps`` ``[B, L, 1]`` at the root and per agent."""
    reward_shape = out.get(("next", "agents", "reward")).shape  # [B, L, F, 1]
    out.set(STEPS, steps)
    out.set(AGENT_STEPS, steps.unsqueeze(-2).expand(reward_shape))
    return out


def _like(mask: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
    """A ``[B, L, 1]`` mask shaped for ``value`` (per agent ``[B, L, F, 1]``)."""
    return mask.view(*mask.shape[:2], *([1] * (value.dim() - 2)))


def _gather_time(td: TensorDictBase, index: torch.Tensor) -> TensorDictBase:
    """``td[b, index[b, t]]`` for a ``[B, L]`` tensordict and a ``[B, T]`` index."""
    batch, length = td.shape[:2]
    flat = (torch.arange(batch, device=index.device).view(batch, 1) * length + index).reshape(-1)
    return td.reshape(-1)[flat].reshape(batch, index.shape[1])


def _time_batch(pending: dict) -> list[int]:
    """The ``[B, L]`` batch size of a saved pending tensordict (from any of its tensors)."""
    for value in pending.values():
        if isinstance(value, dict):
            return _time_batch(value)
        return list(value.shape[:2])
    return [0, 0]
