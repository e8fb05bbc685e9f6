"""Per-UAV observations scaled to [-1, 1] (SPEC 7; the layout table is in docs/model.md)."""

from __future__ import annotations

import math

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.channel import gain_at_cone_edge, gain_straight_down
from uavvlc.env.layout import float_mask, log_
from uavvlc.env.rates import interference_level, largest_interference

OUT_OF_VIEW = -1.0  # the channel-gain feature of a link outside the field of view
GAIN_LOW, GAIN_HIGH = -0.8, 1.0  # in-view gains map into this range


def observation_dim(cfg: ScenarioConfig) -> int:
    F, M = cfg.num_uavs, cfg.num_users
    return 3 * F + 3 * F + F + 2 * M + 2 * M + F * M + 2 * M + 2


class ObservationMap:
    """Builds ``[B, F, obs]`` from the physical state; the scales are fixed by the config.

    The blocks that are the same for every UAV (all but the own index and the own interference)
    are computed batch-last, one feature per row of a ``[obs, B]`` buffer, where every op runs
    over ``B`` contiguous numbers; one transpose makes that buffer a ``[B, obs]`` row, which is
    repeated for every UAV, and the per-UAV blocks are then written over it.
    """

    def __init__(self, cfg: ScenarioConfig):
        self.cfg = cfg
        ch = cfg.channel
        gain_high = gain_straight_down(ch, cfg.altitude_min)
        gain_low = gain_at_cone_edge(ch, cfg.altitude_max)
        log_gain_low = math.log(gain_low)
        # GAIN_LOW + (GAIN_HIGH - GAIN_LOW) (log h - log h_lo) / (log h_hi - log h_lo) = slope log h + offset
        self.gain_slope = (GAIN_HIGH - GAIN_LOW) / (math.log(gain_high) - log_gain_low)
        self.gain_offset = GAIN_LOW - self.gain_slope * log_gain_low
        # a floor for the gains before the log: a gain below it scales below GAIN_LOW (clamped
        # there either way), and torch's log is ~8x slower on 0 and on numbers near 1e-38
        self.gain_floor = 0.5 * gain_low
        self.interference_scale = interference_level(cfg, largest_interference(cfg, gain_high))
        self.user_speed_scale = 1.0 / cfg.user_max_velocity_axis if cfg.user_max_velocity_axis > 0 else 0.0
        F, M = cfg.num_uavs, cfg.num_users
        # where the blocks of docs/model.md start
        self.uav_velocity_start = 3 * F
        self.index_start = 6 * F
        self.user_position_start = 7 * F
        self.user_velocity_start = self.user_position_start + 2 * M
        self.gain_start = self.user_velocity_start + 2 * M
        self.intra_start = self.gain_start + F * M
        self.inter_start = self.intra_start + M
        self._scales: dict = {}

    def _position_scale(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Offset and scale ``[3, 1]`` of the position features, made once per dtype and device."""
        key = (like.dtype, like.device)
        if key not in self._scales:
            cfg = self.cfg
            offset = like.new_tensor([cfg.area_center_x, cfg.area_center_y, 0.0]).view(3, 1)
            scale = like.new_tensor([cfg.area_radius, cfg.area_radius, cfg.altitude_max]).view(3, 1)
            self._scales[key] = (offset, scale)
        return self._scales[key]

    def gain_features(self, gain: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        in_view = float_mask(torch.gt, gain, 0.0)
        scaled = log_(gain.clamp_min(self.gain_floor)).mul_(self.gain_slope).add_(self.gain_offset)
        scaled.clamp_(GAIN_LOW, GAIN_HIGH)
        # in view: the scaled value; out of view: OUT_OF_VIEW (= in_view - 1 there)
        return torch.addcmul(in_view + OUT_OF_VIEW, scaled, in_view, out=out)

    def __call__(
        self,
        uav_position: torch.Tensor,  # [F, 3, B]  (batch-last)
        uav_velocity: torch.Tensor,  # [B, F, 3]
        user_position: torch.Tensor,  # [M, 3, B]  (batch-last)
        user_velocity: torch.Tensor,  # [B, M, 3]
        gain: torch.Tensor,  # [F, M, B]  (batch-last)
        interference_intra: torch.Tensor,  # [B, F, M], previous step's mean
        interference_inter: torch.Tensor,  # [B, F, M]
        phase: torch.Tensor,  # [B, 1] int64: step index within the frame
    ) -> torch.Tensor:
        cfg = self.cfg
        (batch, F), M = uav_velocity.shape[:2], cfg.num_users
        dim = observation_dim(cfg)
        offset, scale = self._position_scale(uav_velocity)
        # the row of features shared by all UAVs: the blocks computed from batch-last inputs go
        # through a [obs, B] buffer (rows [a, b) hold block [a, b)) and one transpose
        shared = uav_velocity.new_empty((dim, batch))
        torch.div(uav_position - offset, scale, out=shared[: self.uav_velocity_start].view(F, 3, batch))
        shared[self.index_start : self.user_position_start] = 0.0  # the one-hot, set per UAV below
        user_positions = shared[self.user_position_start : self.user_velocity_start].view(M, 2, batch)
        torch.div(user_position[:, :2] - offset[:2], cfg.area_radius, out=user_positions)
        self.gain_features(gain, out=shared[self.gain_start : self.intra_start].view(F, M, batch))
        shared[-2] = phase.reshape(batch) / cfg.decisions_per_frame
        shared[-1] = phase.reshape(batch) == 0
        row = shared.t().contiguous()  # [B, obs]; the velocity and per-UAV columns are not set yet
        # the velocities are batch-first already: written into the row directly
        # (the state may come in any strides: views are taken of our buffers only)
        uav_velocities = row[:, self.uav_velocity_start : self.index_start].view(batch, F, 3)
        torch.div(uav_velocity, cfg.max_velocity_axis, out=uav_velocities)
        user_velocities = row[:, self.user_velocity_start : self.gain_start].view(batch, M, 2)
        torch.mul(user_velocity[..., :2], self.user_speed_scale, out=user_velocities)
        out = torch.cat([row] * F, dim=1).view(batch, F, dim)  # cat copies faster than a broadcast
        # own index: the one-hot's ones sit at (f, index_start + f), a stride of dim + 1 apart
        out.view(batch, F * dim)[:, self.index_start :: dim + 1] = 1.0
        level = self.interference_scale
        torch.div(interference_level(cfg, interference_intra), level, out=out[..., self.intra_start : self.inter_start])
        torch.div(interference_level(cfg, interference_inter), level, out=out[..., self.inter_start : -2])
        return out
