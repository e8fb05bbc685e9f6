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

``design.residual_motion="target"`` (over the heuristic, its motion the agents'): the motion
correction moves what the heuristic decides rather than its command: the hover target becomes the
heuristic's (its cluster's centroid at its covering altitude) plus ``residual_target_range`` m per
unit of the correction, flown by the heuristic's own controller; the allocation's correction is
added as above. A zero residual still flies the heuristic exactly.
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

    def __init__(
        self, env, split, base: str, scale: float, margin: float | None = None, target_range: float | None = None
    ):
        super().__init__()
        self.split, self.scale = split, float(scale)
        self.base = base_controller(env, base, margin)
        # residual_motion="target": metres of the hover target per unit of the motion correction
        self.target_range = None if target_range is None else float(target_range)
        self.cfg = env.cfg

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
        if self.target_range is not None:  # the motion part (the agents' first three) flies a moved target
            motion = self.target_motion(tensordict, residual[..., :3]).to(executed.dtype)
            executed = torch.cat([motion, executed[..., 3:]], dim=-1)
        return tensordict.set(ACTION, executed)

    def target_motion(self, tensordict: TensorDictBase, correction: torch.Tensor) -> torch.Tensor:
        """The heuristic's command toward its hover target moved by ``target_range * correction``
        (horizontally inside the disk, the altitude in its range: a target the UAV can hover at)."""
        cfg, heuristic = self.cfg, self.base
        uav, users = tensordict.get(("state", "uav_position")), tensordict.get(("state", "user_position"))
        target = heuristic.cluster_targets(uav, users) + self.target_range * correction
        centre = target.new_tensor([cfg.area_center_x, cfg.area_center_y])
        offset = target[..., :2] - centre
        distance = offset.norm(dim=-1, keepdim=True)
        on_rim = centre + offset * (cfg.area_radius / distance.clamp_min(1e-9))
        horizontal = torch.where(distance > cfg.area_radius, on_rim, target[..., :2])  # exact inside
        altitude = target[..., 2:].clamp(cfg.altitude_min, cfg.altitude_max)
        return heuristic.fly_to(
            torch.cat([horizontal, altitude], dim=-1), uav, tensordict.get(("state", "uav_velocity"))
        )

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
