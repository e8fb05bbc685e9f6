"""Actors and critics as TensorDictModules (SPEC 8), sized from the env's specs.

Per-UAV networks are TorchRL ``MultiAgentMLP`` (stacked parameters, one vmapped call for all
agents): decentralized for the actors and the local critics, centralized for MADDPG's critics.
The global critics see the joint observation and action through one plain MLP each; ``ddpg``'s
single agent maps the joint observation to the joint action.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP, TanhModule

OBS = ("agents", "observation")
ACTION = ("agents", "action")
LOCAL_Q = ("agents", "local_q")
GLOBAL_Q = ("agents", "global_q")


class JointMLP(nn.Module):
    """One network over all agents' inputs at once: ``[..., F, I] -> [..., F, O]`` (ddpg's agent)."""

    def __init__(self, n_agent_inputs: int, n_agent_outputs: int, n_agents: int, num_cells: list[int]):
        super().__init__()
        self.n_agents, self.n_agent_outputs = n_agents, n_agent_outputs
        self.mlp = MLP(
            in_features=n_agents * n_agent_inputs,
            out_features=n_agents * n_agent_outputs,
            num_cells=list(num_cells),
            activation_class=nn.ReLU,
        )

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        joint = torch.cat(inputs, dim=-1).flatten(-2)
        return self.mlp(joint).unflatten(-1, (self.n_agents, self.n_agent_outputs))


class CentralValue(nn.Module):
    """One value of the joint input ``[..., F, I] -> [..., F, 1]``, the same for every agent.

    A plain MLP rather than a shared-parameter ``MultiAgentMLP``: the twin global critics are
    stacked and vmapped by the loss (as TorchRL's TD3Loss does), which needs plain parameters.
    """

    def __init__(self, n_agent_inputs: int, n_agents: int, num_cells: list[int]):
        super().__init__()
        self.n_agents = n_agents
        self.mlp = MLP(
            in_features=n_agents * n_agent_inputs, out_features=1, num_cells=list(num_cells), activation_class=nn.ReLU
        )

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        value = self.mlp(torch.cat(inputs, dim=-1).flatten(-2))
        return value.unsqueeze(-2).expand(*value.shape[:-1], self.n_agents, 1)


def make_actor(env, hidden: list[int], joint: bool, device=None) -> TensorDictSequential:
    """Deterministic tanh-bounded policy writing ``("agents", "action")`` in [-1, 1]."""
    n_agents, obs_dim, act_dim = _sizes(env)
    if joint:
        net = JointMLP(obs_dim, act_dim, n_agents, hidden)
    else:
        net = MultiAgentMLP(
            obs_dim,
            act_dim,
            n_agents,
            centralized=False,
            share_params=False,
            num_cells=list(hidden),
            activation_class=nn.ReLU,
            device=device,
        )
    body = TensorDictModule(net, in_keys=[OBS], out_keys=[("agents", "param")])
    squash = TanhModule(in_keys=[("agents", "param")], out_keys=[ACTION], spec=env.full_action_spec_unbatched)
    return TensorDictSequential(body, squash).to(device or env.device)


def make_local_critic(env, hidden: list[int], kind: str, device=None) -> TensorDictModule:
    """Per-UAV ``Q_f``: decentralized (o_f, a_f), centralized (o, a), or joint (one team Q)."""
    n_agents, obs_dim, act_dim = _sizes(env)
    net = MultiAgentMLP(
        obs_dim + act_dim,
        1,
        n_agents,
        centralized=kind != "decentralized",
        share_params=kind == "joint",
        num_cells=list(hidden),
        activation_class=nn.ReLU,
        device=device,
    )
    return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[LOCAL_Q]).to(device or env.device)


def make_global_critic(env, hidden: list[int], device=None) -> TensorDictModule:
    """One of the twin ``Q_G(o, a)``: one value of the joint state-action, repeated per agent."""
    n_agents, obs_dim, act_dim = _sizes(env)
    net = CentralValue(obs_dim + act_dim, n_agents, hidden)
    return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[GLOBAL_Q]).to(device or env.device)


def _sizes(env) -> tuple[int, int, int]:
    obs_shape = env.full_observation_spec_unbatched[OBS].shape
    act_shape = env.full_action_spec_unbatched[ACTION].shape
    return obs_shape[-2], obs_shape[-1], act_shape[-1]
