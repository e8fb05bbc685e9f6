"""A picture of one scenario (``UavVlcEnv.render``) from above, and beside it from the side: for
evaluation videos (``logger.video``) and the README.

The disk of the area, each UAV (a triangle, its altitude written beside it) with the ground
footprint of its field of view (a circle of radius ``z tan(psi_c)``), the users (dots), and a
line for every link of the step's association.
"""

from __future__ import annotations

import math

import numpy as np
from tensordict import TensorDictBase

from uavvlc.config import ScenarioConfig


def draw(cfg: ScenarioConfig, td: TensorDictBase, scenario: int = 0, size: int = 360, side: bool = False) -> np.ndarray:
    """``[size, size, 3]`` uint8 of scenario ``scenario`` of ``td`` (an env output) from above;
    ``side``: ``[size, 2 size, 3]``, the view from the side (x and altitude) beside it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    uavs = td.get(("state", "uav_position"))[scenario].detach().cpu().double().numpy()
    users = td.get(("state", "user_position"))[scenario].detach().cpu().double().numpy()
    association = td.get(("info", "association"))[scenario].detach().cpu().numpy()
    dpi = 100
    panels = 2 if side else 1
    fig = Figure(figsize=(panels * size / dpi, size / dpi), dpi=dpi)
    top_view(fig.add_axes((0, 0, 1 / panels, 1)), cfg, uavs, users, association)
    if side:
        side_view(fig.add_axes((0.56, 0.11, 0.41, 0.85)), cfg, uavs, users, association)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def top_view(ax, cfg: ScenarioConfig, uavs: np.ndarray, users: np.ndarray, association: np.ndarray) -> None:
    """The area from above: each UAV, its cone's footprint, its links, its altitude; the users."""
    import matplotlib
    from matplotlib.patches import Circle

    cx, cy, radius = cfg.area_center_x, cfg.area_center_y, cfg.area_radius
    ax.add_patch(Circle((cx, cy), radius, fill=False, color="0.3", lw=1))
    tan_fov = math.tan(math.radians(cfg.channel.field_of_view_deg))
    colours = matplotlib.colormaps["tab10"]
    for f, (x, y, z) in enumerate(uavs):
        colour = colours(f % 10)
        ax.add_patch(Circle((x, y), z * tan_fov, color=colour, alpha=0.12, lw=0))
        for m in np.flatnonzero(association[f]):
            ax.plot([x, users[m, 0]], [y, users[m, 1]], color=colour, lw=1.2)
        ax.plot(x, y, marker="^", color=colour, ms=9)
        ax.annotate(f"{z:.0f} m", (x, y), xytext=(5, 5), textcoords="offset points", fontsize=7, color=colour)
    ax.plot(users[:, 0], users[:, 1], "o", color="k", ms=4)
    margin = 0.05 * radius
    ax.set_xlim(cx - radius - margin, cx + radius + margin)
    ax.set_ylim(cy - radius - margin, cy + radius + margin)
    ax.set_aspect("equal")
    ax.axis("off")


def side_view(ax, cfg: ScenarioConfig, uavs: np.ndarray, users: np.ndarray, association: np.ndarray) -> None:
    """The area from the side (x against altitude): each UAV, its cone's edges, its links; the users."""
    import matplotlib

    cx, radius = cfg.area_center_x, cfg.area_radius
    tan_fov = math.tan(math.radians(cfg.channel.field_of_view_deg))
    colours = matplotlib.colormaps["tab10"]
    for f, (x, _, z) in enumerate(uavs):
        colour = colours(f % 10)
        ax.fill([x - z * tan_fov, x, x + z * tan_fov], [0, z, 0], color=colour, alpha=0.12, lw=0)
        for m in np.flatnonzero(association[f]):
            ax.plot([x, users[m, 0]], [z, 0], color=colour, lw=1.0)
        ax.plot(x, z, marker="^", color=colour, ms=9)
    ax.plot(users[:, 0], np.zeros(len(users)), "o", color="k", ms=4)
    ax.set_xlim(cx - radius, cx + radius)
    ax.set_ylim(0, cfg.altitude_max * 1.05)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("altitude (m)", fontsize=7)
    ax.tick_params(labelsize=6)
