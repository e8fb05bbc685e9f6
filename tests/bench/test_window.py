"""``uavvlc.bench.window``: a window's backward reaches the actor, and its graph's bytes grow in
proportion to its decisions (what the bench's "largest h in the budget" column assumes)."""

import torch

from uavvlc.bench.window import Window


def test_the_window_backpropagates_into_every_actor_weight():
    window = Window(envs=2, horizon=3)
    window.run()
    grads = [p.grad for p in window.actor.parameters()]
    assert all(g is not None and bool(torch.isfinite(g).all()) for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0


def test_the_graph_grows_by_the_same_bytes_per_decision_and_per_scenario():
    """Affine in each (the first decision adds fewer bytes: it starts from an untracked state; the
    actor's weights are there once): what the bench's "largest h in the budget" column assumes."""
    size = {key: Window(*key).saved_bytes() for key in [(2, 2), (2, 4), (2, 6), (4, 4), (6, 4)]}
    per_decision = size[2, 6] - size[2, 4], size[2, 4] - size[2, 2]
    per_scenarios = size[6, 4] - size[4, 4], size[4, 4] - size[2, 4]
    for larger, smaller in (per_decision, per_scenarios):
        assert smaller > 0 and 0.95 < larger / smaller < 1.05
