"""The env a run's agents act in: the scenario's ``UavVlcEnv``, under the run's partial control
[D15] (:class:`~uavvlc.learn.designs.control.HeuristicControl`) and designs (:mod:`uavvlc.learn.designs`).

Training, its evaluations and a checkpoint's evaluation all build it here, so a policy always
acts in the env it was trained in.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, TransformedEnv

from uavvlc.env import UavVlcEnv
from uavvlc.learn.config import DesignConfig, control_split
from uavvlc.learn.designs.control import HeuristicControl
from uavvlc.learn.designs.relative_features import RelativeFeatures
from uavvlc.learn.designs.residual import ResidualControl
from uavvlc.learn.designs.waypoint import WaypointMotion


class ControlledEnv(TransformedEnv):
    """A ``UavVlcEnv`` under the run's action and observation transforms.

    ``UavVlcEnv`` has a faster ``rand_action`` of its own, which TorchRL's ``TransformedEnv``
    refuses once a transform changes the action spec; the random draws here (a collector's
    ``init_random_frames``) come from the agents' action spec, TorchRL's ``EnvBase.rand_action``
    (a batched run's: block k of the batch from seed k's stream, the env's ``action_generator``).
    """

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        blocks = self.base_env.action_generator
        # TorchRL's specs draw from torch's global generator, which only a CPU stream can stand in
        # for: on another device every seed's draws then come from the device's global generator
        if blocks is None or blocks.generators[0].device.type != "cpu":
            return EnvBase.rand_action(self, tensordict)
        spec, size = self.full_action_spec, self.batch_size[0] // blocks.blocks
        parts = []
        for block in range(blocks.blocks):
            with blocks.as_global(block):
                parts.append(spec[block * size : (block + 1) * size].rand())
        draw = torch.cat(parts)
        return draw if tensordict is None else tensordict.update(draw)


def with_control(env: UavVlcEnv, split, design: DesignConfig | None = None):
    """``env`` itself for the paper's design under full control; else ``env`` under the transforms.

    Their order matters for the action: a step inverts them last to first, so the agents'
    correction first becomes their part (``ResidualControl``), which the heuristic's completes
    (``HeuristicControl``), then a waypoint becomes a command.
    """
    design = design or DesignConfig()
    transforms = []
    if design.relative_features:
        transforms.append(RelativeFeatures(env))
    if design.waypoint != "none":
        transforms.append(WaypointMotion(env, design.waypoint, design.waypoint_range))
    if not split.full:
        transforms.append(HeuristicControl(env, split))
    if design.residual != "none":  # last: its inverse turns the agents' correction into their part first
        transforms.append(
            ResidualControl(
                env,
                split,
                design.residual,
                design.residual_scale,
                design.residual_base_margin,
                target_range=design.residual_target_range if design.residual_motion == "target" else None,
            )
        )
    if not transforms:
        return env
    return ControlledEnv(env, transforms[0] if len(transforms) == 1 else Compose(*transforms))


def make_env(run, batch_size: int, seed: int | list[int] | None, device: str | None = None):
    """The env a run's agents act in: its scenario, under its partial control [D15] and designs
    (``seed`` a list: a batched run's, one random stream per block of the batch)."""
    scenario = run.scenario
    if run.algo.needs_differentiable_env() and not scenario.differentiable:  # the same numbers, in a graph
        scenario = dataclasses.replace(scenario, differentiable=True)
    env = UavVlcEnv(scenario, batch_size=batch_size, device=device or run.train.device, seed=seed)
    return with_control(env, control_split(run.control, run.scenario), run.design)
