"""Per-UAV observations scaled to [-1, 1] (SPEC 7; the layout table is in docs/model.md)."""

from __future__ import annotations

import math

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.channel import gain_at_cone_edge, gain_straight_down
from uavvlc.env.rates import interference_level, largest_interference

OUT_OF_VIEW = -1.0  # the channel-gain feature of a link outside the field of view
GAIN_LOW, GAIN_HIGH = -0.8, 1.0  # in-view gains map into this range


def observation_dim(cfg: ScenarioConfig) -> int:
    F, M = cfg.num_uavs, cfg.num_users
    return 3 * F + 3 * F + F + 2 * M + 2 * M + F * M + 2 * M + 2


class ObservationMap:
    """Builds ``[B, F, obs]`` from the physical state; the scales are fixed by the config."""

    def __init__(self, cfg: ScenarioConfig):
        self.cfg = cfg
        ch = cfg.channel
        gain_high = gain_straight_down(ch, cfg.altitude_min)
        gain_low = gain_at_cone_edge(ch, cfg.altitude_max)
        self.log_gain_low = math.log(gain_low)
        self.log_gain_span = math.log(gain_high) - self.log_gain_low
        self.interference_scale = interference_level(cfg, largest_interference(cfg, gain_high))
        self.user_speed_scale = 1.0 / cfg.user_max_velocity_axis if cfg.user_max_velocity_axis > 0 else 0.0

    def position_features(self, position: torch.Tensor) -> torch.Tensor:
        cfg = self.cfg
        x = (position[..., 0] - cfg.area_center_x) / cfg.area_radius
        y = (position[..., 1] - cfg.area_center_y) / cfg.area_radius
        z = position[..., 2] / cfg.altitude_max
        return torch.stack([x, y, z], dim=-1)

    def gain_features(self, gain: torch.Tensor) -> torch.Tensor:
        in_view = gain > 0
        log_gain = torch.log(gain.clamp_min(torch.finfo(gain.dtype).tiny))
        scaled = GAIN_LOW + (GAIN_HIGH - GAIN_LOW) * (log_gain - self.log_gain_low) / self.log_gain_span
        return torch.where(in_view, scaled.clamp(GAIN_LOW, GAIN_HIGH), OUT_OF_VIEW)

    def __call__(
        self,
        uav_position: torch.Tensor,  # [B, F, 3]
        uav_velocity: torch.Tensor,  # [B, F, 3]
        user_position: torch.Tensor,  # [B, M, 3]
        user_velocity: torch.Tensor,  # [B, M, 3]
        gain: torch.Tensor,  # [B, F, M]
        interference_intra: torch.Tensor,  # [B, F, M], previous step's mean
        interference_inter: torch.Tensor,  # [B, F, M]
        phase: torch.Tensor,  # [B, 1] int64: step index within the frame
    ) -> torch.Tensor:
        cfg = self.cfg
        (batch, F), M = uav_position.shape[:2], cfg.num_users
        out = uav_position.new_empty((batch, F, observation_dim(cfg)))
        # blocks in the order of docs/model.md; the shared ones broadcast over the UAV axis
        blocks = [
            (3 * F, self.position_features(uav_position).flatten(1).unsqueeze(1)),
            (3 * F, (uav_velocity / cfg.max_velocity_axis).flatten(1).unsqueeze(1)),
            (F, torch.eye(F, dtype=out.dtype, device=out.device)),
            (2 * M, self.position_features(user_position)[..., :2].flatten(1).unsqueeze(1)),
            (2 * M, (user_velocity[..., :2] * self.user_speed_scale).flatten(1).unsqueeze(1)),
            (F * M, self.gain_features(gain).flatten(1).unsqueeze(1)),
            (M, interference_level(cfg, interference_intra) / self.interference_scale),
            (M, interference_level(cfg, interference_inter) / self.interference_scale),
            (1, (phase / cfg.decisions_per_frame).unsqueeze(1)),
            (1, (phase == 0).unsqueeze(1)),
        ]
        start = 0
        for width, block in blocks:
            out[..., start : start + width] = block
            start += width
        return out
