"""The waypoint design of SPEC 8b (``design.waypoint``), as a TorchRL transform.

:class:`WaypointMotion`: the agents' motion action is a hover target, flown by the heuristic's
time-optimal controller (``HeuristicPolicy.fly_to``): ``uav``, an offset from the UAV
(``waypoint_range`` m per unit, the altitude clipped to the allowed range); ``users``, an offset
from the UAV's cluster of users (the heuristic's balanced k-means centroid, ``waypoint_range`` m
per unit) horizontally and an altitude in ``[z_min, z_max]`` (``-1`` to ``+1``); ``cone``, as
``users`` but the horizontal offset in units of the cone's ground radius at the target altitude
(``z tan psi_c``), so that ``|u_xy| < 1`` keeps the cluster's centre in the UAV's view at any
altitude. The choice becomes short-horizon: where to hover, not how to accelerate.

The critics see the agents' action (the waypoint, not the command it becomes): the decision whose
value they learn. The env stays the physics.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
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
