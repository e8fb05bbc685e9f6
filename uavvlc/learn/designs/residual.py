"""Residual learning over a base controller (SPEC 8b, revision 5; Silver et al. 2018, "Residual
Policy Learning"; Johannink et al. 2019), ``design.residual``, as a TorchRL transform.

:class:`ResidualControl` over the env the agents act in: after every reset and step it writes the
base controller's decision for the new state (the heuristic at ``design.residual_base_margin``, or
the ceiling [D17]), its agents' part (:class:`~uavvlc.env.actions.ControlSplit`: all of it, or the
part partial control [D15] leaves the agents) under ``("agents", "base_action")`` and appended to
the observation, so the actors and the critics see it; before a step the agents' action ``a`` (in
``[-1, 1]``, a correction) becomes the executed part ``clip(base + residual_scale a, -1, 1)``. So a
zero residual flies the base exactly. The safeguards that keep the start at the base (the actors'
last layer scaled by ``design.residual_init``, critic burn-in, an action penalty) are the
algorithms' (:mod:`uavvlc.learn.algorithms`). The env stays the physics.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import Transform

from uavvlc.env.actions import ACTION_HIGH, ACTION_LOW
from uavvlc.learn.designs.waypoint import OBSERVATION
from uavvlc.policies import ACTION, CeilingPolicy, HeuristicPolicy

BASE_ACTION = ("agents", "base_action")


def base_controller(env, base: str, margin: float | None):
    """The residual's base for ``env`` (a plain ``UavVlcEnv``): the heuristic (at ``margin`` m of
    coverage margin, None: its own) or the ceiling."""
    if base == "ceiling":
        return CeilingPolicy(env)
    return HeuristicPolicy(env) if margin is None else HeuristicPolicy(env, coverage_margin=float(margin))


class ResidualControl(Transform):
    """The agents' action as a correction to a base controller's; see the module docstring."""

    def __init__(self, env, split, base: str, scale: float, margin: float | None = None):
        super().__init__()
        self.split, self.scale = split, float(scale)
        self.base = base_controller(env, base, margin)

    def base_part(self, tensordict: TensorDictBase):
        """The base's decision for the state of ``tensordict``, in the agents' part ``[B, F, agent_dim]``."""
        return self.split.agent_part(self.base.action(tensordict))

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = next_tensordict.get(OBSERVATION)
        part = self.base_part(next_tensordict).to(obs.dtype)
        next_tensordict.set(BASE_ACTION, part)
        return next_tensordict.set(OBSERVATION, torch.cat([obs, part], dim=-1))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        residual = tensordict.get(ACTION)
        executed = (tensordict.get(BASE_ACTION) + self.scale * residual).clamp(ACTION_LOW, ACTION_HIGH)
        return tensordict.set(ACTION, executed)

    def transform_observation_spec(self, observation_spec):
        leaf = observation_spec[OBSERVATION]
        extra = self.split.agent_dim
        shape = (*leaf.shape[:-1], leaf.shape[-1] + extra)
        observation_spec[OBSERVATION] = Bounded(-1.0, 1.0, shape, dtype=leaf.dtype, device=leaf.device)
        base_shape = (*leaf.shape[:-1], extra)
        observation_spec[BASE_ACTION] = Bounded(
            ACTION_LOW, ACTION_HIGH, base_shape, dtype=leaf.dtype, device=leaf.device
        )
        return observation_spec
