"""The learning designs of SPEC 8b that change what the agents see or choose, as TorchRL transforms.

- :class:`WaypointMotion` (``design.waypoint``): the agents' motion action is a hover target,
  flown by the heuristic's time-optimal controller (``HeuristicPolicy.fly_to``): ``uav``, an
  offset from the UAV (``waypoint_range`` m per unit, the altitude clipped to the allowed range);
  ``users``, an offset from the UAV's cluster of users (the heuristic's balanced k-means centroid,
  ``waypoint_range`` m per unit) horizontally and an altitude in ``[z_min, z_max]`` (``-1`` to
  ``+1``); ``cone``, as ``users`` but the horizontal offset in units of the cone's ground radius
  at the target altitude (``z tan psi_c``), so that ``|u_xy| < 1`` keeps the cluster's centre in
  the UAV's view at any altitude. The choice becomes short-horizon: where to hover, not how to
  accelerate.
- :class:`RelativeFeatures` (``design.relative_features``): each user's offset from each UAV
  (horizontal, over the disk's diameter) and how far outside the UAV's cone it is (the horizontal
  distance over the cone's radius at the UAV's altitude, minus 1, clipped to ``[-1, 1]``: above 0
  is out of view), appended to the UAV's observation: what a per-user decision needs, where the
  plain observation has absolute positions only.

The critics see the agents' action (the waypoint, not the command it becomes): the decision whose
value they learn. The env stays the physics.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import Transform

from uavvlc.policies import ACTION, HeuristicPolicy

OBSERVATION = ("agents", "observation")
ANCHORS = ("uav", "users", "cone")  # what a waypoint is relative to (docs/training.md, "Designs")


class WaypointMotion(Transform):
    """The motion part of the executed action from a waypoint (see the module docstring)."""

    def __init__(self, env, anchor: str, waypoint_range: float):
        super().__init__()
        if anchor not in ANCHORS:
            raise ValueError(f"design.waypoint={anchor!r}: allowed one of {list(ANCHORS)} (or 'none': no transform)")
        self.cfg, self.anchor, self.range = env.cfg, anchor, float(waypoint_range)
        self.controller = HeuristicPolicy(env)
        self.tan_fov = math.tan(math.radians(env.cfg.channel.field_of_view_deg))

    def target(self, td: TensorDictBase, command: torch.Tensor) -> torch.Tensor:
        """The hover target ``[B, F, 3]`` of the waypoint command ``[B, F, 3]`` in the state of ``td``."""
        cfg = self.cfg
        uav = td.get(("state", "uav_position"))
        if self.anchor == "uav":
            return self.confined(uav + self.range * command)
        centre = self.controller.cluster_targets(uav, td.get(("state", "user_position")))[..., :2]
        altitude = cfg.altitude_min + (cfg.altitude_max - cfg.altitude_min) * (command[..., 2:] + 1.0) / 2.0
        return self.confined(torch.cat([centre + self.horizontal_unit(altitude) * command[..., :2], altitude], -1))

    def horizontal_unit(self, altitude: torch.Tensor) -> torch.Tensor | float:
        """Metres per unit of the horizontal command: ``waypoint_range`` (``users``), or the cone's
        ground radius at the target altitude (``cone``: ``|u_xy| < 1`` keeps the cluster's centre in view)."""
        return altitude * self.tan_fov if self.anchor == "cone" else self.range

    def confined(self, target: torch.Tensor) -> torch.Tensor:
        """``target`` put inside the disk and the altitude range (where the UAV can hover)."""
        cfg = self.cfg
        centre = target.new_tensor([cfg.area_center_x, cfg.area_center_y])
        offset = target[..., :2] - centre
        scale = (cfg.area_radius / offset.norm(dim=-1, keepdim=True).clamp_min(1e-9)).clamp(max=1.0)
        altitude = target[..., 2:].clamp(cfg.altitude_min, cfg.altitude_max)
        return torch.cat([centre + offset * scale, altitude], dim=-1)

    def command(self, td: TensorDictBase, target: torch.Tensor) -> torch.Tensor:
        """The waypoint command ``[B, F, 3]`` in ``[-1, 1]`` whose target is nearest ``target`` (for demonstrations)."""
        cfg = self.cfg
        uav = td.get(("state", "uav_position"))
        if self.anchor == "uav":
            return ((target - uav) / self.range).clamp(-1.0, 1.0)
        centre = self.controller.cluster_targets(uav, td.get(("state", "user_position")))[..., :2]
        horizontal = (target[..., :2] - centre) / self.horizontal_unit(target[..., 2:])
        altitude = 2.0 * (target[..., 2:] - cfg.altitude_min) / (cfg.altitude_max - cfg.altitude_min) - 1.0
        return torch.cat([horizontal, altitude], dim=-1).clamp(-1.0, 1.0)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(ACTION)  # [B, F, 3 + 2M]: the motion part a waypoint
        uav, velocity = tensordict.get(("state", "uav_position")), tensordict.get(("state", "uav_velocity"))
        flown = self.controller.fly_to(self.target(tensordict, action[..., :3]), uav, velocity)
        return tensordict.set(ACTION, torch.cat([flown.to(action.dtype), action[..., 3:]], dim=-1))


class RelativeFeatures(Transform):
    """Per-user features relative to each UAV appended to its observation (see the module docstring)."""

    FEATURES_PER_USER = 3

    def __init__(self, env):
        super().__init__()
        cfg = env.cfg
        self.cfg = cfg
        self.tan_fov = math.tan(math.radians(cfg.channel.field_of_view_deg))
        self.extra = self.FEATURES_PER_USER * cfg.num_users

    def features(self, td: TensorDictBase) -> torch.Tensor:
        """``[B, F, 3M]``: per user ``dx, dy`` over the disk's diameter and the cone excess."""
        uav = td.get(("state", "uav_position"))  # [B, F, 3]
        users = td.get(("state", "user_position"))  # [B, M, 3]
        offset = users[..., :2].unsqueeze(-3) - uav[..., :2].unsqueeze(-2)  # [B, F, M, 2]
        cone = (uav[..., 2:] * self.tan_fov).clamp_min(1e-9)  # [B, F, 1]: the cone's radius on the ground
        excess = (offset.norm(dim=-1) / cone - 1.0).clamp(-1.0, 1.0)  # [B, F, M]
        scaled = (offset / (2.0 * self.cfg.area_radius)).clamp(-1.0, 1.0)
        return torch.cat([scaled, excess.unsqueeze(-1)], dim=-1).flatten(-2)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = next_tensordict.get(OBSERVATION)
        return next_tensordict.set(OBSERVATION, torch.cat([obs, self.features(next_tensordict).to(obs.dtype)], -1))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec):
        leaf = observation_spec[OBSERVATION]
        shape = (*leaf.shape[:-1], leaf.shape[-1] + self.extra)
        observation_spec[OBSERVATION] = Bounded(-1.0, 1.0, shape, dtype=leaf.dtype, device=leaf.device)
        return observation_spec
