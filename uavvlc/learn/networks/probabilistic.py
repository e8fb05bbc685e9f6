"""The networks of the families on TorchRL's losses' arithmetic (SAC, PPO), sized from the env's
specs, as BenchMARL's masac, isac, mappo and ippo build them; ``seeds``: that many runs' networks
stacked (a batched run, :mod:`uavvlc.learn.networks.stacked`).

- the actor: per UAV a :class:`~uavvlc.learn.networks.stacked.MultiAgentStackedMLP` (a tested
  drop-in for TorchRL's ``MultiAgentMLP``: docs/training.md, "Why stacked MLPs") to a location and
  a scale per action value (TorchRL's ``NormalParamExtractor``), TorchRL's ``ProbabilisticActor``
  with a ``TanhNormal`` within the action bounds: sampled when collecting, its deterministic action
  (``tanh`` of the location) under ``ExplorationType.DETERMINISTIC`` (every evaluation);
- SAC's critics: :class:`QEnsemble`, the ``copies`` critics ``Q_f(o_f, a_f)`` (centralised:
  ``Q_f(o_1..F, a_1..F)``) of every seed in one stacked MLP, on the action as executed;
- PPO's critic ``V_f(o_f)`` (centralised: ``V_f(o_1..F)``).
"""

from __future__ import annotations

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal

from uavvlc.learn.networks.ddpg import ACTION, OBS
from uavvlc.learn.networks.stacked import MultiAgentStackedMLP, StackedMLP, member_first, seed_input

LOC, SCALE = ("agents", "loc"), ("agents", "scale")
STATE_VALUE = ("agents", "state_value")
ACTION_LOG_PROB = ("agents", "action_log_prob")


def make_probabilistic_actor(env, hidden: list[int], seeds: int = 1) -> ProbabilisticActor:
    """Per UAV a TanhNormal policy over the agents' action (``("agents", "action")`` in its bounds),
    writing its log-probability (``("agents", "action_log_prob")``) when it samples."""
    n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
    spec = env.full_action_spec_unbatched
    act_dim = spec[ACTION].shape[-1]
    body = MultiAgentStackedMLP(
        obs_dim,
        2 * act_dim,
        n_agents,
        centralized=False,
        share_params=False,
        num_cells=hidden,
        device=env.device,
        seeds=seeds,
    )
    module = TensorDictModule(nn.Sequential(body, NormalParamExtractor()), in_keys=[OBS], out_keys=[LOC, SCALE])
    return ProbabilisticActor(
        module=module,
        spec=spec,
        in_keys=[LOC, SCALE],
        out_keys=[ACTION],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec[ACTION].space.low, "high": spec[ACTION].space.high},
        return_log_prob=True,
        log_prob_key=ACTION_LOG_PROB,
    )


class QEnsemble(nn.Module):
    """``copies`` critics per agent (SAC's ``num_qvalue_nets``) of ``seeds`` runs, one stacked MLP
    of ``seeds x copies x F`` members (seed-major, then copy, then agent): ``(obs, action)
    [..., F, *] -> [copies, ..., F, 1]``, the layout TorchRL's ``SACLoss`` gives its critics'
    values (it maps one critic over an expanded copy of its parameters with ``vmap``; one batched
    matmul over the copies computes the same).

    Initialized as ``SACLoss`` initializes its copies from one critic: the critic drawn as a
    network per agent, then every weight tensor of every copy drawn uniform between that
    tensor's min and max (TorchRL's ``LossModule.convert_to_functional`` with ``expand_dim``),
    in the same order, so a run of one seed starts where TorchRL's loss would.
    """

    def __init__(
        self,
        n_agent_inputs: int,
        n_agents: int,
        copies: int,
        hidden: list[int],
        centralised: bool,
        seeds: int = 1,
        device=None,
        layer_norm: bool = False,
    ):
        super().__init__()
        self.n_agents, self.copies, self.seeds, self.centralised = n_agents, copies, seeds, centralised
        in_features = n_agent_inputs * n_agents if centralised else n_agent_inputs
        members = seeds * copies * n_agents
        # the stack built without drawing (its weights are the copies', below), then the critic SACLoss is given
        self.net = StackedMLP(in_features, 1, hidden, members, device="meta", seeds=seeds, layer_norm=layer_norm)
        self.net = self.net.to_empty(device=device or "cpu")
        one = StackedMLP(in_features, 1, hidden, n_agents, device=device, layer_norm=layer_norm)
        with torch.no_grad():
            for (weight, bias), (one_weight, one_bias) in zip(self.net.layers(), one.layers(), strict=True):
                for stacked, single in ((weight, one_weight), (bias, one_bias)):
                    draw = single.expand(copies, *single.shape).clone()
                    draw.uniform_(draw.min().item(), draw.max().item())
                    stacked.copy_(draw.flatten(0, 1).repeat(seeds, *[1] * (single.dim() - 1)))

    def forward(self, obs: torch.Tensor, action: torch.Tensor, detach: bool = False) -> torch.Tensor:
        """``detach``: the weights pass no gradient (an actor ascending its critics), the inputs do."""
        x = torch.cat([obs, action], dim=-1)
        batch, seeds, copies = x.shape[:-2], self.seeds, self.copies
        x = x.reshape(seeds, -1, *x.shape[-2:])  # [S, N, F, in]
        if self.centralised:  # every member of a seed reads its joint input
            inputs = seed_input(x.flatten(-2), copies * self.n_agents)
        else:  # member (k, q, f) reads agent f's input of seed k
            per_agent = member_first(x).unflatten(0, (seeds, self.n_agents))  # [S, F, N, in]
            inputs = per_agent.unsqueeze(1).expand(seeds, copies, *per_agent.shape[1:]).flatten(0, 2)
        out = self.net(inputs, detach=detach).view(seeds, copies, self.n_agents, -1, 1)  # [S, Q, F, N, 1]
        return out.permute(1, 0, 3, 2, 4).reshape(copies, *batch, self.n_agents, 1)


def make_q_ensemble(
    env, hidden: list[int], centralised: bool, copies: int, seeds: int = 1, layer_norm: bool = False
) -> QEnsemble:
    """SAC's critics on the observations and the executed action (``3 + 2M`` values per UAV, also
    under partial control [D15]); ``layer_norm``: a LayerNorm before every hidden activation."""
    n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
    inputs = obs_dim + env.cfg.action_dim
    return QEnsemble(inputs, n_agents, copies, hidden, centralised, seeds, env.device, layer_norm)


def make_v_critic(
    env, hidden: list[int], centralised: bool, layer_norm: bool = False, seeds: int = 1
) -> TensorDictModule:
    """PPO's ``V_f`` on the observations, writing ``("agents", "state_value")``; ``layer_norm`` as above."""
    n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
    net = MultiAgentStackedMLP(
        obs_dim,
        1,
        n_agents,
        centralized=centralised,
        share_params=False,
        num_cells=hidden,
        device=env.device,
        layer_norm=layer_norm,
        seeds=seeds,
    )
    return TensorDictModule(net, in_keys=[OBS], out_keys=[STATE_VALUE])
