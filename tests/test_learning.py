"""The loss module's four configurations: gradients, targets, critic inputs, policy delay."""

import dataclasses

import pytest
import torch
from torchrl.objectives import SoftUpdate

from helpers import make_env
from uavvlc.learn.config import AlgoConfig, TrainConfig
from uavvlc.learn.models import ACTION, OBS
from uavvlc.train import build_loss

ALGOS = {
    "modified": AlgoConfig(),
    "maddpg": AlgoConfig(name="maddpg", critic="centralized", twin_global_critic=False, policy_delay=1),
    "dec_maddpg": AlgoConfig(name="dec_maddpg", critic="decentralized", twin_global_critic=False, policy_delay=1),
    "ddpg": AlgoConfig(name="ddpg", critic="joint", twin_global_critic=False, policy_delay=1),
}
SMALL = TrainConfig(actor_hidden=[32], local_critic_hidden=[32], global_critic_hidden=[32, 16])


def batch_and_loss(algo="modified", n=32, seed=0, **train):
    torch.manual_seed(seed)
    env = make_env(4, num_uavs=3, num_users=4)
    data = env.rollout(n // 4).reshape(-1)
    hp = TrainConfig(**{**SMALL.__dict__, **train})
    return data, build_loss(env, dataclasses.replace(ALGOS[algo]), hp)


def actor_weight(loss):
    """The first layer's stacked weight ``[F, hidden, obs]`` of the per-agent actors."""
    return loss.actor_network_params["module", "0", "module", "params", "0", "weight"]


def agent_grad_norms(loss, value):
    params = actor_weight(loss)
    (grad,) = torch.autograd.grad(value, [params], retain_graph=True, allow_unused=True)
    return torch.zeros(params.shape[0]) if grad is None else grad.flatten(1).norm(dim=1)


def test_modified_actor_gets_gradient_from_both_critics_separately():
    batch, loss = batch_and_loss("modified")
    terms = loss.actor_objective(batch)
    local_norms = agent_grad_norms(loss, terms["local"].sum())
    global_norms = agent_grad_norms(loss, terms["global"].sum())
    assert (local_norms > 0).all() and (global_norms > 0).all()
    # silence one critic (zero its output layer): the actor still sees the other
    for params, silenced in (
        (loss.local_critic_params, "local"),
        (loss.global_critic_params, "global"),
    ):
        last = max(k for k in params.keys(True, True) if k[-1] == "weight")
        saved = params[last].data.clone()
        params[last].data.zero_()
        terms = loss.actor_objective(batch)
        other = "global" if silenced == "local" else "local"
        assert (agent_grad_norms(loss, terms[silenced].sum()) == 0).all()
        assert (agent_grad_norms(loss, terms[other].sum()) > 0).all()
        params[last].data.copy_(saved)


@pytest.mark.parametrize("algo", ["modified", "maddpg", "dec_maddpg"])
def test_no_gradient_from_other_agents_actor_losses(algo):
    batch, loss = batch_and_loss(algo)
    total = sum(loss.actor_objective(batch).values())  # [n, F, 1]
    for agent in range(3):
        norms = agent_grad_norms(loss, total[:, agent].sum())
        assert norms[agent] > 0
        assert torch.all(norms[torch.arange(3) != agent] == 0), (agent, norms)


def test_actor_loss_does_not_train_the_critics():
    batch, loss = batch_and_loss("modified")
    loss.actor_loss(batch)["loss_actor"].backward()
    for name, param in loss.named_parameters():
        if not name.startswith("actor_network_params"):
            assert param.grad is None or (param.grad == 0).all(), name


def test_global_target_is_r_g_plus_gamma_min_of_twin_targets():
    batch, loss = batch_and_loss("modified")
    loss.algo.target_noise = 0.0  # no smoothing noise: the target is then deterministic
    SoftUpdate(loss, tau=0.5)  # associates an updater; targets start as copies of the networks
    # make the targets differ from the networks and from each other
    with torch.no_grad():
        for value in loss.target_global_critic_params.values(True, True):
            value.add_(torch.randn_like(value) * 0.1)
    targets = loss.critic_targets(batch)
    next_obs = batch["next", *OBS]
    next_action = loss._actor(next_obs, loss.target_actor_network_params)
    twins = []
    for twin in range(2):
        with loss.target_global_critic_params[twin].to_module(loss.global_critic):
            td = batch["next"].select(OBS).clone().set(ACTION, next_action)
            twins.append(loss.global_critic(td)["agents", "global_q"])
    expected = batch["next", "global_reward"].unsqueeze(-1) + 0.99 * torch.minimum(twins[0], twins[1])
    torch.testing.assert_close(targets["global"], expected)
    assert not torch.allclose(twins[0], twins[1])


@pytest.mark.parametrize("algo", ["modified", "maddpg", "dec_maddpg", "ddpg"])
def test_local_target_uses_the_local_reward(algo):
    batch, loss = batch_and_loss(algo)
    reward = batch["next", "agents", "reward"]
    zeroed = batch.clone()
    zeroed["next", "agents", "reward"] = torch.zeros_like(reward)
    delta = loss.critic_targets(batch)["local"] - loss.critic_targets(zeroed)["local"]
    expected = reward.sum(-2, keepdim=True).expand_as(reward) if algo == "ddpg" else reward
    torch.testing.assert_close(delta, expected)
    # and the global reward does not enter the local target
    other = batch.clone()
    other["next", "global_reward"] = other["next", "global_reward"] + 5.0
    torch.testing.assert_close(loss.critic_targets(other)["local"], loss.critic_targets(batch)["local"])


@pytest.mark.parametrize("algo,sees_others", [("dec_maddpg", False), ("modified", False), ("maddpg", True)])
def test_which_inputs_the_per_agent_critics_see(algo, sees_others):
    batch, loss = batch_and_loss(algo)
    obs, action = batch[OBS], batch[ACTION]
    base = loss._local_q(obs, action, loss.local_critic_params)
    obs2, action2 = obs.clone(), action.clone()
    obs2[:, 1] += 1.0
    action2[:, 1] = -action2[:, 1]
    moved = loss._local_q(obs2, action2, loss.local_critic_params)
    assert not torch.allclose(moved[:, 1], base[:, 1])
    for agent in (0, 2):
        assert torch.allclose(moved[:, agent], base[:, agent]) != sees_others


def test_policy_delay_actors_and_targets_change_only_every_d_updates():
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from uavvlc.train import BUFFER_KEYS, update

    batch, loss = batch_and_loss("modified")
    updater = SoftUpdate(loss, tau=0.1)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=16)
    buffer.extend(batch.select(*BUFFER_KEYS))
    critic_params = [p for n, p in loss.named_parameters() if not n.startswith("actor_network_params")]
    actor_optim = torch.optim.Adam(list(loss.actor_network_params.values(True, True)), lr=1e-3)
    critic_optim = torch.optim.Adam(critic_params, lr=1e-3)
    state = {"updates": 0}
    for step in range(1, 7):
        actor_before = actor_weight(loss).detach().clone()
        target_before = loss.target_local_critic_params.clone()
        critic_before = critic_params[0].detach().clone()
        update(loss, buffer, critic_optim, actor_optim, updater, loss.algo, state, save=None)
        actor_changed = not torch.equal(actor_weight(loss), actor_before)
        target_changed = any(
            not torch.equal(a, b)
            for a, b in zip(
                loss.target_local_critic_params.values(True, True), target_before.values(True, True), strict=True
            )
        )
        assert not torch.equal(critic_params[0], critic_before)  # critics change every update
        assert actor_changed == (step % 2 == 0) and target_changed == (step % 2 == 0), step
