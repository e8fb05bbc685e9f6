"""How every policy is judged (SPEC 9, [D14]): whole episodes from reset on held-out scenarios.

The deterministic policy runs for one whole episode (``T`` frames of ``K`` decisions) on each of
the env's ``B`` scenarios, seeded from ``seed`` (so every policy meets the same scenarios, and
the user motion, which no policy changes, is the same too). Per scenario the episode mean of
every metric of :data:`uavvlc.learn.records.metrics.ENV_METRICS` and its mean over the last 10% of
frames (the steady state, where trajectory design shows); reported as the mean over the
scenarios with the spread (standard deviation) across them::

    {metric}, {metric}_sd                 the episode mean
    steady_{metric}, steady_{metric}_sd   the mean over the last 10% of frames
    scenarios, frames

Training's final evaluation, its periodic ``eval/`` columns (fewer scenarios), the random and
heuristic references and ``python -m uavvlc.evaluate`` all come through :func:`evaluate`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavvlc.config import ConfigError
from uavvlc.learn.records.metrics import ENV_METRICS, per_scenario_steps
from uavvlc.policies import ACTION, CHECKPOINT_PREFIX, POLICY_SPECS
from uavvlc.policies import make_policy as make_reference_policy

STEADY_FRACTION = 0.1  # the steady state: the episode's last 10% of frames


def steady_frames(frames_per_episode: int) -> int:
    """Frames of the steady-state window: the last 10%, at least one."""
    return max(1, math.ceil(STEADY_FRACTION * frames_per_episode - 1e-9))


class EvaluationStopped(RuntimeError):
    """``should_stop`` said so (a signal): the evaluation was left at a step, and has no result."""


def evaluate(policy, env, seed: int, should_stop: Callable[[], bool] | None = None) -> dict[str, float]:
    """One whole episode of ``policy`` on each of ``env``'s scenarios from a fixed seed.

    ``policy`` is any callable ``td -> td`` writing ``("agents", "action")``: a trained actor or a
    reference policy of :mod:`uavvlc.policies` (a random policy must own its generator). Torch's
    global random state is left as it was. ``should_stop``, asked before every step, raises
    :class:`EvaluationStopped` when it answers true (the trainer's final evaluation: a signal).
    """
    cfg = env.cfg
    return summarize_episodes(
        episode_steps(policy, env, seed, should_stop), cfg.decisions_per_frame, cfg.frames_per_episode
    )


def evaluate_seeds(policy, env, seed: int, seeds: int, should_stop: Callable[[], bool] | None = None) -> list[dict]:
    """:func:`evaluate` of a batched run's ``seeds`` stacked policies on an env of ``seeds`` equal
    blocks of held-out scenarios (block k: seed k's policy; every block from ``seed``): one result
    per seed, each what :func:`evaluate` gives that seed's policy alone on one block."""
    cfg = env.cfg
    per_step = episode_steps(policy, env, seed, should_stop)
    blocks = {name: values.chunk(seeds, dim=1) for name, values in per_step.items()}
    return [
        summarize_episodes(
            {name: parts[k].contiguous() for name, parts in blocks.items()},
            cfg.decisions_per_frame,
            cfg.frames_per_episode,
        )
        for k in range(seeds)
    ]


def episode_steps(
    policy, env, seed: int, should_stop: Callable[[], bool] | None = None, observe: Callable | None = None
) -> dict[str, torch.Tensor]:
    """Every metric ``[steps, B]`` of one whole episode of ``policy`` from ``seed`` (see :func:`evaluate`);
    ``observe(step, next)``, if given, sees each step's output (an evaluation video's frames)."""
    steps = env.cfg.decisions_per_episode
    generator_state = torch.get_rng_state()
    torch.manual_seed(seed)  # a policy drawing from torch's generator stays off the training stream
    env.set_seed(seed)
    outputs = []  # each step's "next" tensordict (the step's diagnostics are small)
    try:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = env.reset()
            for step in range(steps):
                if should_stop is not None and should_stop():
                    raise EvaluationStopped(f"stopped at step {step} of {steps}")
                td = env.step(policy(td)).get("next")
                outputs.append(td.select(*(key for key, _ in ENV_METRICS.values())))
                if observe is not None:
                    observe(step, td)
    finally:
        torch.set_rng_state(generator_state)
    return per_scenario_steps(outputs)


def summarize_episodes(per_step: dict[str, torch.Tensor], decisions_per_frame: int, frames: int) -> dict[str, float]:
    """Episode and steady-state means ``[steps, B] -> `` floats, with their spread over scenarios."""
    steady_steps = steady_frames(frames) * decisions_per_frame
    out: dict[str, float] = {}
    for name, values in per_step.items():
        for prefix, window in (("", values), ("steady_", values[-steady_steps:])):
            per_scenario = window.mean(0)
            out[f"{prefix}{name}"] = per_scenario.mean().item()
            out[f"{prefix}{name}_sd"] = per_scenario.std().item() if per_scenario.numel() > 1 else 0.0
    out["scenarios"] = next(iter(per_step.values())).shape[1]
    out["frames"] = frames
    return out


def make_policy(spec: str, env, seed: int = 0):
    """A policy for ``env`` from ``"random"``, ``"heuristic"``, ``"ceiling"`` or ``"checkpoint:PATH"``
    (a trained actor, checked to fit the env's F and M and its partial control: its networks fix them)."""
    if not (isinstance(spec, str) and spec.startswith(CHECKPOINT_PREFIX)):
        return make_reference_policy(spec, env, seed=seed)
    actor, run = load_checkpoint_policy(spec, device=str(env.device))
    trained = (run.scenario.num_uavs, run.scenario.num_users)
    if trained != (env.cfg.num_uavs, env.cfg.num_users):
        raise ConfigError(
            f"policy={spec}: trained for num_uavs={trained[0]}, num_users={trained[1]}; the scenario "
            f"has num_uavs={env.cfg.num_uavs}, num_users={env.cfg.num_users}"
        )
    chooses, acts = actor[-1].spec[ACTION].shape[-1], env.full_action_spec[ACTION].shape[-1]
    if chooses != acts:
        raise ConfigError(
            f"policy={spec}: its actors choose {chooses} values per UAV (control.motion={run.control.motion}, "
            f"control.allocation={run.control.allocation}); this env takes {acts}"
        )
    # trained in another scenario.dtype than this env's: evaluated in the env's (its weights cast)
    return actor.to(getattr(torch, env.cfg.dtype))


def load_checkpoint_policy(spec: str, device: str = "cpu"):
    """``(actor, run config)`` of ``"checkpoint:PATH"``."""
    from pathlib import Path

    from uavvlc.learn.evaluation.trained import load_policy

    path = Path(spec[len(CHECKPOINT_PREFIX) :])
    if not spec[len(CHECKPOINT_PREFIX) :] or not path.is_file():
        raise ConfigError(f"policy={spec!r}: no such checkpoint file (allowed {', '.join(POLICY_SPECS)})")
    return load_policy(path, device=device)
