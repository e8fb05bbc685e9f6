"""The env under a training loop written as TorchRL's multi-agent scripts are.

A stand-in, in CI, for ``sota-implementations/multiagent/maddpg_iddpg.py`` run with nothing but
the env swapped in: stock ``MultiAgentMLP`` networks, a ``TanhDelta`` actor, ``DDPGLoss`` with
``set_keys(reward=env.reward_key, done=("agents", "done"), ...)``, ``RewardSum`` on
``env.reward_key``, a ``Collector``, a ``TensorDictReplayBuffer``, ``SoftUpdate``, and an
evaluation rollout that renders every step (the script's ``rendering_callback``). Everything it
reads of the env comes from the env: ``env.n_agents``, ``env.action_key``, ``env.reward_key``,
the specs.
"""

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import AdditiveGaussianModule, MultiAgentMLP, ProbabilisticActor, TanhDelta, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv

MAX_STEPS, FRAMES_PER_BATCH, ITERS, MINIBATCH = 10, 40, 3, 16


def make_env(num_envs):  # the only line the script changes: how the env is built
    scenario = ScenarioConfig(decisions_per_frame=5, frames_per_episode=MAX_STEPS // 5)
    return UavVlcEnv(scenario, batch_size=num_envs, seed=0)


def rendering_callback(env, td):
    env.frames.append(env.render(mode="rgb_array", agent_index_focus=None))


def test_maddpg_script_runs_against_the_env():
    torch.manual_seed(0)
    env = make_env(FRAMES_PER_BATCH // MAX_STEPS)
    assert env.reward_key == ("agents", "reward") and env.max_steps == MAX_STEPS
    env = TransformedEnv(env, RewardSum(in_keys=[env.reward_key], out_keys=[("agents", "episode_reward")]))
    check_env_specs(env)
    env_test = make_env(2)
    action_spec = env.full_action_spec_unbatched[env.action_key]
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    actor_net = MultiAgentMLP(
        obs_dim, action_spec.shape[-1], env.n_agents, centralised=False, share_params=False, depth=2, num_cells=32
    )
    policy = ProbabilisticActor(
        module=TensorDictModule(actor_net, in_keys=[("agents", "observation")], out_keys=[("agents", "param")]),
        spec=env.full_action_spec_unbatched,
        in_keys=[("agents", "param")],
        out_keys=[env.action_key],
        distribution_class=TanhDelta,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=False,
    )
    explore = AdditiveGaussianModule(
        spec=env.full_action_spec_unbatched, annealing_num_steps=100, action_key=env.action_key
    )
    critic_net = MultiAgentMLP(
        obs_dim + action_spec.shape[-1], 1, env.n_agents, centralised=True, share_params=False, depth=2, num_cells=32
    )
    value = ValueOperator(
        critic_net, in_keys=[("agents", "observation"), env.action_key], out_keys=[("agents", "state_action_value")]
    )
    collector = Collector(
        env,
        TensorDictSequential(policy, explore),
        frames_per_batch=FRAMES_PER_BATCH,
        total_frames=FRAMES_PER_BATCH * ITERS,
    )
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(FRAMES_PER_BATCH), sampler=SamplerWithoutReplacement(), batch_size=MINIBATCH
    )
    loss_module = DDPGLoss(actor_network=policy, value_network=value, delay_value=True)
    loss_module.set_keys(
        state_action_value=("agents", "state_action_value"),
        reward=env.reward_key,
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    loss_module.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    updater = SoftUpdate(loss_module, eps=0.99)
    optim = torch.optim.Adam(loss_module.parameters(), 1e-3)
    before = [p.clone() for p in loss_module.parameters()]
    for data in collector:
        buffer.extend(data.reshape(-1))
        for _ in range(FRAMES_PER_BATCH // MINIBATCH):
            losses = loss_module(buffer.sample())
            (losses["loss_actor"] + losses["loss_value"]).backward()
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), 1.0)
            optim.step()
            optim.zero_grad()
            updater.step()
        assert torch.isfinite(losses["loss_value"]) and torch.isfinite(losses["loss_actor"])
        explore.step(frames=data.numel())
        collector.update_policy_weights_()
    collector.shutdown()
    assert data["next", "agents", "episode_reward"].shape == data["next", "agents", "reward"].shape
    assert any(not torch.equal(a, b) for a, b in zip(before, loss_module.parameters(), strict=True))
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        env_test.frames = []
        rollouts = env_test.rollout(MAX_STEPS, policy=policy, callback=rendering_callback, break_when_any_done=False)
    assert rollouts.shape == (2, MAX_STEPS) and len(env_test.frames) == MAX_STEPS - 1  # TorchRL: not after the last
    assert env_test.frames[0].shape[-1] == 3 and env_test.frames[0].dtype.name == "uint8"
    assert rollouts["next", "agents", "info", "rate"].shape == (2, MAX_STEPS, env_test.n_agents, 1)
