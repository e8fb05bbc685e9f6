"""PPO's wiring (``uavvlc/learn/algorithms/ppo.py``), checked against what its loss must compute, so
that a planted wiring bug fails here: GAE equals a scalar reference of the advantages (a sign, a
reward or done key, the lambda fail); at a round's first minibatch the clipped objective is minus
the mean advantage (the stored log-probabilities are the collecting policy's: a stale collection
policy, a wrong log-prob key fail)."""

import torch

from runs import PPO_TINY, algorithm_for, collected
from uavvlc.learn.networks.probabilistic import ACTION_LOG_PROB, STATE_VALUE

ADVANTAGE, VALUE_TARGET = ("agents", "advantage"), ("agents", "value_target")


def reference_gae(reward, value, next_value, done, terminated, gamma, lmbda):
    """Plain loops over ``[B, T, F]``: delta_t = r_t + gamma (1 - term_t) V(s_t+1) - V(s_t);
    A_t = delta_t + gamma lmbda (1 - done_t) A_t+1."""
    batch, steps, agents = reward.shape
    advantage = torch.zeros(batch, steps, agents, dtype=torch.float64)
    for b in range(batch):
        for f in range(agents):
            running = 0.0
            for t in reversed(range(steps)):
                delta = reward[b, t, f] + gamma * (1 - terminated[b, t, f]) * next_value[b, t, f] - value[b, t, f]
                running = delta + gamma * lmbda * (1 - done[b, t, f]) * running
                advantage[b, t, f] = running
    return advantage


def test_ppo_advantages_are_gae_of_the_agents_own_rewards():
    algorithm, env, run = algorithm_for("algo=ippo", *PPO_TINY, "train.gamma=0.9", "algo.lmbda=0.8")
    data = collected(algorithm, env, steps=12)
    done = data.get(("next", "agents", "done")).clone()
    done[:, 5] = True  # an episode's end inside the rollout
    data.set(("next", "agents", "done"), done)
    loss = algorithm.loss
    with torch.no_grad():
        algorithm.process_batch(data)  # the round's GAE
        critic = loss.critic_network
        value = critic(data.clone()).get(STATE_VALUE).squeeze(-1).double()
        next_value = critic(data.get("next").clone()).get(STATE_VALUE).squeeze(-1).double()
    squeeze = [data.get(("next", "agents", k)).squeeze(-1).double() for k in ("reward", "done", "terminated")]
    expected = reference_gae(squeeze[0], value, next_value, squeeze[1], squeeze[2], 0.9, 0.8)
    torch.testing.assert_close(data.get(ADVANTAGE).squeeze(-1).double(), expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(data.get(VALUE_TARGET).squeeze(-1).double(), expected + value, rtol=1e-5, atol=1e-5)


def test_ppo_objective_at_a_rounds_start_is_minus_the_mean_advantage():
    """Collected by the policy being trained, every importance ratio is 1 before the first step."""
    algorithm, env, _ = algorithm_for("algo=mappo", *PPO_TINY, "algo.entropy_coef=0")
    data = collected(algorithm, env, steps=6)
    loss = algorithm.loss
    algorithm.process_batch(data)
    batch = data.reshape(-1)
    out = loss(batch.clone())
    torch.testing.assert_close(out["loss_objective"], -batch.get(ADVANTAGE).mean().reshape(1), rtol=1e-5, atol=1e-6)
    assert ACTION_LOG_PROB in batch.keys(True, True)
