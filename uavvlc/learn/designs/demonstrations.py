"""Learning from the heuristic's demonstrations (SPEC 8b: DDPGfD, Vecerik et al. 2017; TD3+BC,
Fujimoto and Gu 2021), ``design.demonstrations`` decisions and ``design.bc_weight``.

Before training, the heuristic acts in the training env for ``design.demonstrations`` decisions
(summed over its scenarios), its decision written in the agents' action space
(:class:`Demonstrator`: their part under partial control [D15], its hover target as a waypoint
command under ``design.waypoint``). The transitions, executed with Gaussian noise of
``design.demonstration_noise`` (so the critics see the value of nearby actions), go into the
replay buffer like any other; the clean actions, with their observations, into a replay of their
own, from which every actor update draws a batch for the behaviour-cloning term of the loss.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.waypoint import WaypointMotion
from uavvlc.policies import ACTION, HeuristicPolicy

DEMONSTRATION_ACTION = ("agents", "demonstration_action")


class Demonstrator:
    """The heuristic's decision for the state of ``td``, in the agents' action space of ``env``."""

    def __init__(self, env, split, design):
        plain = getattr(env, "base_env", env)
        self.split = split
        self.heuristic = HeuristicPolicy(plain)
        self.waypoint = (
            WaypointMotion(plain, design.waypoint, design.waypoint_range) if design.waypoint != "none" else None
        )

    def action(self, td: TensorDictBase) -> torch.Tensor:
        full = self.heuristic.action(td)
        if self.waypoint is not None:  # its hover target, as the waypoint command that targets it
            state = td.get("state")
            target = self.heuristic.cluster_targets(state.get("uav_position"), state.get("user_position"))
            full = torch.cat([self.waypoint.command(td, target).to(full.dtype), full[..., 3:]], dim=-1)
        return self.split.agent_part(full)


class NoisyDemonstrations:
    """A rollout policy: the demonstrator's action plus clipped Gaussian noise, the clean one kept."""

    def __init__(self, demonstrator: Demonstrator, noise: float):
        self.demonstrator, self.noise = demonstrator, float(noise)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        clean = self.demonstrator.action(td)
        noisy = (clean + self.noise * torch.randn_like(clean)).clamp(-1.0, 1.0)
        return td.set(DEMONSTRATION_ACTION, clean).set(ACTION, noisy)


def collect(env, demonstrator: Demonstrator, decisions: int, noise: float) -> TensorDictBase:
    """``ceil(decisions / B)`` steps of every scenario of ``env`` (``[B, T]``), with the per-agent
    episode ends and the clean demonstrated actions; the env carries on from reset."""
    steps = max(1, math.ceil(decisions / env.batch_size[0]))
    with torch.no_grad():
        data = env.rollout(steps, policy=NoisyDemonstrations(demonstrator, noise), break_when_any_done=False)
    return AgentDone.from_env(env)(data)
