"""The project's loss against TorchRL's own on the same batch and weights (issue 18: no sign, key or
target bug of its own).

With ``dec_maddpg`` (a decentralized critic per UAV, no global critic, no policy delay in the
loss) the project's loss is TorchRL's ``DDPGLoss`` applied to every agent: the same critic loss
``(Q(o, a) - (r + gamma (1 - d) Q'(o', pi'(o'))))^2`` and actor loss ``-Q(o, pi(o))``. TorchRL's
loss is built over the project's own TensorDictModules (``loss.actor_network``,
``loss.local_critic``), so both read the same weights; its target copies are made at its
construction, as the project's are. For ``maddpg`` (centralized critics) the critic loss is
compared (TorchRL's actor loss feeds every agent's policy action to each critic; MADDPG's, the
project's, the batch's actions for the other agents). The twin global critics' TD3 target is
compared with TorchRL's ``TD3Loss`` value loss with the smoothing noise off.
"""

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.objectives import DDPGLoss, TD3Loss, ValueEstimators

from helpers import make_env, transitions
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option
from uavvlc.learn.config import TrainConfig
from uavvlc.learn.networks.ddpg import ACTION, LOCAL_Q, OBS

HP = TrainConfig(actor_hidden=[16, 16], local_critic_hidden=[16, 16], global_critic_hidden=[16], gamma=0.9)


def project_and_batch(algo: str, num_uavs: int):
    torch.manual_seed(0)
    env = make_env(4, num_uavs=num_uavs, num_users=2, decisions_per_frame=2, frames_per_episode=2)
    loss = build_loss(env, load_group_option("algo", algo, DdpgConfig), HP)
    batch = transitions(env, 6).select(*loss.in_keys)  # crosses an episode's end: done matters
    batch["next", "agents", "reward"] = torch.randn_like(batch["next", "agents", "reward"])
    assert batch["next", "agents", "done"].any()
    return loss, batch


def torchrl_ddpg(loss) -> DDPGLoss:
    reference = DDPGLoss(actor_network=loss.actor_network, value_network=loss.local_critic, delay_value=True)
    reference.set_keys(
        state_action_value=LOCAL_Q,
        reward=("agents", "reward"),
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    reference.make_value_estimator(ValueEstimators.TD0, gamma=HP.gamma)
    return reference


def grads(value, params):
    return torch.autograd.grad(value, params, allow_unused=True)


@pytest.mark.parametrize("num_uavs", [1, 3])
def test_dec_maddpg_is_torchrls_ddpg_loss_per_agent(num_uavs):
    loss, batch = project_and_batch("dec_maddpg", num_uavs)
    reference = torchrl_ddpg(loss)
    ours = loss(batch.clone())
    theirs = reference(batch.clone())
    torch.testing.assert_close(ours["loss_local_critic"], theirs["loss_value"])
    torch.testing.assert_close(ours["loss_actor"], theirs["loss_actor"])
    actor_params, critic_params = loss.actor_parameters(), loss.critic_parameters()
    for mine, other in zip(
        grads(ours["loss_actor"], actor_params), grads(theirs["loss_actor"], actor_params), strict=True
    ):
        torch.testing.assert_close(mine, other)
    for mine, other in zip(
        grads(ours["loss_local_critic"], critic_params), grads(theirs["loss_value"], critic_params), strict=True
    ):
        torch.testing.assert_close(mine, other)


def test_dec_maddpg_matches_torchrl_with_target_networks_moved_apart():
    loss, batch = project_and_batch("dec_maddpg", 1)
    reference = torchrl_ddpg(loss)
    with torch.no_grad():  # the same perturbation of both losses' target copies
        for net in loss.target_networks().values():
            for param in net.parameters():
                param.add_(0.3 * torch.randn_like(param))
        ours_target = dict(loss.target_networks()["actor"].named_parameters())
        ours_value = dict(loss.target_networks()["local_critic"].named_parameters())
        copied = 0
        for params, ours in ((reference.target_actor_network_params, ours_target),
                             (reference.target_value_network_params, ours_value)):  # fmt: skip
            for key, value in params.items(True, True):
                if _net_key(key) in ours:  # the weights (TanhModule's bounds are buffers, not moved)
                    value.copy_(ours[_net_key(key)])
                    copied += 1
        assert copied == len(ours_target) + len(ours_value)
    torch.testing.assert_close(loss(batch.clone())["loss_local_critic"], reference(batch.clone())["loss_value"])


def _net_key(key) -> str:
    """A TorchRL parameter key of the wrapped module (``("module", "0", "module", "net", "weight0")``
    or ``("module", "net", "weight0")``) as a ``named_parameters`` name of the bare network."""
    parts = [p for p in key if p not in ("module", "0")]
    return ".".join(parts)


def test_maddpg_critic_loss_is_torchrls():
    loss, batch = project_and_batch("maddpg", 3)
    reference = torchrl_ddpg(loss)
    torch.testing.assert_close(
        loss.critic_loss(batch.clone())["loss_local_critic"], reference(batch.clone())["loss_value"]
    )


def test_global_critics_target_is_torchrls_td3_without_smoothing_noise():
    loss, batch = project_and_batch("modified", 3)
    loss.algo.target_noise = 0.0
    twins = loss.global_critic.module  # TwinJointValue: [..., F, 2], twin k in channel k

    class FirstTwin(torch.nn.Module):  # member 0 of the stacked twins: the critic TD3Loss copies
        def __init__(self):
            super().__init__()
            self.twins = twins

        def forward(self, obs, action):
            return self.twins(obs, action)[..., :1]

    critic = TensorDictModule(FirstTwin(), in_keys=[OBS, ACTION], out_keys=[("agents", "state_action_value")])
    reference = TD3Loss(
        actor_network=loss.actor_network,
        qvalue_network=critic,
        action_spec=None,
        bounds=(-1.0, 1.0),
        num_qvalue_nets=2,
        policy_noise=0.0,
        noise_clip=0.0,
        delay_actor=True,
        delay_qvalue=True,
    )
    # TD3Loss initializes its twin copies afresh: give its twin k our target twin k's weights
    ours = dict(loss.target_networks()["global_critic"].net.named_parameters())
    with torch.no_grad():
        for key, value in reference.target_qvalue_network_params.items(True, True):
            for k in (0, 1):
                value[k][0].copy_(ours[key[-1]][k])
    assert not torch.equal(ours["weight0"][0], ours["weight0"][1])
    reference.set_keys(
        action=ACTION,
        state_action_value=("agents", "state_action_value"),
        reward="global_reward",
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    reference.make_value_estimator(ValueEstimators.TD0, gamma=HP.gamma)
    data = batch.clone()  # TD3Loss reads a reward per agent: the global one, repeated
    data["next", "global_reward"] = data["next", "global_reward"].unsqueeze(-2).expand(-1, 3, 1)
    _, meta = reference.value_loss(data)
    mine = loss.critic_targets(batch.clone())["global"]  # [n, 1]
    theirs = meta["target_value"].reshape(mine.shape[0], 3)  # the same value for every agent
    torch.testing.assert_close(theirs, mine.expand(-1, 3))
