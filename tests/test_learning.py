"""The loss module's four configurations: gradients, targets, critic inputs, policy delay."""

import pytest
import torch

from helpers import ddpg_updater, make_env, transitions
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option
from uavvlc.learn.config import TrainConfig
from uavvlc.learn.networks.ddpg import ACTION, OBS

SMALL = TrainConfig(actor_hidden=[32], local_critic_hidden=[32], global_critic_hidden=[32, 16])


def batch_and_loss(algo="modified", n=32, seed=0, **train):
    torch.manual_seed(seed)
    env = make_env(4, num_uavs=3, num_users=4)
    data = transitions(env, n // 4)
    hp = TrainConfig(**{**SMALL.__dict__, **train})
    return data, build_loss(env, load_group_option("algo", algo, DdpgConfig), hp)


def actor_weight(loss):
    """The first layer's stacked weight ``[F, obs, hidden]`` of the per-agent actors."""
    return loss.online_networks()["actor"].net.weight0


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
    for silenced in ("local", "global"):
        last_weight = loss.online_networks()[f"{silenced}_critic"].net.layers()[-1][0]
        saved = last_weight.data.clone()
        last_weight.data.zero_()
        terms = loss.actor_objective(batch)
        other = "global" if silenced == "local" else "local"
        assert (agent_grad_norms(loss, terms[silenced].sum()) == 0).all()
        assert (agent_grad_norms(loss, terms[other].sum()) > 0).all()
        last_weight.data.copy_(saved)


@pytest.mark.parametrize("algo", ["modified", "maddpg", "dec_maddpg"])
def test_no_gradient_from_other_agents_actor_losses(algo):
    batch, loss = batch_and_loss(algo)
    total = sum(loss.actor_objective(batch).values())  # [F, n, 1]
    for agent in range(3):
        norms = agent_grad_norms(loss, total[agent].sum())
        assert norms[agent] > 0
        assert torch.all(norms[torch.arange(3) != agent] == 0), (agent, norms)


def test_actor_loss_does_not_train_the_critics():
    batch, loss = batch_and_loss("modified")
    loss.actor_loss(batch)["loss_actor"].backward()
    for param in loss.critic_parameters():
        assert param.grad is None
    assert all(param.grad is not None for param in loss.actor_parameters())


def perturb_targets(loss, scale=0.3):
    """Make every target network differ from its online network."""
    with torch.no_grad():
        for net in loss.target_networks().values():
            for param in net.parameters():
                param.add_(scale * torch.randn_like(param))


def test_global_target_is_r_g_plus_gamma_min_of_twin_targets():
    batch, loss = batch_and_loss("modified")
    loss.algo.target_noise = 0.0  # no smoothing noise: the target is then deterministic
    perturb_targets(loss)
    targets = loss.critic_targets(batch)
    # the same numbers through the target modules' own forward (batch-first, the TensorDict path)
    target_nets = loss.target_networks()
    next_obs = batch["next", *OBS]
    next_action = target_nets["actor"](next_obs).tanh()  # [n, F, A]
    twins = target_nets["global_critic"](next_obs, next_action)[:, 0]  # [n, 2]
    expected = batch["next", "global_reward"] + 0.99 * twins.min(-1, keepdim=True).values
    torch.testing.assert_close(targets["global"], expected)
    assert not torch.allclose(twins[:, 0], twins[:, 1])
    online_action = loss.online_networks()["actor"](next_obs).tanh()
    assert not torch.allclose(online_action, next_action)  # the targets use the target actor


@pytest.mark.parametrize("algo", ["modified", "maddpg", "dec_maddpg", "ddpg"])
def test_local_target_is_r_plus_gamma_target_q_of_target_action(algo):
    batch, loss = batch_and_loss(algo)
    perturb_targets(loss)
    target_nets = loss.target_networks()
    next_obs = batch["next", *OBS]
    next_action = target_nets["actor"](next_obs).tanh()
    next_q = target_nets["local_critic"](next_obs, next_action)  # [n, F, 1]
    reward = batch["next", "agents", "reward"]
    if algo == "ddpg":
        reward = reward.sum(-2, keepdim=True).expand_as(reward)
    torch.testing.assert_close(loss.critic_targets(batch)["local"], reward + 0.99 * next_q)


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
    base = loss.local_value(obs, action.transpose(0, 1))  # [F, n, 1]
    obs2, action2 = obs.clone(), action.clone()
    obs2[:, 1] += 1.0
    action2[:, 1] = -action2[:, 1]
    moved = loss.local_value(obs2, action2.transpose(0, 1))
    assert not torch.allclose(moved[1], base[1])
    for agent in (0, 2):
        assert torch.allclose(moved[agent], base[agent]) != sees_others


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


def twin_local_loss(algo="modified"):
    batch, loss = batch_and_loss(algo)
    algo_cfg = load_group_option("algo", algo, DdpgConfig)
    algo_cfg.twin_local_critic = True
    torch.manual_seed(1)
    env = make_env(4, num_uavs=3, num_users=4)
    return batch, build_loss(env, algo_cfg, SMALL)


@pytest.mark.parametrize("algo", ["modified", "maddpg", "ddpg"])
def test_twin_local_target_is_r_plus_gamma_min_of_smoothed_twin_targets(algo):
    batch, loss = twin_local_loss(algo)
    perturb_targets(loss)
    target_nets = loss.target_networks()
    next_obs = batch["next", *OBS]
    next_action = target_nets["actor"](next_obs).tanh()  # [n, F, A]
    torch.manual_seed(7)
    targets = loss.critic_targets(batch)
    torch.manual_seed(7)  # the same smoothing noise: clip(N(0, 0.2), -0.5, 0.5), drawn member-first
    noise = (torch.randn_like(next_action.transpose(0, 1)) * 0.2).clamp(-0.5, 0.5).transpose(0, 1)
    smoothed = (next_action + noise).clamp(-1.0, 1.0)
    q1 = target_nets["local_critic"](next_obs, smoothed)
    q2 = target_nets["local_critic_twin"](next_obs, smoothed)
    assert not torch.allclose(q1, q2)  # independently initialized twins
    reward = batch["next", "agents", "reward"]
    if algo == "ddpg":
        reward = reward.sum(-2, keepdim=True).expand_as(reward)
    torch.testing.assert_close(targets["local"], reward + 0.99 * torch.minimum(q1, q2))


def test_both_local_twins_regress_and_only_the_first_drives_the_actor():
    batch, loss = twin_local_loss("modified")
    perturb_targets(loss)
    torch.manual_seed(3)
    out = loss.critic_loss(batch)
    torch.manual_seed(3)
    y = loss.critic_targets(batch)["local"].transpose(0, 1)
    obs, action = batch[OBS], batch[ACTION].transpose(0, 1)
    expected = (loss.local_value(obs, action) - y).pow(2).mean() + (loss.local_value(obs, action, twin=True) - y).pow(
        2
    ).mean()
    torch.testing.assert_close(out["loss_local_critic"], expected)
    twin_weight = loss.online_networks()["local_critic_twin"].net.weight0
    assert any(p is twin_weight for p in loss.critic_parameters())  # the critics' optimizer steps it
    saved = twin_weight.data.clone()
    twin_weight.data.zero_()  # the actor's objective does not read the twin: zeroing it changes nothing
    before = loss.actor_objective(batch)["local"]
    twin_weight.data.copy_(saved)
    torch.testing.assert_close(loss.actor_objective(batch)["local"], before)


def test_saturation_penalty_adds_c_mean_square_of_the_pre_tanh_outputs():
    batch, plain = batch_and_loss("modified")
    _, penalized = batch_and_loss("modified", actor_saturation_penalty=0.25)
    penalized.load_state_dict(plain.state_dict())
    pre_tanh = plain.online_networks()["actor"].forward_member_first(batch[OBS])  # [F, n, A]
    expected = plain.actor_loss(batch)["loss_actor"] + 0.25 * pre_tanh.pow(2).mean()
    torch.testing.assert_close(penalized.actor_loss(batch)["loss_actor"], expected)
    # with the critics silenced, the penalty's gradient step shrinks every pre-tanh output
    for name, net in penalized.online_networks().items():
        if name != "actor":
            net.net.layers()[-1][0].data.zero_()
            net.net.layers()[-1][1].data.zero_()
    penalized.actor_loss(batch)["loss_actor"].backward()
    with torch.no_grad():
        for param in penalized.actor_parameters():
            param -= 1e-3 * param.grad
    after = penalized.online_networks()["actor"].forward_member_first(batch[OBS])
    assert after.pow(2).mean() < pre_tanh.pow(2).mean()
