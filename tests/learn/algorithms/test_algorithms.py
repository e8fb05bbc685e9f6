"""The algorithm families behind one seam (``uavvlc/learn/algorithms/__init__.py``, ``make_algorithm``):
the SAC and PPO families end to end under partial control and the designs, each run ending beside
its references; the collection policy follows the trained actor's updates."""

import pytest
import torch

from runs import LOSS_COLUMN, NEW, PPO_TINY, collected, compose_run, ends_beside_the_references, loop_for
from uavvlc.train import train


@pytest.mark.parametrize(
    "algo,extra",
    [
        ("masac", ["control.allocation=heuristic", "train.n_step=3"]),
        ("isac", ["control.motion=heuristic", "design.relative_features=true"]),
        ("mappo", [*PPO_TINY, "control.allocation=heuristic", "design.waypoint=users"]),
        ("ippo", [*PPO_TINY, "scenario=L1"]),
    ],
    ids=["masac-allocation-nstep", "isac-motion-relative", "mappo-allocation-waypoint", "ippo-L1"],
)
def test_the_new_algorithms_end_to_end_under_partial_control_and_designs(tmp_path, algo, extra):
    summary = train(compose_run(f"algo={algo}", *extra), tmp_path)
    ends_beside_the_references(summary, tmp_path, LOSS_COLUMN["sac" if "sac" in algo else "ppo"])


@pytest.mark.parametrize("algo", ["masac", "mappo"])
def test_the_collector_samples_from_the_trained_actor(algo):
    """The collection policy, taken once (as the loop's collector takes it), follows the actor's
    updates: after an update its distribution is the updated actor's."""
    loop, algorithm, env, _ = loop_for(f"algo={algo}", *NEW[algo])
    policy = algorithm.collection_policy()
    td = env.reset()
    with torch.no_grad():
        before = policy(td.clone()).get(("agents", "loc"))
    for frame in collected(algorithm, env, steps=20).split(10, dim=1):
        loop.store(frame)
    loop.update(1 if algo == "masac" else loop.due_updates(None, 0))
    with torch.no_grad():
        collecting = policy(td.clone()).get(("agents", "loc"))
        trained = algorithm.actor(td.clone()).get(("agents", "loc"))
    assert not torch.equal(collecting, before)
    torch.testing.assert_close(collecting, trained)
