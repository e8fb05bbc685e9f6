"""VLC line-of-sight channel gain (SPEC 3, eqs. 1-3).

The LED looks down and the photodiode up, so the irradiance and incidence angles are equal:
cos(phi) = cos(psi) = z_f / d. The gain is exactly 0 outside the receiver's field of view.
"""

from __future__ import annotations

import math

import torch

from uavvlc.config import ChannelConfig
from uavvlc.env.layout import add_, float_mask, mul_, tracked
from uavvlc.env.surrogate import soft_in_view


def lambertian_gain(channel: ChannelConfig, cos_angle, distance_sq):
    """(m_L + 1) A_r / (2 pi d^2) cos^m_L(phi) T_s g cos(psi), with phi = psi (tensors or floats)."""
    order = channel.effective_lambertian_order
    scale = (order + 1.0) * channel.pd_area / (2.0 * math.pi) * channel.filter_gain * channel.concentrator_gain
    return scale * cos_angle ** (order + 1.0) / distance_sq


def channel_gain(
    channel: ChannelConfig,
    uav_position: torch.Tensor,
    user_position: torch.Tensor,
    axis: int = -1,
    fov_temperature: float | None = None,
) -> torch.Tensor:
    """Gains ``[..., F, M]`` from UAVs ``[..., F, 3]`` to users ``[..., M, 3]``; 0 outside the FoV.

    ``axis`` is the (negative) dim of the x/y/z axis. The env passes ``axis=-2``: positions
    ``[..., F, 3, B]`` and ``[..., M, 3, B]`` with the batch last, giving gains ``[..., F, M, B]``.
    ``fov_temperature``: the cut's surrogate gradient on the differentiable path
    (:mod:`uavvlc.env.surrogate`); the values are the same.
    """
    cos_angle, distance_sq = link_geometry(uav_position, user_position, axis)
    return gain_of(channel, cos_angle, distance_sq, fov_temperature)


def link_geometry(
    uav_position: torch.Tensor, user_position: torch.Tensor, axis: int = -1
) -> tuple[torch.Tensor, torch.Tensor]:
    """``cos(phi)`` and ``d^2`` of every link (see :func:`channel_gain` for the shapes)."""
    if axis >= 0:
        raise ValueError(f"axis={axis}: pass a negative dim (counted from the end)")
    # per axis rather than one [..., F, M, 3] offset: reducing a size-3 axis is slow on CPU
    dx, dy, dz = (
        uav_position.select(axis, i).unsqueeze(axis) - user_position.select(axis, i).unsqueeze(axis - 1)
        for i in range(3)
    )
    distance_sq = add_(add_(mul_(dx, dx), mul_(dy, dy)), dz * dz)  # (dx^2 + dy^2) + dz^2, in place
    return mul_(distance_sq.rsqrt(), dz), distance_sq


def gain_of(
    channel: ChannelConfig, cos_angle: torch.Tensor, distance_sq: torch.Tensor, fov_temperature: float | None = None
) -> torch.Tensor:
    """The gain of links of the given geometry, cut to 0 outside the field of view."""
    in_view = float_mask(torch.ge, cos_angle, math.cos(math.radians(channel.field_of_view_deg)))
    if tracked(cos_angle):
        in_view = soft_in_view(channel, cos_angle, in_view, fov_temperature)
    return mul_(lambertian_gain(channel, cos_angle, distance_sq), in_view)


def gain_straight_down(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user right below a UAV at ``altitude``: the largest gain at that altitude."""
    return lambertian_gain(channel, 1.0, altitude**2)


def gain_at_cone_edge(channel: ChannelConfig, altitude: float) -> float:
    """Gain to a user on the edge of the field of view of a UAV at ``altitude``: the smallest."""
    cos_edge = math.cos(math.radians(channel.field_of_view_deg))
    return lambertian_gain(channel, cos_edge, (altitude / cos_edge) ** 2)
