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

Seeds (``train.seeds``, a batched run): ``S`` independent runs' networks are one stack of
``S * G`` members, seed-major (members ``k G .. (k + 1) G - 1`` are seed k's), each seed's members
on that seed's data: batch-first inputs gain a leading seed dim ``[S, N, ...]`` and member-first
tensors are ``[S G, N, ...]``. With one seed every function here does what it did without seeds.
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
        seeds: int = 1,
        layer_norm: bool = False,
    ):
        super().__init__()
        if seeds < 1 or members % seeds:
            raise ValueError(f"StackedMLP: {members} members do not split into seeds={seeds} runs")
        sizes = [in_features, *num_cells, out_features]
        self.members, self.seeds = members, seeds
        self.num_layers = len(sizes) - 1
        # LayerNorm without an affine part before every hidden activation (RLPD's critics; the next
        # layer's weights can take over a scale and shift): TorchRL's MLP with norm_class=nn.LayerNorm
        self.layer_norm = layer_norm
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
                x = self.hidden_activation(x)
        return x

    def hidden_activation(self, x: torch.Tensor) -> torch.Tensor:
        """What follows a hidden layer's product: the LayerNorm (if any), then the activation."""
        if self.layer_norm:
            x = nn.functional.layer_norm(x, x.shape[-1:])
        return torch.relu(x) if self.plain_relu else self.activation(x)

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
                x = self.hidden_activation(x)
        return x.view(*shape, -1)

    def member_of_each_seed(self, x: torch.Tensor, index: int, detach: bool = False) -> torch.Tensor:
        """Each seed's member ``index`` on that seed's input ``x[k]`` (``[S, ..., in]`` -> ``[S, ..., out]``),
        through :meth:`member` (its plain matmuls, whose rounding a batched matmul does not always share)."""
        per_seed = self.members // self.seeds
        outs = [self.member(x[k], k * per_seed + index, detach=detach) for k in range(self.seeds)]
        return outs[0].unsqueeze(0) if self.seeds == 1 else torch.stack(outs)


class MultiAgentStackedMLP(nn.Module):
    """A drop-in for TorchRL's ``MultiAgentMLP`` (``[..., F, in] -> [..., F, out]``) on :class:`StackedMLP`.

    ``centralized``: every agent's network sees all agents' inputs, flattened (``MultiAgentMLP``'s
    order: agent 0's features, then agent 1's, ...). ``share_params``: one network for all
    agents (centralized: its one output repeated per agent). ``seeds``: that many independent
    runs' networks (see the module docstring); inputs ``[..., F, in]`` then hold the seeds'
    batches one after the other along the leading dims (seed-major).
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
        seeds: int = 1,
        layer_norm: bool = False,
    ):
        super().__init__()
        self.n_agents, self.centralized, self.share_params = n_agents, centralized, share_params
        self.seeds = seeds
        in_features = n_agent_inputs * n_agents if centralized else n_agent_inputs
        members = seeds * (1 if share_params else n_agents)
        self.net = StackedMLP(
            in_features,
            n_agent_outputs,
            num_cells,
            members,
            activation_class,
            device=device,
            seeds=seeds,
            layer_norm=layer_norm,
        )

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = torch.cat(inputs, dim=-1) if len(inputs) > 1 else inputs[0]
        if x.shape[-2] != self.n_agents:
            raise ValueError(f"expected input with shape[-2]={self.n_agents} (agents), got {list(x.shape)}")
        out = self.forward_member_first(x.reshape(self.seeds, -1, *x.shape[-2:]))  # [S F, N, out]
        return batch_first(out, self.seeds).reshape(*x.shape[:-2], self.n_agents, -1)

    def forward_member_first(self, x: torch.Tensor) -> torch.Tensor:
        """``[N, F, in]`` (one seed) or ``[S, N, F, in]`` -> ``[S F, N, out]``: the loss's layout,
        without the final transpose."""
        x = x if x.dim() == 4 else x.unsqueeze(0)
        seeds, n = x.shape[:2]
        if self.centralized:
            out = self.net(seed_input(x.flatten(-2), self.net.members // seeds))  # [members, N, out]
        elif self.share_params:
            out = self.net(x.reshape(seeds, -1, x.shape[-1])).view(seeds, n, self.n_agents, -1)  # [S, N F, out]
            return member_first(out)
        else:
            out = self.net(member_first(x).contiguous())
        if not self.share_params:
            return out
        return out.unsqueeze(1).expand(seeds, self.n_agents, *out.shape[1:]).flatten(0, 1)


def member_first(x: torch.Tensor) -> torch.Tensor:
    """Batch-first ``[S, N, G, ...]`` -> member-first ``[S G, N, ...]`` (one seed: a view)."""
    return x.transpose(1, 2).flatten(0, 1)


def batch_first(x: torch.Tensor, seeds: int) -> torch.Tensor:
    """Member-first ``[S G, N, ...]`` -> batch-first ``[S, N, G, ...]`` (a view)."""
    return x.unflatten(0, (seeds, -1)).transpose(1, 2)


def seed_input(x: torch.Tensor, per_seed: int) -> torch.Tensor:
    """An input ``[S, N, in]`` that all ``per_seed`` members of each seed see: ``[S per_seed, N, in]``;
    with one seed ``[N, in]``, broadcast to the members without a copy."""
    if x.shape[0] == 1:
        return x[0]
    return x.unsqueeze(1).expand(x.shape[0], per_seed, *x.shape[1:]).flatten(0, 1)


def per_agent_input(obs: torch.Tensor, action_mf: torch.Tensor) -> torch.Tensor:
    """A decentralized critic's input ``[S F, N, O + A]`` from ``[S, N, F, O]`` (or ``[N, F, O]``)
    and member-first ``[S F, N, A]``."""
    obs = obs if obs.dim() == 4 else obs.unsqueeze(0)
    return torch.cat([member_first(obs), action_mf], dim=-1)


def joint_input(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """A centralized network's input ``[N, F (O + A)]``: ``MultiAgentMLP``'s order (o_1, a_1, o_2, ...)."""
    return torch.cat([obs, action], dim=-1).flatten(-2)


def substituted_joint_input(obs: torch.Tensor, action: torch.Tensor, own_mf: torch.Tensor) -> torch.Tensor:
    """``[S F, N, F (O + A)]``: row f of seed k is seed k's joint input with agent f's action
    ``own_mf[k F + f]``.

    The other agents' actions are ``action`` ``[S, N, F, A]`` (MADDPG's ``Q_f(o, a_-f, pi_f(o_f))``),
    observations ``[S, N, F, O]`` (one seed: both may drop the seed dim); gradient reaches
    ``own_mf`` only through its own row.
    """
    if obs.dim() == 3:
        obs, action = obs.unsqueeze(0), action.unsqueeze(0)
    n_agents = obs.shape[-2]
    pairs = torch.cat([obs, action], dim=-1)  # [S, N, F, O + A]
    own = torch.cat([member_first(obs), own_mf], dim=-1).unflatten(0, (obs.shape[0], n_agents))  # [S, F, N, O + A]
    eye = torch.eye(n_agents, dtype=torch.bool, device=obs.device).view(n_agents, 1, n_agents, 1)
    return torch.where(eye, own.unsqueeze(3), pairs.unsqueeze(1)).flatten(-2).flatten(0, 1)


def seed_means(value: torch.Tensor, seeds: int) -> torch.Tensor:
    """The mean of each seed's block ``[S]`` of a seed-major tensor (member-first ``[S G, ...]`` or
    batch-first ``[S, ...]``), each rounded as a run of that seed alone rounds its tensor's mean: a
    dense tensor's blocks are its rows (one reduction), an expanded one's are reduced block by block
    in their own layout (a row of its copy would sum in another order)."""
    if value.is_contiguous():
        return value.reshape(seeds, -1).mean(1)
    return torch.stack([block.mean() for block in value.chunk(seeds)])


@torch.no_grad()
def scale_output_layer(module: nn.Module, scale: float) -> None:
    """Scale the last layer's weights and biases of every :class:`StackedMLP` in ``module`` by
    ``scale`` (residual learning's start near zero: an actor's outputs, and so its correction, small)."""
    nets = [net for net in module.modules() if isinstance(net, StackedMLP)]
    if not nets:
        raise ValueError(f"scale_output_layer: {type(module).__name__} holds no StackedMLP")
    for net in nets:
        weight, bias = net.layers()[-1]
        weight.mul_(scale)
        bias.mul_(scale)
