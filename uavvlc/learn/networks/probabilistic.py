"""The networks of the families on TorchRL's own losses (SAC, PPO), as TensorDictModules sized from
the env's specs, as BenchMARL's masac, isac, mappo and ippo build them.

- the actor: per UAV a :class:`~uavvlc.learn.networks.stacked.MultiAgentStackedMLP` (a tested
  drop-in for TorchRL's ``MultiAgentMLP``: docs/training.md, "Why stacked MLPs") to a location and
  a scale per action value (TorchRL's ``NormalParamExtractor``), TorchRL's ``ProbabilisticActor``
  with a ``TanhNormal`` within the action bounds: sampled when collecting, its deterministic action
  (``tanh`` of the location) under ``ExplorationType.DETERMINISTIC`` (every evaluation);
- SAC's critic ``Q_f(o_f, a_f)`` (centralised: ``Q_f(o_1..F, a_1..F)``) on the action as executed:
  under partial control [D15] the agents' part completed by the heuristic's decision stored beside
  it (:class:`ExecutedAction`, the loss never rebuilds it);
- PPO's critic ``V_f(o_f)`` (centralised: ``V_f(o_1..F)``).
"""

from __future__ import annotations

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal

from uavvlc.env.actions import ControlSplit
from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.networks.ddpg import ACTION, OBS
from uavvlc.learn.networks.stacked import MultiAgentStackedMLP

LOC, SCALE = ("agents", "loc"), ("agents", "scale")
EXECUTED_ACTION = ("agents", "executed_action")
STATE_ACTION_VALUE = ("agents", "state_action_value")
STATE_VALUE = ("agents", "state_value")
ACTION_LOG_PROB = ("agents", "action_log_prob")


def make_probabilistic_actor(env, hidden: list[int]) -> ProbabilisticActor:
    """Per UAV a TanhNormal policy over the agents' action (``("agents", "action")`` in its bounds),
    writing its log-probability (``("agents", "action_log_prob")``) when it samples."""
    n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
    spec = env.full_action_spec_unbatched
    act_dim = spec[ACTION].shape[-1]
    body = MultiAgentStackedMLP(
        obs_dim, 2 * act_dim, n_agents, centralized=False, share_params=False, num_cells=hidden, device=env.device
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


class ExecutedAction(nn.Module):
    """The executed action ``[..., F, 3 + 2M]`` from the heuristic's whole action and the agents' part."""

    def __init__(self, split: ControlSplit):
        super().__init__()
        self.split = split

    def forward(self, heuristic: torch.Tensor, agents: torch.Tensor) -> torch.Tensor:
        return self.split.merge(heuristic, agents)


def make_q_critic(
    env, hidden: list[int], centralised: bool, split: ControlSplit, layer_norm: bool = False
) -> TensorDictModule:
    """SAC's ``Q_f`` on the observations and the executed action, writing ``("agents", "state_action_value")``;
    ``layer_norm``: a LayerNorm before every hidden activation."""
    net = _value_net(env, env.cfg.action_dim, hidden, centralised, layer_norm)
    if split.full:
        return TensorDictModule(net, in_keys=[OBS, ACTION], out_keys=[STATE_ACTION_VALUE])
    merge = TensorDictModule(ExecutedAction(split), in_keys=[HEURISTIC_ACTION, ACTION], out_keys=[EXECUTED_ACTION])
    return TensorDictSequential(
        merge, TensorDictModule(net, in_keys=[OBS, EXECUTED_ACTION], out_keys=[STATE_ACTION_VALUE])
    )


def make_v_critic(env, hidden: list[int], centralised: bool, layer_norm: bool = False) -> TensorDictModule:
    """PPO's ``V_f`` on the observations, writing ``("agents", "state_value")``; ``layer_norm`` as above."""
    net = _value_net(env, 0, hidden, centralised, layer_norm)
    return TensorDictModule(net, in_keys=[OBS], out_keys=[STATE_VALUE])


def _value_net(env, extra_inputs: int, hidden: list[int], centralised: bool, layer_norm: bool):
    """One value per agent on its observation and ``extra_inputs`` more features (the action's)."""
    n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
    return MultiAgentStackedMLP(
        obs_dim + extra_inputs,
        1,
        n_agents,
        centralized=centralised,
        share_params=False,
        num_cells=hidden,
        device=env.device,
        layer_norm=layer_norm,
    )
