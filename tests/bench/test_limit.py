"""The benchmark's eager limit computes the same update as the project's, so their times compare.

The limit (``uavvlc/bench/limit.py``) is an independent plain-torch implementation of each
algorithm's targets, losses, optimizer steps and target updates. Started from the project's
weights, with the target networks made different from the online ones, both must give the same
losses and weights, update after update, on the same batches."""

import pytest
import torch

from helpers import ddpg_updater, make_env
from helpers import transitions as rollout_transitions
from uavvlc.bench.limit import EagerLimit, storage_from
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import family_algorithms, load_group_option
from uavvlc.learn.config import TrainConfig

PAPER_ALGORITHMS = family_algorithms("ddpg")  # the eager limit is the paper's family's update


HP = TrainConfig(actor_hidden=[16, 8], local_critic_hidden=[16], global_critic_hidden=[16, 8], batch_size=16)


def transitions(loss, env, steps=8):
    data = rollout_transitions(env, steps)
    data["next", "agents", "reward"] = torch.randn_like(data["next", "agents", "reward"])  # varied targets
    return data.select(*loss.in_keys)


@pytest.mark.parametrize("name", PAPER_ALGORITHMS)
def test_limit_matches_the_project_update(name):
    algo = load_group_option("algo", name, DdpgConfig)
    env = make_env(8, num_uavs=3, num_users=4)
    torch.manual_seed(0)
    loss = build_loss(env, algo, HP)
    with torch.no_grad():  # targets different from the online networks
        for net in loss.target_networks().values():
            for param in net.parameters():
                param.add_(0.3 * torch.randn_like(param))
    updater = ddpg_updater(loss, HP)
    limit = EagerLimit.from_loss(loss, HP)
    data = transitions(loss, env)
    storage = storage_from(data)
    for step in range(6):  # three actor steps for modified, six for the others
        index = torch.randint(len(data), (HP.batch_size,))
        torch.manual_seed(100 + step)  # the same smoothing noise
        ours = updater.step(data[index])
        torch.manual_seed(100 + step)
        theirs = limit.step({key: value[index] for key, value in storage.items()})
        assert set(theirs) == {key for key in ours.keys() if key.startswith("loss_")}
        for key, value in theirs.items():
            torch.testing.assert_close(ours[key], value, rtol=1e-5, atol=1e-6)
    for online, target, net in (
        ("actor", "actor", limit.actor),
        ("local_critic", "local_critic", limit.local),
        ("global_critic", "global_critic", limit.global_),
    ):
        if net is None:
            assert online not in loss.online_networks()
            continue
        ours = [p for pair in loss.online_networks()[online].net.layers() for p in pair]
        ours_target = [p for pair in loss.target_networks()[target].net.layers() for p in pair]
        theirs = [p for pair in zip(net.weights, net.biases, strict=True) for p in pair]
        theirs_target = [p for pair in zip(net.target_weights, net.target_biases, strict=True) for p in pair]
        for a, b in zip(ours + ours_target, theirs + theirs_target, strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
