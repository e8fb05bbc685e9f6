"""Several independent MLPs with stacked weights, run as batched matmuls (``torch.baddbmm``).

Why this exists (docs/training.md, "Why stacked MLPs"): the per-agent actors and critics and
the twin global critics are ``G`` small networks of one shape. TorchRL's ``MultiAgentMLP`` runs
them through ``torch.vmap``, which on this CPU build costs about 0.6 ms per linear layer whatever
its size, against 0.04-0.09 ms for the same product as one ``bmm``; at the quick sizes the vmap
overhead was most of an update. :class:`StackedMLP` holds the ``G`` networks' weights as
``[G, in, out]`` tensors and evaluates all of them with one ``baddbmm`` per layer;
:class:`MultiAgentStackedMLP` is a drop-in for ``MultiAgentMLP`` built on it (same arguments,
same input and output shapes, same initialization law), tested against it on copied weights.

Layout: member-first. Per-member inputs are ``[G, N, in]``; an input that every member sees (a
centralized critic's joint input) is ``[N, in]`` and is broadcast to the members without a copy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn


class StackedMLP(nn.Module):
    """``G`` MLPs ``in -> num_cells... -> out`` with the same activation, weights stacked."""

    def __init__(
        self,
        in_features: int,
        out_features: int,
        num_cells: Sequence[int],
        members: int,
        activation_class: type[nn.Module] = nn.ReLU,
        device=None,
        dtype=None,
    ):
        super().__init__()
        sizes = [in_features, *num_cells, out_features]
        self.members = members
        self.num_layers = len(sizes) - 1
        # one attribute per tensor (weight0, bias0, ...): fetching them is a dict lookup, where an
        # nn.ParameterList costs about 5 us per element and call, a tenth of a small layer's matmul
        self.parameter_names = tuple((f"weight{i}", f"bias{i}") for i in range(self.num_layers))
        for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
            self.register_parameter(
                f"weight{i}", nn.Parameter(torch.empty(members, fan_in, fan_out, device=device, dtype=dtype))
            )
            self.register_parameter(
                f"bias{i}", nn.Parameter(torch.empty(members, 1, fan_out, device=device, dtype=dtype))
            )
        self.activation = activation_class()
        # ReLU as the function nn.ReLU calls, without a module call per layer
        self.plain_relu = activation_class is nn.ReLU
        self.reset_parameters()

    def layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``(weight [G, in, out], bias [G, 1, out])`` of every layer, input first."""
        return [(getattr(self, weight), getattr(self, bias)) for weight, bias in self.parameter_names]

    def reset_parameters(self) -> None:
        """``nn.Linear``'s initialization, member by member: U(-1/sqrt(in), 1/sqrt(in))."""
        with torch.no_grad():
            for weight, bias in self.layers():
                bound = 1.0 / math.sqrt(weight.shape[1])
                weight.uniform_(-bound, bound)
                bias.uniform_(-bound, bound)

    def forward(self, x: torch.Tensor, detach: bool = False) -> torch.Tensor:
        """``[G, N, in]`` (or ``[N, in]``, one input seen by every member) -> ``[G, N, out]``.

        ``detach``: the weights pass no gradient (an actor ascending a critic), the input does.
        """
        if x.dim() == 2:
            x = x.expand(self.members, *x.shape)
        last = self.num_layers - 1
        for i, (weight_name, bias_name) in enumerate(self.parameter_names):
            weight, bias = getattr(self, weight_name), getattr(self, bias_name)
            if detach:
                weight, bias = weight.detach(), bias.detach()
            x = torch.baddbmm(bias, x, weight)
            if i < last:
                x = torch.relu(x) if self.plain_relu else self.activation(x)
        return x

    def member(self, x: torch.Tensor, index: int, detach: bool = False) -> torch.Tensor:
        """Member ``index`` alone on ``[..., in]`` -> ``[..., out]`` (plain matmuls).

        ``detach``: the member's weights pass no gradient (an actor ascending a critic).
        """
        shape = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        for i, (weight, bias) in enumerate(self.layers()):
            weight, bias = weight[index], bias[index, 0]
            if detach:
                weight, bias = weight.detach(), bias.detach()
            x = torch.addmm(bias, x, weight)
            if i < self.num_layers - 1:
                x = torch.relu(x) if self.plain_relu else self.activation(x)
        return x.view(*shape, -1)


class MultiAgentStackedMLP(nn.Module):
    """A drop-in for TorchRL's ``MultiAgentMLP`` (``[..., F, in] -> [..., F, out]``) on :class:`StackedMLP`.

    ``centralized``: every agent's network sees all agents' inputs, flattened (``MultiAgentMLP``'s
    order: agent 0's features, then agent 1's, ...). ``share_params``: one network for all
    agents (centralized: its one output repeated per agent).
    """

    def __init__(
        self,
        n_agent_inputs: int,
        n_agent_outputs: int,
        n_agents: int,
        *,
        centralized: bool,
        share_params: bool,
        num_cells: Sequence[int],
        activation_class: type[nn.Module] = nn.ReLU,
        device=None,
    ):
        super().__init__()
        self.n_agents, self.centralized, self.share_params = n_agents, centralized, share_params
        in_features = n_agent_inputs * n_agents if centralized else n_agent_inputs
        members = 1 if share_params else n_agents
        self.net = StackedMLP(in_features, n_agent_outputs, num_cells, members, activation_class, device=device)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = torch.cat(inputs, dim=-1) if len(inputs) > 1 else inputs[0]
        if x.shape[-2] != self.n_agents:
            raise ValueError(f"expected input with shape[-2]={self.n_agents} (agents), got {list(x.shape)}")
        out = self.forward_member_first(x.reshape(-1, *x.shape[-2:]))  # [F, N, out]
        return out.transpose(0, 1).reshape(*x.shape[:-2], self.n_agents, -1)

    def forward_member_first(self, x: torch.Tensor) -> torch.Tensor:
        """``[N, F, in]`` -> ``[F, N, out]``: the loss's layout, without the final transpose."""
        if self.centralized:
            out = self.net(x.flatten(-2))  # [members, N, out]
        elif self.share_params:
            out = self.net(x.reshape(1, -1, x.shape[-1])).view(1, *x.shape[:-1], -1)  # [1, N*F, out]
            return out[0].transpose(0, 1)
        else:
            out = self.net(x.transpose(0, 1).contiguous())
        return out.expand(self.n_agents, *out.shape[1:]) if self.share_params else out


def per_agent_input(obs: torch.Tensor, action_mf: torch.Tensor) -> torch.Tensor:
    """A decentralized critic's input ``[F, N, O + A]`` from ``[N, F, O]`` and member-first ``[F, N, A]``."""
    return torch.cat([obs.transpose(0, 1), action_mf], dim=-1)


def joint_input(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """A centralized network's input ``[N, F (O + A)]``: ``MultiAgentMLP``'s order (o_1, a_1, o_2, ...)."""
    return torch.cat([obs, action], dim=-1).flatten(-2)


def substituted_joint_input(obs: torch.Tensor, action: torch.Tensor, own_mf: torch.Tensor) -> torch.Tensor:
    """``[F, N, F (O + A)]``: row f is the joint input with agent f's action ``own_mf[f]``.

    The other agents' actions are ``action`` ``[N, F, A]`` (MADDPG's ``Q_f(o, a_-f, pi_f(o_f))``);
    gradient reaches ``own_mf`` only through its own row.
    """
    n_agents = obs.shape[-2]
    pairs = torch.cat([obs, action], dim=-1)  # [N, F, O + A]
    own = torch.cat([obs.transpose(0, 1), own_mf], dim=-1)  # [F, N, O + A]
    eye = torch.eye(n_agents, dtype=torch.bool, device=obs.device).view(n_agents, 1, n_agents, 1)
    return torch.where(eye, own.unsqueeze(2), pairs.unsqueeze(0)).flatten(-2)
