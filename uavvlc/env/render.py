"""A top-down picture of one scenario (``UavVlcEnv.render``): for evaluation videos and the README.

The disk of the area, each UAV (a triangle, its altitude written beside it) with the ground
footprint of its field of view (a circle of radius ``z tan(psi_c)``), the users (dots), and a
line for every link of the step's association.
"""

from __future__ import annotations

import math

import numpy as np
from tensordict import TensorDictBase

from uavvlc.config import ScenarioConfig


def draw(cfg: ScenarioConfig, td: TensorDictBase, scenario: int = 0, size: int = 360) -> np.ndarray:
    """``[size, size, 3]`` uint8 of scenario ``scenario`` of ``td`` (an env output)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    uavs = td.get(("state", "uav_position"))[scenario].detach().cpu().double().numpy()
    users = td.get(("state", "user_position"))[scenario].detach().cpu().double().numpy()
    association = td.get(("info", "association"))[scenario].detach().cpu().numpy()
    dpi = 100
    fig = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))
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
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
