"""Surrogate gradients at the model's steps, for the differentiable path (SPEC 8c).

Each step keeps its exact forward value and takes the gradient of a sigmoid of temperature
``tau`` in its backward (a straight-through estimator): ``exact + (soft - soft.detach())`` is
``exact`` to the bit (``soft - soft`` is 0 for any finite ``soft``) and has ``soft``'s gradient.
As ``tau -> 0`` the sigmoid tends to the step and its gradient to the step's (zero almost
everywhere); a larger ``tau`` sees the step from farther away, with a larger bias (Suh et al.
ICML 2022). Which steps and in which units: docs/model.md, "The differentiable path".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from uavvlc.config import ChannelConfig, SurrogateConfig
from uavvlc.env.layout import LinkDims


@dataclass
class Temperatures:
    """The temperatures a step uses (an analytic-gradient learner anneals them; None: exact)."""

    field_of_view: float | None
    outage: float | None
    outage_hedge: bool = True  # the outage's surrogate at served users too (else at users in outage only)

    @classmethod
    def of(cls, surrogate: SurrogateConfig) -> Temperatures:
        if surrogate.kind == "none":
            return cls(None, None)
        return cls(surrogate.fov_temperature, surrogate.outage_temperature, surrogate.outage_hedge)


def straight_through(exact: torch.Tensor, soft: torch.Tensor) -> torch.Tensor:
    """``exact``'s values with ``soft``'s gradient."""
    return exact + (soft - soft.detach())


def view_margin(channel: ChannelConfig, cos_angle: torch.Tensor) -> torch.Tensor:
    """``cos psi - cos psi_c``: > 0 inside the receiver's field of view (cosine units)."""
    return cos_angle - math.cos(math.radians(channel.field_of_view_deg))


def soft_in_view(channel: ChannelConfig, cos_angle: torch.Tensor, in_view: torch.Tensor, tau: float | None):
    """The field-of-view cut ``in_view`` (0/1) with the gradient of ``sigmoid(margin / tau)``."""
    if tau is None:
        return in_view
    return straight_through(in_view, torch.sigmoid(view_margin(channel, cos_angle) / tau))


def soft_outage(
    channel: ChannelConfig,
    outage: torch.Tensor,
    cos_angle: torch.Tensor,
    wanted: torch.Tensor,
    dims: LinkDims,
    tau: float | None,
    in_outage: torch.Tensor | None = None,
) -> torch.Tensor:
    """The outage share ``outage`` ``[...]`` with the gradient of the share of
    ``sigmoid(-margin_m / tau)``, ``margin_m`` user m's largest field-of-view margin to the UAVs
    that want it (``wanted``, 0/1 links ``[..., F, M]`` in ``dims``: a positive preference, so
    every serving UAV and those out of whose view it is; a user no UAV wants: a constant).

    A user mostly falls into outage by leaving every serving UAV's cone (a link in view carries
    at least ``p_min``, and its rate is then above ``R_min`` but at the weakest gains or under
    strong NOMA interference), and leaves it by entering a wanting UAV's; neither has a gradient
    through the rates (an unserved user's link carries no power), the margin has. The forward
    (the exact share) counts every cause. ``in_outage`` (0/1 per user ``[..., M]``): the gradient
    only at those users (no hedge at the served ones).
    """
    if tau is None:
        return outage
    margin = torch.where(wanted > 0, view_margin(channel, cos_angle), -1.0).amax(dims.uav)
    soft = torch.sigmoid(-margin / tau)
    soft = (soft if in_outage is None else soft * in_outage).mean(dims.entity)
    return straight_through(outage, soft)
