"""SHAC's two losses (Xu et al. ICLR 2022; SPEC 8c) as a TorchRL ``LossModule``.

- The actor's, over a window of ``H`` decisions rolled through the differentiable env with the
  actor in the graph: ``-(sum_t gamma^t rbar_t + gamma^H (1 - terminated) Vbar'(o_H)) / H``,
  ``rbar`` the team's reward (the mean of the UAVs' local rewards), ``Vbar'`` the target critic's
  value of the window's last state (averaged over the UAVs; no gradient into the critic), the
  mean over the scenarios. Its gradient is the return's exact gradient through the physics (with
  the env's surrogates at its steps) in every command of the window.
- The critic's: ``V_f(o_f)`` regressed on TD(lambda) targets of the team's return, computed on the
  window's (detached) transitions with the target critic by TorchRL's ``TDLambdaEstimator``
  (:meth:`make_value_estimator`), every UAV's target the team's.

Nothing of TorchRL's losses computes a return through an env's graph, so the actor's term is
written here; the critic's targets and conventions (``_AcceptedKeys``, ``set_keys``, the value
estimator) are TorchRL's.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule, ValueEstimators
from torchrl.objectives.value import TDLambdaEstimator


class ShacLoss(LossModule):
    """SHAC's actor and critic losses; see the module docstring."""

    @dataclass
    class _AcceptedKeys:
        """Where the losses read a window (``set_keys`` changes them)."""

        observation: NestedKey = ("agents", "observation")
        param: NestedKey = ("agents", "param")  # the actor's pre-tanh outputs
        reward: NestedKey = ("agents", "reward")  # under "next": the UAVs' local rewards [.., F, 1]
        team_reward: NestedKey = ("agents", "team_reward")  # under "next": their mean, every UAV's
        value: NestedKey = ("agents", "state_value")
        value_target: NestedKey = ("agents", "value_target")
        done: NestedKey = ("agents", "done")
        terminated: NestedKey = ("agents", "terminated")

    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TDLambda

    def __init__(
        self,
        actor_network: TensorDictModule,
        critic_network: TensorDictModule,
        *,
        gamma: float,
        saturation_penalty: float = 0.0,
    ):
        """``saturation_penalty``: ``c`` of ``c * mean(x^2)`` on the actor's pre-tanh outputs over
        the window (``loss_saturation``; 0: none): a saturated tanh passes almost no gradient."""
        super().__init__()
        self.actor_network, self.critic_network = actor_network, critic_network
        self.target_critic_network = copy.deepcopy(critic_network).requires_grad_(False)
        self.gamma, self.seeds = float(gamma), 1
        self.saturation_penalty = float(saturation_penalty)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(
                value=self.tensor_keys.value,
                value_target=self.tensor_keys.value_target,
                reward=self.tensor_keys.team_reward,
                done=self.tensor_keys.done,
                terminated=self.tensor_keys.terminated,
            )

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> ShacLoss:
        """TD(lambda) (SHAC's) with the target critic: ``hyperparams`` ``gamma``, ``lmbda``."""
        value_type = value_type or self.default_value_estimator
        if value_type != ValueEstimators.TDLambda:
            raise NotImplementedError(f"ShacLoss: value estimator {value_type}: only TDLambda (SHAC's)")
        self._value_estimator = TDLambdaEstimator(value_network=self.target_critic_network, **hyperparams)
        self._forward_value_estimator_keys()
        return self

    def online_networks(self) -> dict[str, torch.nn.Module]:
        return {"critic_network": self.critic_network}

    def target_networks(self) -> dict[str, torch.nn.Module]:
        return {"critic_network": self.target_critic_network}

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        return [keys.observation, ("next", keys.observation), ("next", keys.reward), ("next", keys.done)]

    # -- the window's data ----------------------------------------------------------------------
    def with_team_reward(self, window: TensorDictBase) -> TensorDictBase:
        """``("next", team_reward)``: the UAVs' mean local reward, every UAV's (the return both losses use)."""
        reward = window.get(("next", self.tensor_keys.reward))  # [..., F, 1]
        window.set(("next", self.tensor_keys.team_reward), reward.mean(-2, keepdim=True).expand_as(reward))
        return window

    @torch.no_grad()
    def value_targets(self, window: TensorDictBase) -> TensorDictBase:
        """TD(lambda) targets of the team's return on the window's detached transitions ``[B, H]``."""
        data = self.with_team_reward(window.detach())
        return self.value_estimator(data)

    # -- the losses -----------------------------------------------------------------------------
    def actor_loss(self, window: TensorDictBase) -> TensorDict:
        """``loss_actor`` from a window ``[B, H]`` whose rewards and last observation are in the
        actor's graph (the env's differentiable path)."""
        keys = self.tensor_keys
        team = window.get(("next", keys.reward)).mean((-2, -1))  # [B, H]
        horizon = team.shape[-1]
        discounts = self.gamma ** torch.arange(horizon, dtype=team.dtype, device=team.device)
        last = window[..., -1].get("next")
        value = self.target_critic_network(last.select(keys.observation).clone()).get(keys.value)  # [B, F, 1]
        alive = 1.0 - last.get(keys.terminated).to(team.dtype).mean((-2, -1))  # [B]
        ret = (team * discounts).sum(-1) + self.gamma**horizon * alive * value.mean((-2, -1))
        out = TensorDict({"loss_actor": -(ret / horizon).mean()}, batch_size=[])
        if self.saturation_penalty:
            out["loss_saturation"] = self.saturation_penalty * window.get(keys.param).pow(2).mean()
        return out

    def critic_loss(self, batch: TensorDictBase) -> TensorDict:
        """``loss_critic``: the mean squared error of ``V_f(o_f)`` against the batch's value targets."""
        keys = self.tensor_keys
        value = self.critic_network(batch.select(keys.observation).clone()).get(keys.value)
        return TensorDict({"loss_critic": (value - batch.get(keys.value_target)).pow(2).mean()}, batch_size=[])

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """Both losses on a window whose value targets are in (``value_targets``)."""
        out = self.actor_loss(tensordict)
        out.update(self.critic_loss(tensordict.detach()))
        return out
