"""The off-policy loop (``uavvlc/learn/run/off_policy.py``): the heuristic's demonstrations, collected
before the first frame, go into the replay as the heuristic acted."""

import torch

from runs import loop_for
from uavvlc.learn.designs.env import make_env


def test_sac_takes_the_heuristics_demonstrations_into_its_replay():
    from uavvlc.learn.designs.demonstrations import Demonstrator

    loop, algorithm, env, run = loop_for("algo=isac", "design.demonstrations=40", "design.demonstration_noise=0")
    loop.collect_demonstrations()
    assert len(loop.replay) == 40  # 4 scenarios x 10 decisions
    first = loop.replay.buffers[0].storage[:40].reshape(4, 10)[:, 0]  # each scenario's first decision
    fresh = make_env(run, 4, seed=0)  # the same scenarios from their reset
    expected = Demonstrator(fresh, algorithm.split, run.design).action(fresh.reset())
    torch.testing.assert_close(first.get(("agents", "action")), expected.to(torch.float32))
