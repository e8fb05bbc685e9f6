"""Soft target updates (``uavvlc/learn/algorithms/soft_update.py``): a lerp by tau toward the online networks."""

import torch

from ddpg_losses import batch_and_loss, perturb_targets


def test_soft_target_update_is_a_lerp_by_tau():
    _, loss = batch_and_loss("maddpg")
    perturb_targets(loss)
    from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate

    online = [p for net in loss.online_networks().values() for p in net.parameters()]
    before = [p.clone() for net in loss.target_networks().values() for p in net.parameters()]
    SoftTargetUpdate(loss, tau=0.25).step()
    after = [p for net in loss.target_networks().values() for p in net.parameters()]
    assert len(after) == len(online) > 0
    for b, a, o in zip(before, after, online, strict=True):
        torch.testing.assert_close(a, 0.75 * b + 0.25 * o)
