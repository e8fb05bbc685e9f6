"""One loss module for the four algorithms of SPEC 8.

What differs between ``modified``, ``maddpg``, ``dec_maddpg`` and ``ddpg`` is only which critics
exist and what each learns (``AlgoConfig``):

- the per-agent critic ``Q_f`` (``local_critic``): decentralized ``Q_f(o_f, a_f)`` or centralized
  ``Q_f(o, a)`` learning ``r_f``, or ddpg's joint ``Q(o, a)`` learning the team sum; DDPG targets
  ``r + gamma Q'(o', pi'(o'))``;
- optionally the twin global critics ``Q_G1, Q_G2(o, a)`` learning ``r_G`` with TD3 targets: the
  min of the twin targets, the target policy smoothed by clipped Gaussian noise.

The actor of agent f maximizes its critics at its own policy action, the other agents' actions
coming from the batch (MADDPG): ``-(Q_G1(o, a_-f, pi_f(o_f)) + Q_f(o_f, pi_f(o_f)))`` for
``modified``. Both terms pass gradient to the actor (the one public implementation of this
design detaches the global term); critic parameters are detached in the actor loss. Targets are
TorchRL target parameters (``convert_to_functional``), updated by ``SoftUpdate``; the TD(0)
return is TorchRL's ``td0_return_estimate``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.objectives import LossModule
from torchrl.objectives.utils import _vmap_func
from torchrl.objectives.value.functional import td0_return_estimate

from uavvlc.learn.config import AlgoConfig
from uavvlc.learn.models import ACTION, GLOBAL_Q, LOCAL_Q, OBS

REWARD = ("next", "agents", "reward")
GLOBAL_REWARD = ("next", "global_reward")
TERMINATED = ("next", "terminated")


class MultiAgentDDPGLoss(LossModule):
    actor_network: TensorDictSequential
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    local_critic: TensorDictModule
    local_critic_params: TensorDictParams
    target_local_critic_params: TensorDictParams
    global_critic: TensorDictModule
    global_critic_params: TensorDictParams
    target_global_critic_params: TensorDictParams

    def __init__(
        self,
        actor: TensorDictSequential,
        local_critic: TensorDictModule,
        global_critics: list[TensorDictModule] | None,
        algo: AlgoConfig,
        gamma: float,
    ):
        super().__init__()
        self.algo = algo
        self.gamma = gamma
        self.has_global = bool(global_critics)
        self.convert_to_functional(actor, "actor_network", create_target_params=True)
        self.convert_to_functional(local_critic, "local_critic", create_target_params=True)
        if self.has_global:
            # the twins are stacked (independently initialized) and called in one vmap, as TD3Loss does
            self.convert_to_functional(
                list(global_critics), "global_critic", expand_dim=len(global_critics), create_target_params=True
            )
            self._vmap_global = _vmap_func(self.global_critic, (None, 0), randomness="different")

    # -- helpers --------------------------------------------------------------------------------
    def _actor(self, obs: torch.Tensor, params: TensorDictParams) -> torch.Tensor:
        td = TensorDict({OBS: obs}, batch_size=obs.shape[:-2])
        with params.to_module(self.actor_network):
            return self.actor_network(td).get(ACTION)

    def _local_q(self, obs: torch.Tensor, action: torch.Tensor, params: TensorDictParams) -> torch.Tensor:
        td = TensorDict({OBS: obs, ACTION: action}, batch_size=obs.shape[:-2])
        with params.to_module(self.local_critic):
            return self.local_critic(td).get(LOCAL_Q)

    def _global_q(self, obs: torch.Tensor, action: torch.Tensor, params: TensorDictParams) -> torch.Tensor:
        """Both twins: ``[2, ..., F, 1]``."""
        td = TensorDict({OBS: obs, ACTION: action}, batch_size=obs.shape[:-2])
        return self._vmap_global(td, params).get(GLOBAL_Q)

    def _local_reward(self, batch: TensorDictBase) -> torch.Tensor:
        reward = batch.get(REWARD)  # [n, F, 1]
        if self.algo.critic == "joint":  # ddpg: one agent, the team's reward
            return reward.sum(-2, keepdim=True).expand_as(reward)
        return reward

    def _terminated(self, batch: TensorDictBase, like: torch.Tensor) -> torch.Tensor:
        return batch.get(TERMINATED).unsqueeze(-2).expand_as(like)

    def _substituted(self, own: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """``[F, n, F, A]``: in row f, agent f's action is ``own`` and the others' ``others``."""
        n_agents = own.shape[-2]
        eye = torch.eye(n_agents, dtype=torch.bool, device=own.device).view(n_agents, 1, n_agents, 1)
        return torch.where(eye, own.unsqueeze(0), others.unsqueeze(0))

    @staticmethod
    def _own_rows(q: torch.Tensor) -> torch.Tensor:
        """From ``[F, n, F, 1]`` (row f: agent f's action substituted) keep agent f's value of row f."""
        return torch.diagonal(q, dim1=0, dim2=2).permute(0, 2, 1)  # [n, 1, F] -> [n, F, 1]

    # -- losses ---------------------------------------------------------------------------------
    @torch.no_grad()
    def critic_targets(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """TD(0) targets ``[n, F, 1]``: DDPG for the local critic, TD3 for the global twins."""
        next_obs = batch.get(("next", *OBS))
        next_action = self._actor(next_obs, self.target_actor_network_params)
        local_reward = self._local_reward(batch)
        local_next = self._local_q(next_obs, next_action, self.target_local_critic_params)
        targets = {
            "local": td0_return_estimate(self.gamma, local_next, local_reward, self._terminated(batch, local_reward))
        }
        if self.has_global:
            noise = (torch.randn_like(next_action) * self.algo.target_noise).clamp(
                -self.algo.target_noise_clip, self.algo.target_noise_clip
            )
            smoothed = (next_action + noise).clamp(-1.0, 1.0)
            global_next = self._global_q(next_obs, smoothed, self.target_global_critic_params).min(0).values
            global_reward = batch.get(GLOBAL_REWARD).unsqueeze(-2).expand_as(global_next)
            targets["global"] = td0_return_estimate(
                self.gamma, global_next, global_reward, self._terminated(batch, global_next)
            )
        return targets

    def critic_loss(self, batch: TensorDictBase) -> TensorDict:
        obs, action = batch.get(OBS), batch.get(ACTION)
        targets = self.critic_targets(batch)
        local_pred = self._local_q(obs, action, self.local_critic_params)
        out = {
            "loss_local_critic": (local_pred - targets["local"]).pow(2).mean(),
            "local_q": local_pred.detach().mean(),
        }
        if self.has_global:
            global_pred = self._global_q(obs, action, self.global_critic_params)  # [2, n, F, 1]
            # each twin regresses on the same target; their values are repeated per agent, so the
            # mean over agents equals the per-sample squared error
            error = (global_pred - targets["global"].unsqueeze(0)).pow(2)
            out["loss_global_critic"] = error.mean(dim=(1, 2, 3)).sum()
            out["global_q"] = global_pred.detach()[0].mean()
        return TensorDict(out, batch_size=[])

    def actor_objective(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """Per-agent values ``[n, F, 1]`` that agent f's actor ascends, by critic."""
        obs, batch_action = batch.get(OBS), batch.get(ACTION)
        policy_action = self._actor(obs, self.actor_network_params)
        local_params = self.local_critic_params.detach()
        if self.algo.critic == "centralized":
            # Q_f(o, a_-f, pi_f(o_f)): one substituted joint action per agent, one batched call
            rows = self._substituted(policy_action, batch_action)
            obs_rows = obs.unsqueeze(0).expand(rows.shape[0], *obs.shape)
            terms = {"local": self._own_rows(self._local_q(obs_rows, rows, local_params))}
        else:  # decentralized Q_f(o_f, pi_f(o_f)), or ddpg's single agent Q(o, pi(o))
            terms = {"local": self._local_q(obs, policy_action, local_params)}
        if self.has_global:
            rows = self._substituted(policy_action, batch_action)
            obs_rows = obs.unsqueeze(0).expand(rows.shape[0], *obs.shape)
            # Q_G1 alone, as TD3 does: index the first twin instead of evaluating both
            first_twin = self.global_critic_params.detach()[0]
            td = TensorDict({OBS: obs_rows, ACTION: rows}, batch_size=rows.shape[:-2])
            with first_twin.to_module(self.global_critic):
                terms["global"] = self._own_rows(self.global_critic(td).get(GLOBAL_Q))
        return terms

    def actor_loss(self, batch: TensorDictBase) -> TensorDict:
        terms = self.actor_objective(batch)
        out = {"loss_actor": -sum(terms.values()).mean()}
        out |= {f"actor_{name}_q": value.detach().mean() for name, value in terms.items()}
        return TensorDict(out, batch_size=[])

    def forward(self, batch: TensorDictBase) -> TensorDict:
        return self.critic_loss(batch).update(self.actor_loss(batch))
