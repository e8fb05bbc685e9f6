"""The env under TorchRL's own multi-agent scripts, step by step, with nothing but the env swapped in.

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
the video logging was cut there (it needs ``torchcodec``, not a dependency).
"""

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import NormalParamExtractor
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import RewardSum, Transform, TransformedEnv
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

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv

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
