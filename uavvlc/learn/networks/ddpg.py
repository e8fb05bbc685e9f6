"""Actors and critics as TensorDictModules (SPEC 8), sized from the env's specs.

Per-UAV networks are :class:`~uavvlc.learn.networks.stacked.MultiAgentStackedMLP`, a drop-in for TorchRL's
``MultiAgentMLP`` that runs the agents' stacked weights as batched matmuls instead of ``vmap``
(docs/training.md, "Why stacked MLPs"): decentralized for the actors and the local critics,
centralized for MADDPG's critics, centralized with one shared network for ddpg's team critic.
The twin global critics are one :class:`~uavvlc.learn.networks.stacked.StackedMLP` of two members over the
joint observation and action; ddpg's single agent maps the joint observation to the joint action.
``seeds``: that many independent runs' networks in one stack (a batched run, ``train.seeds``), their
inputs seed-major along the batch (:mod:`uavvlc.learn.networks.stacked`). :func:`make_q_value` is a
critic for TorchRL's own losses (the TD3 family's ``TD3Loss``), a TensorDictModule on the executed action.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import TanhModule

from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.networks.stacked import MultiAgentStackedMLP, StackedMLP, joint_input, member_first, seed_input

OBS = ("agents", "observation")
ACTION = ("agents", "action")
EXECUTED_ACTION = ("agents", "executed_action")
STATE_ACTION_VALUE = ("agents", "state_action_value")
LOCAL_Q = ("agents", "local_q")
GLOBAL_Q = ("agents", "global_q")


class JointMLP(nn.Module):
    """One network over all agents' inputs at once: ``[..., F, I] -> [..., F, O]`` (ddpg's agent)."""

    def __init__(
        self, n_agent_inputs: int, n_agent_outputs: int, n_agents: int, num_cells: list[int], device=None, seeds=1
    ):
        super().__init__()
        self.n_agents, self.n_agent_outputs, self.seeds = n_agents, n_agent_outputs, seeds
        joint_in, joint_out = n_agents * n_agent_inputs, n_agents * n_agent_outputs
        self.net = StackedMLP(joint_in, joint_out, num_cells, seeds, device=device, seeds=seeds)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        batch = obs.shape[:-2]
        out = self.net(obs.reshape(self.seeds, -1, obs.shape[-2] * obs.shape[-1]))  # [S, N, F * O]
        return out.view(*batch, self.n_agents, self.n_agent_outputs)

    def forward_member_first(self, obs: torch.Tensor) -> torch.Tensor:
        """``[N, F, I]`` (one seed) or ``[S, N, F, I]`` -> ``[S F, N, O]``, the loss's layout."""
        return member_first(self.forward(obs if obs.dim() == 4 else obs.unsqueeze(0)))


class TwinJointValue(nn.Module):
    """The twin global critics: ``(obs, action) [..., F, *] -> [..., F, 2]``, twin k's value in
    channel k (one value of the joint input, repeated for every agent)."""

    def __init__(
        self, n_agent_inputs: int, n_agents: int, num_cells: list[int], device=None, seeds: int = 1, layer_norm=False
    ):
        super().__init__()
        self.n_agents, self.seeds = n_agents, seeds
        joint_in = n_agents * n_agent_inputs
        self.net = StackedMLP(joint_in, 1, num_cells, 2 * seeds, device=device, seeds=seeds, layer_norm=layer_norm)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        batch, seeds = obs.shape[:-2], self.seeds
        joint = joint_input(obs.reshape(seeds, -1, *obs.shape[-2:]), action.reshape(seeds, -1, *action.shape[-2:]))
        twins = self.net(seed_input(joint, 2)).view(seeds, 2, -1).transpose(1, 2)  # [S, N, 2]
        return twins.unsqueeze(-2).expand(seeds, -1, self.n_agents, 2).reshape(*batch, self.n_agents, 2)


def make_actor(env, hidden: list[int], joint: bool, device=None, seeds: int = 1) -> TensorDictSequential:
    """Deterministic tanh-bounded policy writing ``("agents", "action")`` in [-1, 1]."""
    n_agents, obs_dim, act_dim = _sizes(env)
    device = device or env.device
    if joint:
        net = JointMLP(obs_dim, act_dim, n_agents, hidden, device=device, seeds=seeds)
    else:
        net = MultiAgentStackedMLP(
            obs_dim,
            act_dim,
            n_agents,
            centralized=False,
            share_params=False,
            num_cells=hidden,
            device=device,
            seeds=seeds,
        )
    body = TensorDictModule(net, in_keys=[OBS], out_keys=[("agents", "param")])
    squash = TanhModule(in_keys=[("agents", "param")], out_keys=[ACTION], spec=env.full_action_spec_unbatched)
    return TensorDictSequential(body, squash).to(device)


def make_local_critic(
    env, hidden: list[int], kind: str, device=None, seeds: int = 1, layer_norm: bool = False
) -> TensorDictModule:
    """Per-UAV ``Q_f``: decentralized (o_f, a_f), centralized (o, a), or joint (one team Q).

    The critics see the action as executed (``3 + 2M`` values per UAV), also under partial control
    [D15], where the actors choose fewer. ``layer_norm``: a LayerNorm before every hidden activation.
    """
    n_agents, obs_dim, _ = _sizes(env)
    act_dim = env.cfg.action_dim
    net = MultiAgentStackedMLP(
        obs_dim + act_dim,
        1,
        n_agents,
        centralized=kind != "decentralized",
        share_params=kind == "joint",
        num_cells=hidden,
        device=device or env.device,
        seeds=seeds,
        layer_norm=layer_norm,
    )
    return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[LOCAL_Q])


def make_global_critic(
    env, hidden: list[int], device=None, seeds: int = 1, layer_norm: bool = False
) -> TensorDictModule:
    """The twin ``Q_G1, Q_G2(o, a)``, independently initialized, in one stacked module (the executed action)."""
    n_agents, obs_dim, _ = _sizes(env)
    inputs, device = obs_dim + env.cfg.action_dim, device or env.device
    net = TwinJointValue(inputs, n_agents, hidden, device=device, seeds=seeds, layer_norm=layer_norm)
    return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[GLOBAL_Q])


class ExecutedAction(nn.Module):
    """The executed action ``[..., F, 3 + 2M]`` from the heuristic's whole action and the agents' part."""

    def __init__(self, split):
        super().__init__()
        self.split = split

    def forward(self, heuristic: torch.Tensor, agents: torch.Tensor) -> torch.Tensor:
        return self.split.merge(heuristic, agents)


def make_q_value(env, hidden: list[int], centralised: bool, split, layer_norm: bool = False) -> TensorDictModule:
    """``Q_f`` on the observations and the executed action (under partial control [D15] the agents'
    part completed by the heuristic's decision stored beside it), writing ``("agents",
    "state_action_value")`` ``[..., F, 1]``: the critic TorchRL's losses map over their copies."""
    n_agents, obs_dim, _ = _sizes(env)
    net = MultiAgentStackedMLP(
        obs_dim + env.cfg.action_dim,
        1,
        n_agents,
        centralized=centralised,
        share_params=False,
        num_cells=hidden,
        device=env.device,
        layer_norm=layer_norm,
    )
    if split.full:
        return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[STATE_ACTION_VALUE])
    merge = TensorDictModule(ExecutedAction(split), in_keys=[HEURISTIC_ACTION, ACTION], out_keys=[EXECUTED_ACTION])
    value = TensorDictModule(net, in_keys=[OBS, EXECUTED_ACTION], out_keys=[STATE_ACTION_VALUE])
    return TensorDictSequential(merge, value)


def _sizes(env) -> tuple[int, int, int]:
    obs_shape = env.full_observation_spec_unbatched[OBS].shape
    act_shape = env.full_action_spec_unbatched[ACTION].shape
    return obs_shape[-2], obs_shape[-1], act_shape[-1]
