"""The loss module of the paper's family (``uavvlc/learn/algorithms/ddpg_loss.py``), in its four
configurations: gradients, targets, critic inputs, twin critics, the saturation penalty, n-step
bootstraps, partial control (the critics read the executed action), behaviour cloning and TD3+BC's
normalised weight (Fujimoto and Gu 2021, ``design.bc_alpha``: ``alpha / mean|Q|``); and the loss
against TorchRL's own on the same batch and weights (issue 18: no sign, key or target bug of its own).

With ``dec_maddpg`` (a decentralized critic per UAV, no global critic, no policy delay in the
loss) the project's loss is TorchRL's ``DDPGLoss`` applied to every agent: the same critic loss
``(Q(o, a) - (r + gamma (1 - d) Q'(o', pi'(o'))))^2`` and actor loss ``-Q(o, pi(o))``. TorchRL's
loss is built over the project's own TensorDictModules (``loss.actor_network``,
``loss.local_critic``), so both read the same weights; its target copies are made at its
construction, as the project's are. For ``maddpg`` (centralized critics) the critic loss is
compared (TorchRL's actor loss feeds every agent's policy action to each critic; MADDPG's, the
project's, the batch's actions for the other agents). The twin global critics' TD3 target is
compared with TorchRL's ``TD3Loss`` value loss with the smoothing noise off."""

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.objectives import DDPGLoss, TD3Loss, ValueEstimators

from ddpg_losses import SMALL, actor_weight, batch_and_loss, perturb_targets
from helpers import make_env, transitions
from runs import algorithm_for
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option
from uavvlc.learn.config import TrainConfig
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.designs.nstep import AGENT_STEPS, STEPS, NStepReturns
from uavvlc.learn.networks.ddpg import ACTION, LOCAL_Q, OBS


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


def test_loss_discounts_the_bootstrap_by_gamma_to_the_m():
    torch.manual_seed(0)
    env = make_env(4, num_uavs=2, num_users=2, decisions_per_frame=2, frames_per_episode=2)
    hp = TrainConfig(actor_hidden=[8], local_critic_hidden=[8], global_critic_hidden=[8], gamma=0.9, n_step=3)
    for algo in ("modified", "ddpg"):
        loss = build_loss(env, load_group_option("algo", algo, DdpgConfig), hp)
        loss.algo.target_noise = 0.0  # the global target deterministic
        data = transitions(env, 6).reshape(4, 6)
        batch = NStepReturns(3, 0.9)(data).reshape(-1).select(*loss.in_keys)
        targets = loss.critic_targets(batch)
        one_step = targets["local"]
        batch[AGENT_STEPS] = batch[AGENT_STEPS] + 1  # one step more: the bootstrap discounted once more
        if loss.has_global:
            batch[STEPS] = batch[STEPS] + 1
        longer = loss.critic_targets(batch)
        reward = loss._local_reward_source(batch).get(("next", "agents", "reward"))
        torch.testing.assert_close(longer["local"] - reward, 0.9 * (one_step - reward))
        if loss.has_global:
            torch.testing.assert_close(
                longer["global"] - batch["next", "global_reward"],
                0.9 * (targets["global"] - batch["next", "global_reward"]),
            )


def partial_batch(algo: str, motion: str, allocation: str):
    torch.manual_seed(0)
    split = ControlSplit(3, motion, allocation)
    env = with_control(make_env(4, num_uavs=2, num_users=3, decisions_per_frame=2, frames_per_episode=2), split)
    hp = TrainConfig(actor_hidden=[16], local_critic_hidden=[16], global_critic_hidden=[16])
    loss = build_loss(env, load_group_option("algo", algo, DdpgConfig), hp, split)
    data = AgentDone.from_env(env)(env.rollout(6, break_when_any_done=False)).reshape(-1)
    return loss, data.select(*loss.in_keys), split


@pytest.mark.parametrize("algo", ["modified", "maddpg", "ddpg"])
@pytest.mark.parametrize(("motion", "allocation"), [("agents", "heuristic"), ("heuristic", "agents")])
def test_partial_control_critics_read_the_executed_action(algo, motion, allocation):
    loss, batch, split = partial_batch(algo, motion, allocation)
    assert batch["agents", "action"].shape[-1] == split.agent_dim
    assert HEURISTIC_ACTION in loss.in_keys and ("next", HEURISTIC_ACTION) in loss.in_keys
    torch.manual_seed(1)
    base = loss.critic_loss(batch)["loss_local_critic"]
    agents_part = slice(0, 3) if motion == "agents" else slice(3, None)
    heuristic_part = slice(3, None) if motion == "agents" else slice(0, 3)
    # the heuristic's entries under the agents' part are not executed: changing them changes nothing
    unused = batch.clone()
    unused[HEURISTIC_ACTION][..., agents_part] += 0.5
    unused["next", *HEURISTIC_ACTION][..., agents_part] += 0.5
    torch.manual_seed(1)
    torch.testing.assert_close(loss.critic_loss(unused)["loss_local_critic"], base)
    # the heuristic's part, now and next, is what the critics see and bootstrap from
    for nested in ((), ("next",)):
        used = batch.clone()
        used[(*nested, *HEURISTIC_ACTION)][..., heuristic_part] *= -1.0
        torch.manual_seed(1)
        assert not torch.allclose(loss.critic_loss(used)["loss_local_critic"], base)


def test_partial_control_actor_gradient_reaches_its_part_through_the_executed_action():
    loss, batch, split = partial_batch("dec_maddpg", "agents", "heuristic")
    obs = batch["agents", "observation"]
    value = loss.actor_objective(batch)["local"].sum()
    params = list(loss.online_networks()["actor"].parameters())
    grads = torch.autograd.grad(value, params)
    assert all(torch.isfinite(g).all() for g in grads) and any(g.abs().sum() > 0 for g in grads)
    # by hand: the critic at (o_f, [pi_f(o_f), heuristic allocation]) for the decentralized critic
    policy = loss.policy(obs)  # [F, n, 3]
    heuristic = batch[HEURISTIC_ACTION].transpose(0, 1)
    executed = torch.cat([policy, heuristic[..., 3:]], -1)
    torch.testing.assert_close(loss.actor_objective(batch)["local"], loss.local_value(obs, executed, detach=True))


def test_behaviour_cloning_term_is_weight_times_mean_squared_distance():
    from helpers import transitions
    from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
    from uavvlc.learn.compose import load_group_option
    from uavvlc.learn.config import TrainConfig
    from uavvlc.learn.designs.demonstrations import DEMONSTRATION_ACTION

    torch.manual_seed(0)
    env = make_env(4, num_uavs=2, num_users=2)
    hp = TrainConfig(actor_hidden=[8], local_critic_hidden=[8], global_critic_hidden=[8])
    loss = build_loss(env, load_group_option("algo", "modified", DdpgConfig), hp, bc_weight=2.5)
    batch = transitions(env, 3)
    demos = batch[:5].select(("agents", "observation")).clone()
    demos[DEMONSTRATION_ACTION] = torch.rand(5, 2, env.cfg.action_dim) * 2 - 1
    with_bc = loss.actor_loss(batch, demos)
    plain = loss.actor_loss(batch)
    policy = loss.online_networks()["actor"](demos["agents", "observation"]).tanh()  # [5, F, A]
    by_hand = (policy - demos[DEMONSTRATION_ACTION]).pow(2).sum(-1).mean()
    torch.testing.assert_close(with_bc["loss_bc"], by_hand)
    torch.testing.assert_close(with_bc["loss_actor"], plain["loss_actor"] + 2.5 * by_hand)


def test_td3_bc_scales_the_q_term_by_alpha_over_mean_abs_q():
    from uavvlc.learn.designs.demonstrations import DEMONSTRATION_ACTION

    torch.manual_seed(0)
    weighted, env, _ = algorithm_for("design.demonstrations=40", "design.bc_weight=1.0", "design.bc_alpha=2.5")
    with torch.no_grad():
        batch = env.rollout(6, break_when_any_done=False).reshape(-1)
    batch = weighted.process_batch(batch)
    demos = batch[:5].select(("agents", "observation")).clone()
    demos[DEMONSTRATION_ACTION] = torch.rand(5, *batch["agents", "action"].shape[1:]) * 2 - 1
    out = weighted.loss.actor_loss(batch, demos)
    q = out["actor_local_q"] + out["actor_global_q"]  # modified ascends both critics
    scale = 2.5 / q.abs().mean()
    torch.testing.assert_close(out["bc_q_scale"].reshape(()), scale)
    torch.testing.assert_close(out["loss_actor"], -scale * q.mean() + out["loss_bc"])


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
