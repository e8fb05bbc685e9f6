"""[D15] Partial control as a TorchRL transform: the agents choose the motion or the allocation,
the heuristic the rest (:class:`HeuristicControl`)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import Transform

from uavvlc.env.actions import ACTION_HIGH, ACTION_LOW
from uavvlc.policies import ACTION, HeuristicPolicy

#: the heuristic's whole action for the current state, carried as an observation under partial control
HEURISTIC_ACTION = ("agents", "heuristic_action")


class HeuristicControl(Transform):
    """[D15] Partial control: the agents choose one part of the action, the heuristic the other.

    Over a ``UavVlcEnv`` (``TransformedEnv(env, HeuristicControl(env, split))``): the action spec
    holds the agents' part only (``split.agent_dim`` values per UAV); after every reset and step
    the heuristic's whole action for the new state is written under
    ``("agents", "heuristic_action")`` (an observation, so it travels with the state to the next
    step and into the replay buffer, its ``"next"`` copy too); before a step the executed action
    ``split.merge(heuristic_action, agents' part)`` is what the env receives. The losses rebuild
    the executed action from the same two entries, so the critics see the action as executed.
    The env stays the physics; the heuristic is called through its public ``action``.
    """

    def __init__(self, env, split):
        super().__init__()
        if split.full:
            raise ValueError("HeuristicControl: the agents choose the whole action (nothing for the heuristic)")
        self.split = split
        self.planner = HeuristicPolicy(env)
        self.executed_spec = env.full_action_spec[ACTION].clone()  # the env's whole action

    def transform_action_spec(self, action_spec):
        action_spec = action_spec.clone()
        leaf = action_spec[ACTION]
        shape = (*leaf.shape[:-1], self.split.agent_dim)
        action_spec[ACTION] = Bounded(ACTION_LOW, ACTION_HIGH, shape, dtype=leaf.dtype, device=leaf.device)
        return action_spec

    def transform_observation_spec(self, observation_spec):
        observation_spec[HEURISTIC_ACTION] = self.executed_spec.clone()
        return observation_spec

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset.set(HEURISTIC_ACTION, self.planned(tensordict_reset))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(HEURISTIC_ACTION, self.planned(next_tensordict))

    def planned(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The heuristic's action for the state: its decision, outside any graph (on the env's
        differentiable path the gradient reaches the agents' part only, SPEC 8c)."""
        with torch.no_grad():
            return self.planner.action(tensordict)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        agents = tensordict.get(ACTION)
        if agents.shape[-1] != self.split.agent_dim:
            raise ValueError(
                f"('agents', 'action') has {agents.shape[-1]} values per UAV; under control.motion="
                f"{self.split.motion}, control.allocation={self.split.allocation} the agents choose "
                f"{self.split.agent_dim}"
            )
        return tensordict.set(ACTION, self.split.merge(tensordict.get(HEURISTIC_ACTION), agents))
