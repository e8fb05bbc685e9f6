"""VLC line-of-sight channel gain (SPEC 3, eqs. 1-3).

The LED looks down and the photodiode up, so the irradiance and incidence angles are equal:
cos(phi) = cos(psi) = z_f / d. The gain is exactly 0 outside the receiver's field of view.
"""

from __future__ import annotations

import math

import torch

from uavvlc.config import ChannelConfig
from uavvlc.env.layout import float_mask


def lambertian_gain(channel: ChannelConfig, cos_angle, distance_sq):
    """(m_L + 1) A_r / (2 pi d^2) cos^m_L(phi) T_s g cos(psi), with phi = psi (tensors or floats)."""
    order = channel.effective_lambertian_order
    scale = (order + 1.0) * channel.pd_area / (2.0 * math.pi) * channel.filter_gain * channel.concentrator_gain
    return scale * cos_angle ** (order + 1.0) / distance_sq


def channel_gain(
    channel: ChannelConfig, uav_position: torch.Tensor, user_position: torch.Tensor, axis: int = -1
) -> torch.Tensor:
    """Gains ``[..., F, M]`` from UAVs ``[..., F, 3]`` to users ``[..., M, 3]``; 0 outside the FoV.

    ``axis`` is the (negative) dim of the x/y/z axis. The env passes ``axis=-2``: positions
    ``[..., F, 3, B]`` and ``[..., M, 3, B]`` with the batch last, giving gains ``[..., F, M, B]``.
    """
    if axis >= 0:
        raise ValueError(f"axis={axis}: pass a negative dim (counted from the end)")
    # per axis rather than one [..., F, M, 3] offset: reducing a size-3 axis is slow on CPU
    dx, dy, dz = (
        uav_position.select(axis, i).unsqueeze(axis) - user_position.select(axis, i).unsqueeze(axis - 1)
        for i in range(3)
    )
    distance_sq = dx.mul_(dx).add_(dy.mul_(dy)).add_(dz * dz)  # (dx^2 + dy^2) + dz^2, in place
    cos_angle = distance_sq.rsqrt().mul_(dz)
    gain = lambertian_gain(channel, cos_angle, distance_sq)
    return gain.mul_(float_mask(torch.ge, cos_angle, math.cos(math.radians(channel.field_of_view_deg))))


def gain_straight_down(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user right below a UAV at ``altitude``: the largest gain at that altitude."""
    return lambertian_gain(channel, 1.0, altitude**2)


def gain_at_cone_edge(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user on the edge of the field of view of a UAV at ``altitude``: the smallest."""
    cos_edge = math.cos(math.radians(channel.field_of_view_deg))
    return lambertian_gain(channel, cos_edge, (altitude / cos_edge) ** 2)
