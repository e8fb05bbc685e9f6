"""The env's keys and TorchRL specs (SPEC 1-7): what a step reads and writes, with shapes.

Multi-agent conventions of TorchRL (as VMAS and PettingZoo envs have them): every UAV is an
agent of one group ``"agents"``; the group's entries are ``("agents", ...)`` with batch shape
``[B, F]``: ``observation``, ``action``, ``reward`` (the one reward key, ``env.reward_key``) and
per-UAV diagnostics under ``info``; the episode's end (``done``/``terminated``/``truncated``) is at
the root only, ``[B, 1]``, as ``VmasEnv`` has it. The global reward
of the global critics is an observation entry ``"global_reward"`` ``[B, 1]``: in the data where the
loss reads it (``("next", "global_reward")``), out of the reward spec, so that ``RewardSum`` and
``env.reward_key`` see the agents' reward only.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl.data import Bounded, Categorical, Composite, Unbounded

from uavvlc.config import ScenarioConfig
from uavvlc.env.actions import ACTION_HIGH, ACTION_LOW
from uavvlc.env.observation import observation_dim
from uavvlc.env.state import STATE_KEYS

GROUP = "agents"
LINK_INFO_KEYS = ("channel_gain", "power", "sinr", "link_rate", "interference_intra", "interference_inter")
SCALAR_INFO_KEYS = ("total_rate", "total_power", "outage_fraction", "comp_users", "served_users", "boundary_hits")
AGENT_INFO_KEYS = ("rate", "power", "served_users", "boundary_hits")  # per UAV, [B, F, 1]
DONE_FLAGS = ("done", "terminated", "truncated")


@dataclass
class EnvSpecs:
    observation: Composite
    state: Composite
    action: Composite
    reward: Composite
    done: Composite


def make_specs(cfg: ScenarioConfig, batch: int, dtype: torch.dtype, device) -> EnvSpecs:
    B, F, M = batch, cfg.num_uavs, cfg.num_users
    state = Composite(
        {key: Unbounded((B, F, 3), dtype=dtype) for key in STATE_KEYS[:3]},
        **{key: Unbounded((B, M, 3), dtype=dtype) for key in STATE_KEYS[3:5]},
        slot=Unbounded((B, 1), dtype=torch.int64),
        shape=(B,),
    )
    info = Composite(
        {key: Unbounded((B, F, M), dtype=dtype) for key in LINK_INFO_KEYS},
        association=Categorical(2, (B, F, M), dtype=torch.bool),
        user_rate=Unbounded((B, M), dtype=dtype),
        **{key: Unbounded((B, 1), dtype=dtype) for key in SCALAR_INFO_KEYS},
        shape=(B,),
    )
    agents = Composite(
        observation=Bounded(-1.0, 1.0, (B, F, observation_dim(cfg)), dtype=dtype),
        info=Composite({key: Unbounded((B, F, 1), dtype=dtype) for key in AGENT_INFO_KEYS}, shape=(B, F)),
        shape=(B, F),
    )
    observation = Composite(
        {GROUP: agents, "global_reward": Unbounded((B, 1), dtype=dtype)},
        state=state,
        info=info,
        shape=(B,),
        device=device,
    )
    action = Bounded(ACTION_LOW, ACTION_HIGH, (B, F, cfg.action_dim), dtype=dtype)
    return EnvSpecs(
        observation=observation,
        state=Composite(state=state.clone(), shape=(B,), device=device),
        action=Composite({GROUP: Composite(action=action, shape=(B, F))}, shape=(B,), device=device),
        reward=Composite(
            {GROUP: Composite(reward=Unbounded((B, F, 1), dtype=dtype), shape=(B, F))}, shape=(B,), device=device
        ),
        # the episode's end at the root only [B, 1], as VmasEnv has it (every UAV's episode ends
        # together): what needs it per agent, shaped like the agents' reward (a per-agent value
        # target), gets it from uavvlc.learn.designs.agent_done.AgentDone in the training pipeline, as
        # TorchRL's multi-agent scripts do with their DoneTransform
        done=Composite(
            {flag: Categorical(2, (B, 1), dtype=torch.bool) for flag in DONE_FLAGS},
            shape=(B,),
            device=device,
        ),
    )
