"""Per-UAV observations scaled to [-1, 1] (SPEC 7; the layout table is in docs/model.md)."""

from __future__ import annotations

import math

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.channel import gain_at_cone_edge, gain_straight_down
from uavvlc.env.layout import float_mask, log_, tracked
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

    # the blocks of docs/model.md's table, each into ``out`` (a view of the fast path's buffer) or new
    def uav_position_features(self, uav_position: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        offset, scale = self._position_scale(uav_position)
        return torch.div(uav_position - offset, scale, out=out)  # [F, 3, B]

    def user_position_features(self, user_position: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        offset, _ = self._position_scale(user_position)
        return torch.div(user_position[:, :2] - offset[:2], self.cfg.area_radius, out=out)  # [M, 2, B]

    def uav_velocity_features(self, uav_velocity: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        return torch.div(uav_velocity, self.cfg.max_velocity_axis, out=out)  # [B, F, 3]

    def user_velocity_features(self, user_velocity: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        return torch.mul(user_velocity[..., :2], self.user_speed_scale, out=out)  # [B, M, 2]

    def interference_features(self, interference: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        return torch.div(interference_level(self.cfg, interference), self.interference_scale, out=out)  # [B, F, M]

    def phase_features(self, phase: torch.Tensor) -> torch.Tensor:
        """``[2, B]``: the step's index within the frame over K, and whether it starts the frame."""
        phase = phase.reshape(-1)
        return torch.stack([phase / self.cfg.decisions_per_frame, (phase == 0).to(torch.get_default_dtype())])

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
        inputs = (
            uav_position,
            uav_velocity,
            user_position,
            user_velocity,
            gain,
            interference_intra,
            interference_inter,
        )
        if tracked(*inputs):
            return self.assembled(*inputs, phase)
        cfg = self.cfg
        (batch, F), M = uav_velocity.shape[:2], cfg.num_users
        dim = observation_dim(cfg)
        # the row of features shared by all UAVs: the blocks computed from batch-last inputs go
        # through a [obs, B] buffer (rows [a, b) hold block [a, b)) and one transpose
        shared = uav_velocity.new_empty((dim, batch))
        self.uav_position_features(uav_position, out=shared[: self.uav_velocity_start].view(F, 3, batch))
        shared[self.index_start : self.user_position_start] = 0.0  # the one-hot, set per UAV below
        user_positions = shared[self.user_position_start : self.user_velocity_start].view(M, 2, batch)
        self.user_position_features(user_position, out=user_positions)
        self.gain_features(gain, out=shared[self.gain_start : self.intra_start].view(F, M, batch))
        shared[-2:] = self.phase_features(phase)
        row = shared.t().contiguous()  # [B, obs]; the velocity and per-UAV columns are not set yet
        # the velocities are batch-first already: written into the row directly
        # (the state may come in any strides: views are taken of our buffers only)
        self.uav_velocity_features(
            uav_velocity, out=row[:, self.uav_velocity_start : self.index_start].view(batch, F, 3)
        )
        self.user_velocity_features(
            user_velocity, out=row[:, self.user_velocity_start : self.gain_start].view(batch, M, 2)
        )
        out = torch.cat([row] * F, dim=1).view(batch, F, dim)  # cat copies faster than a broadcast
        # own index: the one-hot's ones sit at (f, index_start + f), a stride of dim + 1 apart
        out.view(batch, F * dim)[:, self.index_start :: dim + 1] = 1.0
        self.interference_features(interference_intra, out=out[..., self.intra_start : self.inter_start])
        self.interference_features(interference_inter, out=out[..., self.inter_start : -2])
        return out

    def assembled(
        self, uav_position, uav_velocity, user_position, user_velocity, gain, intra, inter, phase
    ) -> torch.Tensor:
        """The same observation as :meth:`__call__`, its blocks concatenated (autograd records the
        differentiable path's; the fast path writes into one buffer with ``out=``, which it cannot)."""
        (batch, F), M = uav_velocity.shape[:2], self.cfg.num_users
        blocks_of_all = [
            self.uav_position_features(uav_position).reshape(3 * F, batch).t(),
            self.uav_velocity_features(uav_velocity).reshape(batch, 3 * F),
            None,  # the own index, per UAV
            self.user_position_features(user_position).reshape(2 * M, batch).t(),
            self.user_velocity_features(user_velocity).reshape(batch, 2 * M),
            self.gain_features(gain).reshape(F * M, batch).t(),
        ]
        per_uav = [
            torch.eye(F, dtype=uav_velocity.dtype, device=uav_velocity.device).expand(batch, F, F),
            self.interference_features(intra),
            self.interference_features(inter),
        ]
        shared = [block.unsqueeze(1).expand(batch, F, block.shape[-1]) for block in blocks_of_all if block is not None]
        phase_block = self.phase_features(phase).to(uav_velocity.dtype).t().unsqueeze(1).expand(batch, F, 2)
        return torch.cat([*shared[:2], per_uav[0], *shared[2:], *per_uav[1:], phase_block], dim=-1)
