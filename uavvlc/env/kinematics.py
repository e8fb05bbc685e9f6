"""Motion of UAVs and ground users, one slot at a time (SPEC 2, docs/model.md "Slots").

All functions are batched over any leading dimensions; the last dimension is the 3-D axis.
Confinement (a UAV put back on the boundary and losing its outward velocity, a user reflected)
depends on where the previous slot ended, so there is no closed form over a step's slots: the
env loops over the S slots that one step covers and calls these per slot.

In a slot only the few entities that reach the boundary need a correction. The slot functions
find them with a cheap test that never misses one (:func:`_near_rim`, the altitude bounds),
gather those rows, apply the exact confinement (:func:`confine_uav`, :func:`reflect_users`,
which decide who is really outside) and write them back, rather than running the correction's
masks, ``where`` and ``cat`` over the whole batch.
"""

from __future__ import annotations

import math

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env import streams

# relative margin of the rim pre-test: far above the rounding of a squared distance (~1e-7
# relative in float32), so every point with ||xy - centre|| > radius is flagged
_RIM_MARGIN = 1e-4


def uav_slot(
    cfg: ScenarioConfig, position: torch.Tensor, velocity: torch.Tensor, acceleration: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Advance UAVs ``[..., F, 3]`` by one slot; return (position, velocity, hit ``[..., F]``)."""
    dt = cfg.slot_duration
    vmax = cfg.max_velocity_axis
    new_velocity = (velocity + acceleration * dt).clamp(-vmax, vmax)
    new_position = position + (velocity + new_velocity) * (0.5 * dt)
    z = new_position[..., 2]
    maybe = _near_rim(cfg, new_position) | (z > cfg.altitude_max) | (z < cfg.altitude_min)
    hit = torch.zeros_like(maybe)
    rows = maybe.nonzero(as_tuple=True)
    if rows[0].numel():  # new_position and new_velocity are ours: correct them in place
        new_position[rows], new_velocity[rows], hit[rows] = confine_uav(cfg, new_position[rows], new_velocity[rows])
    return new_position, new_velocity, hit


def confine_uav(
    cfg: ScenarioConfig, position: torch.Tensor, velocity: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Put UAVs outside the cylinder back on its boundary and drop their outward velocity."""
    position_xy, radial, distance, outside = _outside_disk(cfg, position)
    z, vz = position[..., 2], velocity[..., 2]
    above, below = z > cfg.altitude_max, z < cfg.altitude_min
    hit = outside | above | below
    if not bool(hit.any()):  # the common case: nobody touches a boundary this slot
        return position, velocity, hit
    # radial projection onto the circle, and removal of the outward radial speed
    on_circle = _center(cfg, position) + radial * cfg.area_radius
    position_xy = torch.where(outside.unsqueeze(-1), on_circle, position_xy)
    velocity_xy = velocity[..., :2]
    radial_speed = (velocity_xy * radial).sum(-1, keepdim=True)
    drop = outside.unsqueeze(-1) & (radial_speed > 0)
    velocity_xy = torch.where(drop, velocity_xy - radial_speed * radial, velocity_xy)

    z = z.clamp(cfg.altitude_min, cfg.altitude_max)
    vz = torch.where((above & (vz > 0)) | (below & (vz < 0)), torch.zeros_like(vz), vz)

    position = torch.cat([position_xy, z.unsqueeze(-1)], dim=-1)
    velocity = torch.cat([velocity_xy, vz.unsqueeze(-1)], dim=-1)
    return position, velocity, hit


def user_slot(cfg: ScenarioConfig, position: torch.Tensor, velocity: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Advance users ``[..., M, 3]`` by one slot, reflecting those that would leave the disk."""
    position = position + velocity * cfg.slot_duration
    rows = _near_rim(cfg, position).nonzero(as_tuple=True)
    if rows[0].numel():
        velocity = velocity.clone()  # the caller's tensor: not ours to write
        position[rows], velocity[rows] = reflect_users(cfg, position[rows], velocity[rows])
    return position, velocity


def reflect_users(
    cfg: ScenarioConfig, position: torch.Tensor, velocity: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Put users outside the disk on its circle and flip their outward radial velocity."""
    position_xy, radial, _, outside = _outside_disk(cfg, position)
    if not bool(outside.any()):
        return position, velocity
    on_circle = _center(cfg, position) + radial * cfg.area_radius
    position_xy = torch.where(outside.unsqueeze(-1), on_circle, position_xy)
    velocity_xy = velocity[..., :2]
    radial_speed = (velocity_xy * radial).sum(-1, keepdim=True)
    flip = outside.unsqueeze(-1) & (radial_speed > 0)
    velocity_xy = torch.where(flip, velocity_xy - 2.0 * radial_speed * radial, velocity_xy)
    position = torch.cat([position_xy, position[..., 2:]], dim=-1)
    velocity = torch.cat([velocity_xy, velocity[..., 2:]], dim=-1)
    return position, velocity


def redraw_user_velocity(cfg: ScenarioConfig, velocity: torch.Tensor, generator) -> torch.Tensor:
    """The frame-start velocity draw of the user-mobility model [D4]; horizontal, per-axis clipped."""
    vmax = cfg.user_max_velocity_axis
    if cfg.user_mobility == "static":
        return torch.zeros_like(velocity)
    shape = (*velocity.shape[:-1], 2)
    if cfg.user_mobility == "random_walk":
        draw = streams.rand(generator, shape, dtype=velocity.dtype, device=velocity.device)
        horizontal = (2.0 * draw - 1.0) * vmax
    else:  # gauss_markov
        memory = cfg.gauss_markov_memory
        noise = streams.randn(generator, shape, dtype=velocity.dtype, device=velocity.device)
        horizontal = memory * velocity[..., :2] + math.sqrt(1.0 - memory**2) * cfg.gauss_markov_sigma * noise
        horizontal = horizontal.clamp(-vmax, vmax)
    return torch.cat([horizontal, torch.zeros_like(velocity[..., 2:])], dim=-1)


def uniform_in_disk(cfg: ScenarioConfig, shape: tuple[int, ...], generator, dtype, device) -> torch.Tensor:
    """Points ``[*shape, 2]`` uniform over the disk's area."""
    u = streams.rand(generator, (*shape, 2), dtype=dtype, device=device)
    radius = cfg.area_radius * u[..., 0].sqrt()
    angle = 2.0 * math.pi * u[..., 1]
    x = cfg.area_center_x + radius * torch.cos(angle)
    y = cfg.area_center_y + radius * torch.sin(angle)
    return torch.stack([x, y], dim=-1)


def _center(cfg: ScenarioConfig, like: torch.Tensor) -> torch.Tensor:
    return like.new_tensor([cfg.area_center_x, cfg.area_center_y])


def _outside_disk(cfg: ScenarioConfig, position: torch.Tensor):
    """Horizontal part, outward unit vector, distance to the centre, and outside-mask."""
    position_xy = position[..., :2]
    offset = position_xy - _center(cfg, position)
    distance = offset.norm(dim=-1, keepdim=True)
    radial = offset / distance.clamp_min(torch.finfo(position.dtype).tiny)
    outside = distance.squeeze(-1) > cfg.area_radius
    return position_xy, radial, distance, outside


def _near_rim(cfg: ScenarioConfig, position: torch.Tensor) -> torch.Tensor:
    """A superset of the points outside the disk (bool ``[...]``), from the squared distance.

    ``_outside_disk`` decides with ``norm``, whose rounding differs from ``sqrt(dx^2 + dy^2)``;
    the margin makes this test flag every point that ``norm`` puts outside.
    """
    dx = position[..., 0] - cfg.area_center_x
    dy = position[..., 1] - cfg.area_center_y
    return dx * dx + dy * dy > (cfg.area_radius * (1.0 - _RIM_MARGIN)) ** 2
