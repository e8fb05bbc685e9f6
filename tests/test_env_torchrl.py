"""The env as a TorchRL citizen: specs, collectors, parallel and transformed envs, resets, seeds."""

import functools

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs import ParallelEnv, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from helpers import make_env, start_from
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv


@pytest.mark.parametrize("num_uavs,num_users", [(3, 9), (5, 15), (1, 1)])
@pytest.mark.parametrize("batch", [1, 7])
def test_check_env_specs(num_uavs, num_users, batch):
    env = make_env(batch, num_uavs=num_uavs, num_users=num_users, frames_per_episode=1, decisions_per_frame=4)
    check_env_specs(env, seed=1)
    td = env.rollout(3)
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    assert td["agents", "observation"].shape == (batch, 3, num_uavs, obs_dim)
    assert td["agents", "action"].shape == (batch, 3, num_uavs, 3 + 2 * num_users)
    assert td["next", "agents", "reward"].shape == (batch, 3, num_uavs, 1)
    assert td["next", "global_reward"].shape == (batch, 3, 1)
    assert td["next", "done"].shape == (batch, 3, 1)
    assert td["next", "info", "association"].dtype == torch.bool
    assert td["next", "info", "user_rate"].shape == (batch, 3, num_users)
    assert td["next", "agents", "observation"].abs().max() <= 1.0


def test_episode_truncates_after_T_frames_and_never_terminates():
    env = make_env(2, decisions_per_frame=5, frames_per_episode=3)
    td = env.rollout(100, break_when_any_done=True)
    assert td.shape == (2, 15)  # T * K decisions
    assert td["next", "truncated"][:, -1].all() and not td["next", "truncated"][:, :-1].any()
    assert not td["next", "terminated"].any()
    assert (td["next", "state", "slot"][:, -1] == 300).all()


def test_collector_runs_batched_env():
    env = make_env(3, decisions_per_frame=5, frames_per_episode=2)
    collector = Collector(env, policy=None, frames_per_batch=30, total_frames=60)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2
    assert batches[0].shape == (3, 10)
    assert batches[0]["next", "info", "total_rate"].shape == (3, 10, 1)


def _env_factory(seed):
    return UavVlcEnv(ScenarioConfig(decisions_per_frame=5, frames_per_episode=2), batch_size=2, seed=seed)


def test_parallel_env_and_transforms():
    env = ParallelEnv(2, functools.partial(_env_factory, 0), mp_start_method="spawn")
    env = TransformedEnv(env, StepCounter())
    env.set_seed(3)
    td = env.rollout(4)
    env.close()
    assert td.shape == (2, 2, 4)
    assert td["next", "step_count"][..., -1, 0].eq(4).all()


def test_reward_sum_and_step_counter_transforms():
    env = TransformedEnv(make_env(2, decisions_per_frame=5, frames_per_episode=1), RewardSum())
    env.append_transform(StepCounter())
    td = env.rollout(5)
    summed = td["next", "agents", "reward"].sum(1)
    torch.testing.assert_close(td["next", "agents", "episode_reward"][:, -1], summed)
    # the global reward is an observation entry, out of the reward spec: RewardSum leaves it alone
    assert ("episode_global_reward" not in td["next"].keys()) and ("next", "global_reward") in td.keys(True)
    assert td["next", "step_count"][:, -1].eq(5).all()


def test_torchrl_multi_agent_conventions():
    env = make_env(3, num_uavs=4, num_users=6, decisions_per_frame=5, frames_per_episode=2)
    assert env.reward_key == ("agents", "reward") and env.action_key == ("agents", "action")
    assert env.n_agents == 4 and env.max_steps == 10
    assert (
        env.group_map == {"agents": ["uav_0", "uav_1", "uav_2", "uav_3"]} and env.agent_names == env.group_map["agents"]
    )
    td = env.rollout(3)
    info = td["next", "agents", "info"]
    assert set(info.keys()) == {"rate", "power", "served_users", "boundary_hits"}
    assert info.batch_size == (3, 3, 4) and info["rate"].shape == (3, 3, 4, 1)
    # the per-UAV diagnostics are the root's per-link ones summed over users
    torch.testing.assert_close(info["rate"].squeeze(-1), td["next", "info", "link_rate"].sum(-1))
    torch.testing.assert_close(info["power"].squeeze(-1), td["next", "info", "power"].sum(-1))
    assert torch.equal(info["served_users"].squeeze(-1), td["next", "info", "association"].sum(-1).float())
    torch.testing.assert_close(info["boundary_hits"].sum(-2), td["next", "info", "boundary_hits"])
    # the episode's end at the root only, as VmasEnv has it: TorchRL's DoneTransform expands it
    assert env.done_keys == ["done", "terminated", "truncated"]
    assert td["next", "done"].shape == (3, 3, 1) and "done" not in td["next", "agents"].keys()


def test_render_draws_an_rgb_picture_of_the_last_step():
    import numpy as np

    env = make_env(2, num_uavs=3, num_users=9)
    with pytest.raises(RuntimeError, match="nothing to draw"):
        env.render()
    td = env.rollout(4)
    picture = env.render(mode="rgb_array", agent_index_focus=None)
    assert picture.shape == (360, 360, 3) and picture.dtype == np.uint8
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 5  # more than a blank canvas
    other = env.render(tensordict=td[:, 0]["next"], scenario=1, size=200)
    assert other.shape == (200, 200, 3) and not np.array_equal(other, picture[:200, :200])
    with pytest.raises(ValueError, match="rgb_array"):
        env.render(mode="human")


def test_exact_start_reproduces_given_state():
    env = make_env(3)
    ref = env.reset()
    state = {key: ref["state", key].clone() + (1.0 if key == "uav_velocity" else 0.0) for key in ref["state"].keys()}
    state["slot"] = torch.tensor([[0], [10], [35]])
    td = start_from(env, **state)
    for key, value in state.items():
        assert torch.equal(td["state", key], value.to(td["state", key].dtype)), key
    # the observation's phase is the step index within the frame over K (slot 35 -> step 3)
    assert torch.allclose(td["agents", "observation"][:, 0, -2], torch.tensor([0.0, 0.1, 0.3]))
    assert torch.equal(td["agents", "observation"][:, 0, -1], torch.tensor([1.0, 0.0, 0.0]))


def test_exact_start_rejects_wrong_shape():
    env = make_env(3)
    with pytest.raises(ValueError, match="uav_position"):
        start_from(env, uav_position=torch.zeros(3, 2, 3))


def test_partial_reset_only_touches_masked_scenarios():
    env = make_env(4, seed=5)
    td = env.rollout(3)[..., -1]["next"].clone()
    td.set("_reset", torch.tensor([[True], [False], [True], [False]]))
    before = td["state"].clone()
    after = env.reset(td.clone(), set_state=False)
    for key in before.keys():
        assert torch.equal(after["state", key][[1, 3]], before[key][[1, 3]]), key
    assert not torch.equal(after["state", "uav_position"][[0, 2]], before["uav_position"][[0, 2]])
    assert (after["state", "slot"][[0, 2]] == 0).all()


def test_same_seed_same_trajectory_and_scenarios_differ():
    def roll(seed):
        torch.manual_seed(0)  # the random actions come from torch's global generator
        return make_env(3, seed=seed).rollout(12)

    first, second, other = roll(7), roll(7), roll(8)
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    assert not torch.equal(first["next", "agents", "observation"], other["next", "agents", "observation"])
    positions = first["state", "uav_position"][:, 0]
    assert not torch.equal(positions[0], positions[1])


def test_set_seed_restarts_the_generator():
    env = make_env(2)
    env.set_seed(11)
    a = env.reset()["state", "user_position"]
    env.set_seed(11)
    b = env.reset()["state", "user_position"]
    assert torch.equal(a, b)


def test_nan_action_raises_and_out_of_range_is_clipped():
    env = make_env(2, user_mobility="static")  # no random draw inside the step
    td = env.reset()
    action = env.full_action_spec.rand()["agents", "action"]
    bad = action.clone()
    bad[0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        env.step(td.clone().set(("agents", "action"), bad))
    big = action * 7.0
    out_big = env.step(td.clone().set(("agents", "action"), big))["next"]
    out_clip = env.step(td.clone().set(("agents", "action"), big.clamp(-1, 1)))["next"]
    torch.testing.assert_close(out_big.exclude("state"), out_clip.exclude("state"))
    torch.testing.assert_close(out_big["state"], out_clip["state"])


def test_wrong_action_shape_names_the_key():
    env = make_env(2)
    td = env.reset()
    with pytest.raises((ValueError, RuntimeError), match="action"):
        env._step(td.clone().set(("agents", "action"), torch.zeros(2, 3, 5)))


def test_reset_has_all_keys_of_a_step():
    env = make_env(2)
    reset_keys = set(env.reset().keys(True, True))
    step_keys = set(env.rollout(1)["next"][..., 0].keys(True, True))
    assert step_keys - {("agents", "reward"), "global_reward"} <= reset_keys


def test_float64_env_and_device_argument():
    env = UavVlcEnv(ScenarioConfig(dtype="float64"), batch_size=2, device="cpu", seed=0)
    td = env.rollout(2)
    assert td["next", "agents", "observation"].dtype == torch.float64
    assert td.device == torch.device("cpu")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_runs_on_cuda():
    env = UavVlcEnv(ScenarioConfig(), batch_size=8, device="cuda", seed=0)
    td = env.rollout(5)
    assert td["next", "info", "total_rate"].is_cuda


def test_reset_from_tensordict_without_state_draws_fresh():
    env = make_env(2)
    td = env.reset(TensorDict({}, batch_size=[2]))
    assert (td["state", "slot"] == 0).all()
