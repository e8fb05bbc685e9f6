"""The physical state of a batch of scenarios: a fresh random start, and the checks of a given one."""

from __future__ import annotations

import math

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env import streams
from uavvlc.env.kinematics import uniform_in_disk

STATE_KEYS = ("uav_position", "uav_velocity", "uav_acceleration", "user_position", "user_velocity", "slot")
# a given position may sit this far (relative) outside its range: the env's own corrections round
RANGE_TOLERANCE = 1e-6


def random_state(cfg: ScenarioConfig, batch: int, rng, dtype, device) -> dict[str, torch.Tensor]:
    """A fresh start for every scenario: users and UAVs uniform over the disk, at rest (SPEC 2).

    ``rng``: a ``torch.Generator``, or a :class:`~uavvlc.env.streams.BlockGenerator` (block by block).
    """
    F, M = cfg.num_uavs, cfg.num_users
    uav_xy = uniform_in_disk(cfg, (batch, F), rng, dtype, device)
    altitude = streams.rand(rng, (batch, F, 1), dtype=dtype, device=device)
    altitude = cfg.altitude_min + (cfg.altitude_max - cfg.altitude_min) * altitude
    user_xy = uniform_in_disk(cfg, (batch, M), rng, dtype, device)
    zeros_uav = torch.zeros((batch, F, 3), dtype=dtype, device=device)
    return {
        "uav_position": torch.cat([uav_xy, altitude], dim=-1),
        "uav_velocity": zeros_uav,
        "uav_acceleration": zeros_uav.clone(),
        "user_position": torch.cat([user_xy, torch.zeros((batch, M, 1), dtype=dtype, device=device)], dim=-1),
        "user_velocity": torch.zeros((batch, M, 3), dtype=dtype, device=device),
        "slot": torch.zeros((batch, 1), dtype=torch.int64, device=device),
    }


def state_problems(cfg: ScenarioConfig, state: dict[str, torch.Tensor]) -> list[str]:
    """What is wrong with a given state, one line per ``("state", key)`` entry (empty: it is valid).

    Every value finite; UAVs inside the disk and the altitude range, users inside the disk on the
    ground; speeds and accelerations within what the motion model can reach; the slot counter
    within the episode.
    """
    problems = []
    for key, value in state.items():
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            problems.append(f"('state', '{key}') holds NaN or infinity")
    if problems:
        return problems
    tol = 1.0 + RANGE_TOLERANCE
    checks = {
        "uav_position": _in_disk(cfg, state.get("uav_position"), tol) and _altitudes_ok(cfg, state.get("uav_position")),
        "user_position": _in_disk(cfg, state.get("user_position"), tol) and _on_ground(state.get("user_position")),
        "uav_velocity": _norm_at_most(state.get("uav_velocity"), cfg.max_velocity_axis * math.sqrt(3) * tol),
        "uav_acceleration": _per_axis_at_most(state.get("uav_acceleration"), cfg.max_acceleration_axis * tol),
        "user_velocity": _norm_at_most(state.get("user_velocity"), cfg.user_max_velocity_axis * math.sqrt(2) * tol),
        "slot": state.get("slot") is None
        or bool(((state["slot"] >= 0) & (state["slot"] < cfg.slots_per_frame * cfg.frames_per_episode)).all()),
    }
    allowed = {
        "uav_position": f"inside the disk (radius {cfg.area_radius} m) at {cfg.altitude_min}..{cfg.altitude_max} m",
        "user_position": f"inside the disk (radius {cfg.area_radius} m) with z = 0",
        "uav_velocity": f"speed at most {cfg.max_velocity_axis * math.sqrt(3):.4g} m/s (v_max per axis)",
        "uav_acceleration": f"at most {cfg.max_acceleration_axis} m/s^2 per axis",
        "user_velocity": f"speed at most {cfg.user_max_velocity_axis * math.sqrt(2):.4g} m/s (the limit per axis)",
        "slot": f"0 <= slot < {cfg.slots_per_frame * cfg.frames_per_episode} (the episode's slots)",
    }
    return [f"('state', '{key}') out of range: allowed {allowed[key]}" for key, ok in checks.items() if not ok]


def _in_disk(cfg: ScenarioConfig, position, tol: float) -> bool:
    if position is None:
        return True
    offset = position[..., :2] - position.new_tensor([cfg.area_center_x, cfg.area_center_y])
    return bool((offset.norm(dim=-1) <= cfg.area_radius * tol).all())


def _altitudes_ok(cfg: ScenarioConfig, position) -> bool:
    if position is None:
        return True
    z = position[..., 2]
    return bool(
        ((z >= cfg.altitude_min / (1.0 + RANGE_TOLERANCE)) & (z <= cfg.altitude_max * (1.0 + RANGE_TOLERANCE))).all()
    )


def _on_ground(position) -> bool:
    return position is None or bool((position[..., 2] == 0).all())


def _norm_at_most(vector, limit: float) -> bool:
    return vector is None or bool((vector.norm(dim=-1) <= limit).all())


def _per_axis_at_most(vector, limit: float) -> bool:
    return vector is None or bool((vector.abs() <= limit).all())
