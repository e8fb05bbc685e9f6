"""The relative-features design of SPEC 8b (``design.relative_features``), as a TorchRL transform.

:class:`RelativeFeatures`: each user's offset from each UAV (horizontal, over the disk's
diameter) and how far outside the UAV's cone it is (the horizontal distance over the cone's
radius at the UAV's altitude, minus 1, clipped to ``[-1, 1]``: above 0 is out of view), appended
to the UAV's observation: what a per-user decision needs, where the plain observation has
absolute positions only. The env stays the physics.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import Transform

from uavvlc.learn.designs.waypoint import OBSERVATION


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
