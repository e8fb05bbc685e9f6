"""One decision step of the scenario (SPEC 1-6), vectorized over the batch: the scenario's physics.

The state and the outputs are batch-first (``[B, F, 3]``, ``[B, F, M]``, ...). Inside, the link
physics runs batch-last (``[S, F, M, B]``, see :mod:`uavvlc.env.layout`), with one transpose of
each input and output; the motion stays batch-first (small tensors, few corrections per slot).
The order of everything within a step is docs/model.md's "One step, slot by slot".
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env.actions import acceleration_from_command, frame_end_velocity, layout_of
from uavvlc.env.allocation import allocate_power, select_links
from uavvlc.env.channel import gain_of, link_geometry
from uavvlc.env.kinematics import redraw_user_velocity, uav_slot, user_slot
from uavvlc.env.layout import BATCH_LAST, batch_first, batch_last, batch_last_shape, float_mask, tracked
from uavvlc.env.observation import ObservationMap
from uavvlc.env.rates import in_outage, interference_penalty, link_state, local_reward, outage_share
from uavvlc.env.surrogate import Temperatures, soft_outage

INTERFERENCE_KEYS = ("interference_intra", "interference_inter")


@dataclass
class StepResult:
    state: dict[str, torch.Tensor]  # the state after the step
    observation: torch.Tensor  # [B, F, obs]
    info: dict[str, torch.Tensor]  # the scenario's diagnostics, SPEC 9
    agent_info: dict[str, torch.Tensor]  # per UAV [B, F, 1]
    reward: torch.Tensor  # [B, F, 1]
    global_reward: torch.Tensor  # [B, 1]
    truncated: torch.Tensor  # [B, 1]


@dataclass
class Tracks:
    uav: torch.Tensor  # [S + 1, F, 3, B]: positions at the start of each slot, and after the last
    user: torch.Tensor  # [S + 1, M, 3, B]
    state: dict[str, torch.Tensor]  # positions and velocities after the last slot (batch-first)
    hits: torch.Tensor  # [B, F]: boundary corrections per UAV over the step's slots


def phase(cfg: ScenarioConfig, slot: torch.Tensor) -> torch.Tensor:
    """Step index within the frame ``[B, 1]``; 0 is a frame start."""
    return (slot // cfg.slots_per_decision) % cfg.decisions_per_frame


def step(
    cfg: ScenarioConfig,
    observation_map: ObservationMap,
    rng,
    state: dict,
    action: torch.Tensor,
    temperatures: Temperatures | None = None,
) -> StepResult:
    """The step from ``state`` (batch-first, ``STATE_KEYS``) under ``action`` ``[B, F, 3 + 2M]`` in [-1, 1].

    When autograd records the action or the state (the differentiable path), the same numbers as
    one graph; ``temperatures`` then gives the steps' surrogate gradients (None: exact).
    """
    layout, S = layout_of(cfg), cfg.slots_per_decision
    temperatures = temperatures or Temperatures(None, None)
    motion = frame_start(cfg, state, layout.motion(action), rng)
    tracks = move(cfg, state, motion)
    cos_angle, distance_sq = link_geometry(tracks.uav, tracks.user, axis=-2)  # [S+1, F, M, B]
    gains = gain_of(cfg.channel, cos_angle, distance_sq, temperatures.field_of_view)
    link_action = batch_last(action)  # [F, 3 + 2M, B]: the action's entries along dim -2
    # the association is discrete: held within the step (no gradient through the choice; Danskin)
    preference = layout.association(link_action, dim=-2).detach()
    selection = select_links(cfg, preference, gains[0].detach(), BATCH_LAST)
    association = selection.association  # [F, M, B], 0/1
    power = allocate_power(cfg, layout.power(link_action, dim=-2), association, BATCH_LAST)
    links = link_state(cfg, gains[:S], association, power, BATCH_LAST, served=selection.served)
    outage = step_outage(cfg, links, cos_angle[:S], preference, temperatures)  # [B]
    link_rate = slot_mean(links.link_rate)
    reward = local_reward(cfg, link_rate, power, outage, BATCH_LAST)  # [F, B]
    if cfg.global_reward == "interference":
        global_reward = slot_mean(interference_penalty(cfg, links, association, BATCH_LAST))  # [B]
    else:
        global_reward = reward.sum(0)
    next_slot = state["slot"] + S
    interference = {key: batch_first(slot_mean(getattr(links, key))) for key in INTERFERENCE_KEYS}
    new_state = tracks.state | {"slot": next_slot}
    observation = observation_map(
        tracks.uav[S],
        new_state["uav_velocity"],
        tracks.user[S],
        new_state["user_velocity"],
        gains[S],
        interference["interference_intra"],
        interference["interference_inter"],
        phase(cfg, next_slot),
    )
    info = step_info(gains[0], association, power, links, link_rate, outage, tracks.hits) | interference
    return StepResult(
        state=new_state,
        observation=observation,
        info=info,
        agent_info=agent_info(link_rate, power, association, tracks.hits),
        reward=batch_first(reward).unsqueeze(-1),
        global_reward=global_reward.unsqueeze(-1),
        truncated=next_slot >= cfg.slots_per_frame * cfg.frames_per_episode,
    )


def step_outage(
    cfg: ScenarioConfig, links, cos_angle: torch.Tensor, preference: torch.Tensor, temperatures: Temperatures
) -> torch.Tensor:
    """The step's outage share ``[B]``; on the differentiable path with its surrogate gradient."""
    user_rate = links.link_rate.sum(BATCH_LAST.uav)  # [S, M, B]
    outage = outage_share(cfg, user_rate, BATCH_LAST)  # [S, B]
    if tracked(cos_angle):  # the users each UAV wants (a positive preference), served or out of its view
        wanted = float_mask(torch.gt, preference, 0.0)
        lost = None if temperatures.outage_hedge else in_outage(cfg, user_rate.detach())
        outage = soft_outage(cfg.channel, outage, cos_angle, wanted, BATCH_LAST, temperatures.outage, lost)
    return slot_mean(outage)


def frame_start(cfg: ScenarioConfig, state: dict, command: torch.Tensor, rng) -> dict[str, torch.Tensor]:
    """Velocities and acceleration for the step: set at a frame's first step, carried otherwise.

    The acceleration (constant acceleration) or the velocity (the constant-velocity baselines)
    comes from the frame-level command; users redraw their velocity.
    """
    uav_velocity, uav_acceleration = state["uav_velocity"], state["uav_acceleration"]
    user_velocity = state["user_velocity"]
    at_start = phase(cfg, state["slot"]) == 0  # [B, 1]
    if bool(at_start.any()):
        # scenarios usually run in step: then every one is at a frame start and no mask is needed
        mask = None if bool(at_start.all()) else at_start.unsqueeze(-1)  # [B, 1, 1]
        if cfg.motion == "constant_acceleration":
            uav_acceleration = _masked(mask, acceleration_from_command(cfg, command), uav_acceleration)
        else:
            uav_velocity = _masked(mask, frame_end_velocity(cfg, uav_velocity, command), uav_velocity)
        user_velocity = _masked(mask, redraw_user_velocity(cfg, user_velocity, rng), user_velocity)
    if cfg.motion != "constant_acceleration":  # the constant-velocity baselines never accelerate
        uav_acceleration = torch.zeros_like(uav_acceleration)
    return {"uav_velocity": uav_velocity, "uav_acceleration": uav_acceleration, "user_velocity": user_velocity}


def move(cfg: ScenarioConfig, state: dict, motion: dict) -> Tracks:
    """Slot by slot: the positions at each slot's start (batch-last, for the gains) and the end state."""
    S = cfg.slots_per_decision
    uav_position, user_position = state["uav_position"], state["user_position"]
    uav_velocity, user_velocity = motion["uav_velocity"], motion["user_velocity"]
    acceleration = motion["uav_acceleration"]
    keep = tracked(uav_position, uav_velocity, acceleration)  # the UAVs' motion in a graph
    uav_track, user_track = SlotTrack(uav_position, S, keep), SlotTrack(user_position, S, keep)
    hits = torch.zeros(uav_position.shape[:2], dtype=uav_position.dtype, device=uav_position.device)
    for _ in range(S):  # confinement depends on where the previous slot ended: no closed form
        uav_position, uav_velocity, hit = uav_slot(cfg, uav_position, uav_velocity, acceleration)
        user_position, user_velocity = user_slot(cfg, user_position, user_velocity)
        hits += hit
        uav_track.append(uav_position)
        user_track.append(user_position)
    end = {
        "uav_position": uav_position,
        "uav_velocity": uav_velocity,
        "uav_acceleration": acceleration,
        "user_position": user_position,
        "user_velocity": user_velocity,
    }
    return Tracks(uav_track.stacked(), user_track.stacked(), end, hits)


class SlotTrack:
    """Batch-first positions ``[B, E, 3]``, slot after slot, as one batch-last ``[S + 1, E, 3, B]``.

    The fast path writes each into a preallocated track; on the differentiable path (``keep``),
    where such writes would put the graph's history into a buffer in place, they are kept and
    stacked: the same numbers.
    """

    def __init__(self, first: torch.Tensor, slots: int, keep: bool):
        self.keep, self.count = keep, 1
        if keep:
            self.positions = [batch_last(first)]
        else:
            self.track = first.new_empty((slots + 1, *batch_last_shape(first)))
            batch_last(first, out=self.track[0])

    def append(self, position: torch.Tensor) -> None:
        if self.keep:
            self.positions.append(batch_last(position))
        else:
            batch_last(position, out=self.track[self.count])
        self.count += 1

    def stacked(self) -> torch.Tensor:
        return torch.stack(self.positions) if self.keep else self.track


def step_info(gain, association, power, links, link_rate, outage, hits) -> dict[str, torch.Tensor]:
    """The scenario's diagnostics of SPEC 9, batch-first (from batch-last link tensors)."""
    user_rate = link_rate.sum(BATCH_LAST.uav)  # [M, B]
    served_by = association.sum(BATCH_LAST.uav)  # [M, B]
    return {
        "channel_gain": batch_first(gain),
        "association": batch_first(association.bool()),  # a 1-byte transpose
        "power": batch_first(power),
        "sinr": batch_first(slot_mean(links.sinr)),
        "link_rate": batch_first(link_rate),
        "user_rate": batch_first(user_rate),
        "total_rate": user_rate.sum(0).unsqueeze(-1),
        "total_power": power.sum((0, 1)).unsqueeze(-1),
        "outage_fraction": outage.unsqueeze(-1),
        "comp_users": float_mask(torch.ge, served_by, 2.0).sum(0).unsqueeze(-1),
        "served_users": float_mask(torch.ge, served_by, 1.0).sum(0).unsqueeze(-1),
        "boundary_hits": hits.sum(-1, keepdim=True),
    }


def agent_info(link_rate, power, association, hits) -> dict[str, torch.Tensor]:
    """Per-UAV diagnostics ``[B, F, 1]``: its rate (b/s), power (W), served users, boundary hits."""
    per_uav = {
        "rate": link_rate.sum(BATCH_LAST.user),
        "power": power.sum(BATCH_LAST.user),
        "served_users": association.sum(BATCH_LAST.user),
    }
    out = {key: batch_first(value).unsqueeze(-1) for key, value in per_uav.items()}
    return out | {"boundary_hits": hits.unsqueeze(-1)}


def _masked(mask: torch.Tensor | None, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
    """``new`` where ``mask`` (all of it when None), ``old`` elsewhere."""
    return new if mask is None else torch.where(mask, new, old)


def slot_mean(per_slot: torch.Tensor) -> torch.Tensor:
    """Mean over the step's slots (dim 0); a view when the step covers one slot."""
    return per_slot[0] if per_slot.shape[0] == 1 else per_slot.mean(0)
