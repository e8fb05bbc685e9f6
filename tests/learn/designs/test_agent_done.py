"""AgentDone (``uavvlc/learn/designs/agent_done.py``): the root episode end, given to every agent in the
reward's shape."""

import pytest
import torch
from tensordict import TensorDict

from helpers import make_env
from uavvlc.learn.designs.agent_done import AgentDone


def test_agent_done_expands_each_root_flag_to_the_agents_reward_shape():
    env = make_env(2, num_uavs=3, num_users=2, decisions_per_frame=2, frames_per_episode=1)
    data = env.rollout(3, break_when_any_done=False)  # the episode ends after 2 steps, then restarts
    out = AgentDone.from_env(env)(data.clone())
    for flag in ("done", "terminated", "truncated"):
        agents = out["next", "agents", flag]
        assert agents.shape == out["next", "agents", "reward"].shape == (2, 3, 3, 1)
        for f in range(3):  # every agent sees the root flag of its step
            assert torch.equal(agents[..., f, :], out["next", flag])
    assert out["next", "agents", "done"][:, 1].all() and not out["next", "agents", "done"][:, 0].any()


def test_agent_done_follows_the_reward_key_and_refuses_nested_done_keys():
    td = TensorDict(
        {("next", "team", "reward"): torch.zeros(4, 2, 1), ("next", "done"): torch.tensor([[True], [False]] * 2)},
        batch_size=[4],
    )
    out = AgentDone(("team", "reward"), ["done"])(td)
    assert torch.equal(out["next", "team", "done"][:, 1, 0], torch.tensor([True, False, True, False]))
    with pytest.raises(ValueError, match="root keys only"):
        AgentDone(("team", "reward"), [("team", "done")])
    with pytest.raises(ValueError, match="nested key"):
        AgentDone("reward", ["done"])
