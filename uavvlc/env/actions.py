"""The action of one UAV and its maps to physical decisions, both ways (SPEC 2 and 4).

A raw action is ``3 + 2M`` values in ``[-1, 1]``: ``u_acc`` (3, the frame-level part), ``u_assoc``
(M, association preferences) and ``u_pow`` (M, power commands). The env reads it through
:class:`ActionLayout` and the forward maps here; a policy that plans physical decisions (the
heuristic) writes it through the inverse maps, so that the layout and the maps live in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from uavvlc.config import ScenarioConfig

ACTION_LOW, ACTION_HIGH = -1.0, 1.0


@dataclass(frozen=True)
class ActionLayout:
    """Where each part of a UAV's raw action sits in its last dimension."""

    num_users: int

    @property
    def size(self) -> int:
        return 3 + 2 * self.num_users

    def motion(self, action: torch.Tensor, dim: int = -1) -> torch.Tensor:
        """``u_acc`` (3 values along ``dim``, the action's dimension)."""
        return action.narrow(dim, 0, 3)

    def association(self, action: torch.Tensor, dim: int = -1) -> torch.Tensor:
        """``u_assoc`` (M values along ``dim``)."""
        return action.narrow(dim, 3, self.num_users)

    def power(self, action: torch.Tensor, dim: int = -1) -> torch.Tensor:
        """``u_pow`` (M values along ``dim``)."""
        return action.narrow(dim, 3 + self.num_users, self.num_users)

    def compose(self, motion: torch.Tensor, association: torch.Tensor, power: torch.Tensor) -> torch.Tensor:
        """The raw action ``[..., 3 + 2M]`` from its three parts, clipped to ``[-1, 1]``."""
        return torch.cat([motion, association, power], dim=-1).clamp(ACTION_LOW, ACTION_HIGH)


def layout_of(cfg: ScenarioConfig) -> ActionLayout:
    return ActionLayout(cfg.num_users)


# -- power (SPEC 4): the command of a served link and its power before the budgets ---------------
def power_from_command(cfg: ScenarioConfig, command: torch.Tensor) -> torch.Tensor:
    """``clip(p_max_uav (u_pow + 1) / 2, p_min, p_max_uav)`` (W), before the per-UAV and total budgets."""
    # (u + 1) (p_max / 2) is p_max (u + 1) / 2 to the bit: halving is exact
    return (command + 1.0).mul_(0.5 * cfg.max_uav_power).clamp_(cfg.min_link_power, cfg.max_uav_power)


def power_command(cfg: ScenarioConfig, power: torch.Tensor) -> torch.Tensor:
    """The ``u_pow`` whose map gives ``power`` (W), for ``p_min <= power <= p_max_uav`` (clipped to [-1, 1])."""
    return (2.0 * power / cfg.max_uav_power - 1.0).clamp(ACTION_LOW, ACTION_HIGH)


# -- motion (SPEC 2): the frame-level command and the velocity it gives at the frame's end -------
def frame_duration(cfg: ScenarioConfig) -> float:
    return cfg.slots_per_frame * cfg.slot_duration


def largest_frame_change(cfg: ScenarioConfig) -> float:
    """Per axis, the most one frame can change a velocity: ``a_max_axis * N * delta`` (m/s)."""
    return cfg.max_acceleration_axis * frame_duration(cfg)


def frame_end_velocity(cfg: ScenarioConfig, velocity: torch.Tensor, command: torch.Tensor) -> torch.Tensor:
    """The velocity at the end of a frame started at ``velocity`` with ``u_acc = command`` (no boundary).

    ``constant_velocity`` [D3]: ``v_max_axis u``. ``constant_acceleration`` and
    ``constant_velocity_bounded`` [D3b]: ``clip(v + a_max_axis N delta u, ±v_max_axis)`` (the first
    accelerates through the frame, the second changes at once; both end at the same velocity).
    """
    vmax = cfg.max_velocity_axis
    if cfg.motion == "constant_velocity":
        return vmax * command
    return (velocity + largest_frame_change(cfg) * command).clamp(-vmax, vmax)


def velocity_command(cfg: ScenarioConfig, target: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """The ``u_acc`` whose frame ends nearest to ``target`` velocity (inverse of :func:`frame_end_velocity`)."""
    if cfg.motion == "constant_velocity":
        vmax = cfg.max_velocity_axis
        return target.clamp(-vmax, vmax) / vmax
    change = largest_frame_change(cfg)
    if change <= 0:
        return torch.zeros_like(target)
    return ((target - velocity) / change).clamp(ACTION_LOW, ACTION_HIGH)


def acceleration_from_command(cfg: ScenarioConfig, command: torch.Tensor) -> torch.Tensor:
    """``constant_acceleration``: ``a = a_max_axis u_acc``, held for the frame."""
    return cfg.max_acceleration_axis * command


# -- partial control [D15]: which parts of the action the agents choose -----------------------------
CONTROLLERS = ("agents", "heuristic")


@dataclass(frozen=True)
class ControlSplit:
    """Who chooses each part of a UAV's action [D15]: the motion ``u_acc`` (3 values) and the
    allocation ``u_assoc, u_pow`` (2M values), each ``"agents"`` or ``"heuristic"``.

    The agents' action holds their parts only, in the layout's order; :meth:`merge` puts it into
    the executed action, whose other part is the heuristic's decision for the same state.
    """

    num_users: int
    motion: str = "agents"
    allocation: str = "agents"

    def __post_init__(self) -> None:
        for key in ("motion", "allocation"):
            if getattr(self, key) not in CONTROLLERS:
                raise ValueError(f"control.{key}={getattr(self, key)!r}: allowed one of {list(CONTROLLERS)}")
        if self.motion == self.allocation == "heuristic":
            raise ValueError("control.motion=heuristic and control.allocation=heuristic: the agents must choose a part")

    @property
    def full(self) -> bool:
        """The agents choose the whole action (the paper's design)."""
        return self.motion == self.allocation == "agents"

    @property
    def agent_dim(self) -> int:
        """Values per UAV in the agents' action: ``3 + 2M``, ``3`` (motion) or ``2M`` (allocation)."""
        return (3 if self.motion == "agents" else 0) + (2 * self.num_users if self.allocation == "agents" else 0)

    def agent_part(self, executed: torch.Tensor) -> torch.Tensor:
        """The agents' part ``[..., agent_dim]`` of an executed action ``[..., 3 + 2M]``."""
        if self.full:
            return executed
        return executed[..., :3] if self.motion == "agents" else executed[..., 3:]

    def merge(self, heuristic: torch.Tensor, agents: torch.Tensor) -> torch.Tensor:
        """The executed action ``[..., 3 + 2M]``: ``agents`` ``[..., agent_dim]`` in the agents' part,
        the heuristic's action ``[..., 3 + 2M]`` elsewhere (gradients flow through ``agents``)."""
        if self.full:
            return agents
        if self.motion == "agents":
            return torch.cat([agents, heuristic[..., 3:]], dim=-1)
        return torch.cat([heuristic[..., :3], agents], dim=-1)
