"""VLC line-of-sight channel gain (SPEC 3, eqs. 1-3).

The LED looks down and the photodiode up, so the irradiance and incidence angles are equal:
cos(phi) = cos(psi) = z_f / d. The gain is exactly 0 outside the receiver's field of view.
"""

from __future__ import annotations

import math

import torch

from uavvlc.config import ChannelConfig


def lambertian_gain(channel: ChannelConfig, cos_angle, distance_sq):
    """(m_L + 1) A_r / (2 pi d^2) cos^m_L(phi) T_s g cos(psi), with phi = psi (tensors or floats)."""
    order = channel.effective_lambertian_order
    scale = (order + 1.0) * channel.pd_area / (2.0 * math.pi) * channel.filter_gain * channel.concentrator_gain
    return scale * cos_angle ** (order + 1.0) / distance_sq


def channel_gain(channel: ChannelConfig, uav_position: torch.Tensor, user_position: torch.Tensor) -> torch.Tensor:
    """Gains ``[..., F, M]`` from UAVs ``[..., F, 3]`` to users ``[..., M, 3]``; 0 outside the FoV."""
    # per axis rather than one [..., F, M, 3] offset: reducing a size-3 last axis is slow on CPU
    dx, dy, dz = (uav_position[..., axis].unsqueeze(-1) - user_position[..., axis].unsqueeze(-2) for axis in range(3))
    distance_sq = dx * dx + dy * dy + dz * dz
    cos_angle = dz * distance_sq.rsqrt()
    gain = lambertian_gain(channel, cos_angle, distance_sq)
    in_view = cos_angle >= math.cos(math.radians(channel.field_of_view_deg))
    return gain * in_view


def gain_straight_down(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user right below a UAV at ``altitude``: the largest gain at that altitude."""
    return lambertian_gain(channel, 1.0, altitude**2)


def gain_at_cone_edge(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user on the edge of the field of view of a UAV at ``altitude``: the smallest."""
    cos_edge = math.cos(math.radians(channel.field_of_view_deg))
    return lambertian_gain(channel, cos_edge, (altitude / cos_edge) ** 2)
