"""An evaluation video (``logger.video=true``): at each periodic evaluation, the policy's whole
episode on the evaluation's first held-out scenario (the same seed, the same scenario as its
numbers), drawn from above and from the side at the end of every frame
(:func:`uavvlc.env.render.draw`), as ``videos/eval_frame_<F>.gif`` in the run folder and in
the open dashboards. It costs an episode of the evaluation's scenarios and a drawing a frame (a
few seconds at the default scenario), in the run's process."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavvlc.env.render import draw
from uavvlc.learn.evaluation.episodes import episode_steps

FRAME_MS = 100  # each frame of the episode shown this long (a 100-frame episode: 10 s)


def evaluation_frames(actor, env, seed: int) -> list[np.ndarray]:
    """The pictures of scenario 0 at the end of each frame of ``actor``'s episode from ``seed``."""
    cfg = getattr(env, "base_env", env).cfg
    frames: list[np.ndarray] = []

    def observe(step: int, td) -> None:
        if (step + 1) % cfg.decisions_per_frame == 0:
            frames.append(draw(cfg, td, scenario=0, side=True))

    episode_steps(actor, env, seed, observe=observe)
    return frames


def write_gif(frames: list[np.ndarray], path: Path) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    first, *rest = (Image.fromarray(frame) for frame in frames)
    first.save(path, save_all=True, append_images=rest, duration=FRAME_MS, loop=0)
    return path


def evaluation_video(actor, env, seed: int, out: Path, frame: int) -> Path:
    """``<out>/videos/eval_frame_<frame>.gif`` of ``actor`` on ``env``'s first scenario from ``seed``."""
    return write_gif(evaluation_frames(actor, env, seed), out / "videos" / f"eval_frame_{frame:07d}.gif")
