"""The on-policy loop (``uavvlc/learn/run/on_policy.py``): each rollout is used once, in
``algo.epochs`` passes of minibatches, and nothing is collected at random."""

from runs import PPO_TINY, collected, loop_for


def test_ppo_uses_each_rollout_once_and_collects_none_at_random():
    loop, algorithm, env, run = loop_for("algo=mappo", *PPO_TINY)
    assert loop.random_decisions == 0 and algorithm.algo.on_policy()
    frame = collected(algorithm, env, steps=run.scenario.decisions_per_frame)
    loop.store(frame)
    assert loop.due_updates(None, 0) is None  # half a rollout
    loop.store(frame)
    due = loop.due_updates(None, 0)
    assert due == 2 * 2  # epochs x (80 decisions / 40)
    _, done = loop.update(due)
    assert done == due == loop.updates and loop.rollout == []
