"""The batched scenario as a TorchRL ``EnvBase`` (``uavvlc/env/uav_vlc_env.py``): episodes, collectors,
parallel and transformed envs, the multi-agent conventions, resets, seeds, bad actions; the
env's own rollout against TorchRL's loop, steps fed views in any strides, ``rand_action``'s draws;
and the env under TorchRL's own multi-agent scripts, step by step, with nothing but the env swapped in.

What ``sota-implementations/multiagent/maddpg_iddpg.py`` (MADDPG / IDDPG) and ``mappo_ippo.py``
(MAPPO / IPPO) do with a ``VmasEnv``, done here with the same public TorchRL calls against a plain
``UavVlcEnv`` (written from the scripts' behaviour, not copied):

- a ``RewardSum`` over ``env.reward_key`` into ``("agents", "episode_reward")``; networks sized from
  ``env.observation_spec``, ``env.full_action_spec_unbatched[env.action_key]`` and ``env.n_agents``;
- a ``Collector`` of ``frames_per_batch = n_envs * max_steps`` (one whole episode per env per
  iteration) whose ``postproc`` is the scripts' ``DoneTransform``: every key of ``env.done_keys``
  under ``"next"`` unsqueezed once and expanded to the agents' reward shape, written beside the
  reward (:class:`ScriptDoneTransform` below does exactly that: a root ``[B, T, 1]`` flag becomes
  ``[B, T, F, 1]``; a per-agent flag would become ``[B, T, F, 1, 1]`` and fail to expand);
- a ``TensorDictReplayBuffer`` on a ``LazyTensorStorage`` of one batch with
  ``SamplerWithoutReplacement``; TorchRL's ``DDPGLoss`` (``SoftUpdate``) or ``ClipPPOLoss`` (GAE
  computed on the batch first) with ``set_keys(reward=env.reward_key, done=("agents", "done"),
  terminated=("agents", "terminated"), ...)``; Adam, ``clip_grad_norm_``;
- the scripts' logging reads: the episode reward at the root ``done``; the evaluation rollout
  (``break_when_any_done=False``, rendering every step) cut at each trajectory's first ``done``.

Checked once by hand as well (issue 16): the scripts themselves (torchrl's repository, with their
``utils/``), changed only in the env's construction and ``max_steps``, run one iteration each of
MADDPG, IDDPG, MAPPO and IPPO against ``UavVlcEnv(ScenarioConfig(num_uavs=3, num_users=9))``;
the video logging was cut there (it needs ``torchcodec``, not a dependency)."""

import functools

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import NormalParamExtractor
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import ParallelEnv, RewardSum, StepCounter, Transform, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import (
    AdditiveGaussianModule,
    MultiAgentMLP,
    ProbabilisticActor,
    TanhDelta,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import ClipPPOLoss, DDPGLoss, SoftUpdate, ValueEstimators

from helpers import env_factory, make_env, start_from
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv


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


def test_parallel_env_and_transforms():
    env = ParallelEnv(2, functools.partial(env_factory, 0), mp_start_method="spawn")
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


def rollout_pair(cfg: ScenarioConfig, batch: int, steps: int, policy=None, **kwargs):
    """The same rollout through TorchRL's loop and through the env's direct one."""
    results = []
    for direct in (False, True):
        env = UavVlcEnv(cfg, batch_size=batch, seed=3)
        env.direct_rollout_bytes = 0 if direct else 1 << 62
        torch.manual_seed(0)
        results.append(env.rollout(steps, policy, break_when_any_done=False, **kwargs))
    return results


def assert_same_rollout(a, b):
    assert a.batch_size == b.batch_size and a.names == b.names
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        assert a[key].dtype == b[key].dtype and torch.equal(a[key], b[key]), key
    assert a["agents"].batch_size == b["agents"].batch_size


def test_direct_rollout_equals_torchrl_rollout_across_episode_ends():
    cfg = ScenarioConfig(decisions_per_frame=4, frames_per_episode=2)  # resets after 8 steps
    torchrl, direct = rollout_pair(cfg, batch=5, steps=19)
    assert torchrl["next", "truncated"].any()
    assert_same_rollout(torchrl, direct)


def test_direct_rollout_with_a_policy_and_a_given_start():
    cfg = ScenarioConfig(decisions_per_frame=5, dtype="float64")

    def policy(td):
        obs = td["agents", "observation"]
        return td.set(("agents", "action"), obs[..., : cfg.action_dim].tanh())

    env = make_env(4, seed=1, decisions_per_frame=5, dtype="float64")
    start = env.reset()
    torchrl, direct = rollout_pair(cfg, 4, 6, policy, auto_reset=False, tensordict=start)
    assert_same_rollout(torchrl, direct)


def test_rollout_keeps_torchrl_behaviour_with_early_stop():
    env = make_env(2, decisions_per_frame=5, frames_per_episode=1)
    env.direct_rollout_bytes = 0
    td = env.rollout(100)  # break_when_any_done defaults to True: TorchRL's loop
    assert td.shape == (2, 5)


def test_type_checks_still_run_when_enabled():
    env = make_env(2)
    env.run_type_checks = True
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "agents", "reward"].shape == (2, 3, 3, 1)


@pytest.mark.parametrize("layout", ["batch_last", "batch_middle"])
@pytest.mark.parametrize("motion", ["constant_acceleration", "constant_velocity"])
@pytest.mark.parametrize("frame_start", [True, False])
def test_step_takes_inputs_in_any_strides(layout, motion, frame_start):
    """A collector may hand in views (a slice of a buffer, an actor's permuted output): same result."""
    env = make_env(6, seed=2, motion=motion, decisions_per_frame=5, dtype="float64")
    td = env.rand_action(env.reset())
    if not frame_start:
        td = env.rand_action(env.step_mdp(env.step(td.copy())))

    def strided(x):
        if x.dim() < 3:  # a slice of a wider buffer
            wide = torch.zeros(x.shape[0], 3 * x.shape[1], dtype=x.dtype)
            wide[:, ::3] = x
            return wide[:, ::3]
        order = (1, 2, 0) if layout == "batch_last" else (1, 0, 2)  # the dims in memory order
        buffer = torch.empty([x.shape[d] for d in order], dtype=x.dtype)
        return buffer.permute(*[order.index(d) for d in range(3)]).copy_(x)

    odd = td.copy()
    for key in [("state", k) for k in td["state"].keys()] + [("agents", "action")]:
        odd.set(key, strided(td[key]))
    assert not odd["state", "uav_velocity"].is_contiguous()
    rng = env.rng.get_state()  # the same user-velocity draws at a frame start
    want = env.step(td.copy())["next"]
    env.rng.set_state(rng)
    got = env.step(odd)["next"]
    for key in want.keys(True, True):
        torch.testing.assert_close(got[key], want[key], rtol=1e-12, atol=0, msg=str(key))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_rand_action_draws_torchrl_numbers(dtype):
    from torchrl.envs import EnvBase

    env = make_env(5, dtype=dtype)
    td = env.reset()
    torch.manual_seed(4)
    ours = env.rand_action(td.copy())["agents", "action"]
    torch.manual_seed(4)
    theirs = EnvBase.rand_action(env, td.copy())["agents", "action"]
    assert ours.dtype == theirs.dtype and torch.equal(ours, theirs)
    assert env.rand_action()["agents", "action"].shape == (5, 3, env.cfg.action_dim)


SCENARIO = ScenarioConfig(num_uavs=3, num_users=4, decisions_per_frame=5, frames_per_episode=2)


N_ENVS, MINIBATCH, EPOCHS = 4, 16, 2


class ScriptDoneTransform(Transform):
    """The scripts' ``utils.DoneTransform``: each done key, unsqueezed, expanded to the reward's shape."""

    def __init__(self, reward_key, done_keys):
        super().__init__()
        self.reward_key, self.done_keys = reward_key, done_keys

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.get(("next", self.reward_key)).shape
        for key in self.done_keys:
            last = key if isinstance(key, str) else key[-1]
            flag = tensordict.get(("next", key)).unsqueeze(-1).expand(shape)
            tensordict.set(("next", *self.reward_key[:-1], last), flag)
        return tensordict


def make_envs():
    """The only lines a script changes: how its env is built, and ``max_steps`` from the scenario."""
    env = UavVlcEnv(SCENARIO, batch_size=N_ENVS, seed=0)
    env_test = UavVlcEnv(SCENARIO, batch_size=2, seed=0)
    env = TransformedEnv(env, RewardSum(in_keys=[env.reward_key], out_keys=[("agents", "episode_reward")]))
    return env, env_test, env.max_steps


def sizes(env):
    return (
        env.observation_spec["agents", "observation"].shape[-1],
        env.full_action_spec_unbatched[env.action_key].shape[-1],
        env.n_agents,
    )


def make_collector(env, policy, max_steps):
    frames_per_batch = N_ENVS * max_steps  # the scripts' vmas_envs = frames_per_batch // max_steps
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch,  # one iteration
        postproc=ScriptDoneTransform(reward_key=env.reward_key, done_keys=env.done_keys),
    )
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(frames_per_batch), sampler=SamplerWithoutReplacement(), batch_size=MINIBATCH
    )
    return collector, buffer, frames_per_batch


def train_epochs(loss_module, buffer, frames_per_batch, loss_names, after_step=None):
    optim = torch.optim.Adam(loss_module.parameters(), 1e-3)
    before = [p.detach().clone() for p in loss_module.parameters()]
    for _ in range(EPOCHS):
        for _ in range(frames_per_batch // MINIBATCH):
            losses = loss_module(buffer.sample())
            total = sum(losses[name] for name in loss_names)
            assert torch.isfinite(total)
            total.backward()
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), 40.0)
            optim.step()
            optim.zero_grad()
            if after_step is not None:
                after_step()
    assert any(not torch.equal(a, b) for a, b in zip(before, loss_module.parameters(), strict=True))


def check_logging_reads(data, env):
    """What the scripts' ``log_training`` reads of a batch: the episode reward where the episode ended."""
    reward = data.get(("next", "agents", "reward")).mean(-2)  # [B, T, 1]
    done = data.get(("next", "done"))
    assert done.shape == reward.shape  # a root flag: the scripts index the agents' mean with it
    episode_reward = data.get(("next", "agents", "episode_reward")).mean(-2)[done]
    assert episode_reward.numel() == N_ENVS  # one whole episode per env per iteration
    summed = data.get(("next", "agents", "reward")).sum(1).mean(-2)  # the episode's sum per env
    torch.testing.assert_close(episode_reward, summed.reshape(-1))
    expanded = data.get(("next", "agents", "done"))
    assert expanded.shape == data.get(("next", env.reward_key)).shape
    assert torch.equal(expanded[..., 0, :], done)


def rendering_callback(env, td):
    env.frames.append(env.render(mode="rgb_array", agent_index_focus=None))


def check_evaluation(env_test, policy, max_steps):
    """The scripts' evaluation: a deterministic rollout rendering each step, each trajectory cut at
    its first done."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        env_test.frames = []
        rollouts = env_test.rollout(
            max_steps=max_steps, policy=policy, callback=rendering_callback, break_when_any_done=False
        )
    assert len(env_test.frames) == max_steps - 1  # TorchRL calls back after every step but the last
    assert env_test.frames[0].dtype.name == "uint8" and env_test.frames[0].shape[-1] == 3
    for r in rollouts.unbind(0):
        next_done = r.get(("next", "done")).sum(
            tuple(range(r.batch_dims, r.get(("next", "done")).ndim)), dtype=torch.bool
        )
        first = next_done.nonzero(as_tuple=True)[0][0]
        assert first == max_steps - 1  # the episode truncates at max_steps, not before
        assert torch.isfinite(r[: first + 1].get(("next", "agents", "reward")).sum(0).mean())


@pytest.mark.parametrize("centralised_critic", [True, False], ids=["maddpg", "iddpg"])
def test_maddpg_iddpg_script(centralised_critic):
    torch.manual_seed(0)
    env, env_test, max_steps = make_envs()
    check_env_specs(env)
    obs_dim, act_dim, n_agents = sizes(env)
    action_space = env.full_action_spec_unbatched[("agents", "action")].space
    actor_net = MultiAgentMLP(
        obs_dim,
        act_dim,
        n_agents,
        centralised=False,
        share_params=False,
        depth=2,
        num_cells=32,
        activation_class=nn.Tanh,
    )
    policy = ProbabilisticActor(
        module=TensorDictModule(actor_net, in_keys=[("agents", "observation")], out_keys=[("agents", "param")]),
        spec=env.full_action_spec_unbatched,
        in_keys=[("agents", "param")],
        out_keys=[env.action_key],
        distribution_class=TanhDelta,
        distribution_kwargs={"low": action_space.low, "high": action_space.high},
        return_log_prob=False,
    )
    explore = AdditiveGaussianModule(
        spec=env.full_action_spec_unbatched, annealing_num_steps=N_ENVS * max_steps // 2, action_key=env.action_key
    )
    critic_net = MultiAgentMLP(
        obs_dim + act_dim,
        1,
        n_agents,
        centralised=centralised_critic,
        share_params=False,
        depth=2,
        num_cells=32,
        activation_class=nn.Tanh,
    )
    value = ValueOperator(
        critic_net, in_keys=[("agents", "observation"), env.action_key], out_keys=[("agents", "state_action_value")]
    )
    collector, buffer, frames_per_batch = make_collector(env, TensorDictSequential(policy, explore), max_steps)
    loss_module = DDPGLoss(actor_network=policy, value_network=value, delay_value=True)
    loss_module.set_keys(
        state_action_value=("agents", "state_action_value"),
        reward=env.reward_key,
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    loss_module.make_value_estimator(ValueEstimators.TD0, gamma=0.9)
    target_updater = SoftUpdate(loss_module, eps=1 - 0.005)
    iterations = 0
    for data in collector:
        buffer.extend(data.reshape(-1))
        train_epochs(loss_module, buffer, frames_per_batch, ("loss_actor", "loss_value"), target_updater.step)
        explore.step(frames=data.numel())
        collector.update_policy_weights_()
        check_logging_reads(data, env)
        iterations += 1
    collector.shutdown()
    assert iterations == 1
    check_evaluation(env_test, policy, max_steps)


@pytest.mark.parametrize("centralised_critic", [True, False], ids=["mappo", "ippo"])
def test_mappo_ippo_script(centralised_critic):
    torch.manual_seed(0)
    env, env_test, max_steps = make_envs()
    obs_dim, act_dim, n_agents = sizes(env)
    action_space = env.full_action_spec_unbatched[("agents", "action")].space
    actor_net = nn.Sequential(
        MultiAgentMLP(
            obs_dim,
            2 * act_dim,
            n_agents,
            centralised=False,
            share_params=True,
            depth=2,
            num_cells=32,
            activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    policy = ProbabilisticActor(
        module=TensorDictModule(
            actor_net, in_keys=[("agents", "observation")], out_keys=[("agents", "loc"), ("agents", "scale")]
        ),
        spec=env.full_action_spec_unbatched,
        in_keys=[("agents", "loc"), ("agents", "scale")],
        out_keys=[env.action_key],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_space.low, "high": action_space.high},
        return_log_prob=True,
    )
    critic_net = MultiAgentMLP(
        obs_dim,
        1,
        n_agents,
        centralised=centralised_critic,
        share_params=True,
        depth=2,
        num_cells=32,
        activation_class=nn.Tanh,
    )
    value_module = ValueOperator(module=critic_net, in_keys=[("agents", "observation")])
    collector, buffer, frames_per_batch = make_collector(env, policy, max_steps)
    loss_module = ClipPPOLoss(
        actor_network=policy,
        critic_network=value_module,
        clip_epsilon=0.2,
        entropy_coeff=0.0,
        normalize_advantage=False,
    )
    loss_module.set_keys(
        reward=env.reward_key, action=env.action_key, done=("agents", "done"), terminated=("agents", "terminated")
    )
    loss_module.make_value_estimator(ValueEstimators.GAE, gamma=0.9, lmbda=0.9)
    for data in collector:
        with torch.no_grad():
            loss_module.value_estimator(
                data,
                params=loss_module.critic_network_params,
                target_params=loss_module.target_critic_network_params,
            )
        assert data["advantage"].shape == data["next", env.reward_key].shape  # per agent and step
        assert torch.isfinite(data["advantage"]).all()
        buffer.extend(data.reshape(-1))
        train_epochs(loss_module, buffer, frames_per_batch, ("loss_objective", "loss_critic", "loss_entropy"))
        collector.update_policy_weights_()
        check_logging_reads(data, env)
    collector.shutdown()
    check_evaluation(env_test, policy, max_steps)
