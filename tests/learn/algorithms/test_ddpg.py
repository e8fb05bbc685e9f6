"""The paper's family's updates (``uavvlc/learn/algorithms/ddpg.py``, ``ddpg_stages``): with policy
delay d, the critics change at every update, the actors and the targets only every d-th."""

import torch

from ddpg_losses import SMALL, actor_weight, batch_and_loss
from helpers import ddpg_updater
from uavvlc.learn.config import TrainConfig


def test_policy_delay_actors_and_targets_change_only_every_d_updates():
    batch, loss = batch_and_loss("modified", tau=0.1)
    updater = ddpg_updater(loss, TrainConfig(**{**SMALL.__dict__, "tau": 0.1, "batch_size": 16}))
    critic_params = loss.critic_parameters()
    target_params = list(loss.target_networks()["local_critic"].parameters())
    for step in range(1, 7):
        actor_before = actor_weight(loss).detach().clone()
        target_before = [p.clone() for p in target_params]
        critic_before = critic_params[0].detach().clone()
        updater.step(batch[:16])
        actor_changed = not torch.equal(actor_weight(loss), actor_before)
        target_changed = any(not torch.equal(a, b) for a, b in zip(target_params, target_before, strict=True))
        assert not torch.equal(critic_params[0], critic_before)  # critics change every update
        assert actor_changed == (step % 2 == 0) and target_changed == (step % 2 == 0), step
