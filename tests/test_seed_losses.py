"""The SAC and PPO families' seed-batched losses against TorchRL's own on the same batch and weights.

``SeedSACLoss`` and ``SeedClipPPOLoss`` are drop-ins of TorchRL's ``SACLoss`` and ``ClipPPOLoss``
that carry a seed dimension (uavvlc/learn/algorithms/sac_loss.py, ppo_loss.py: why). Here, for one
seed, each is compared with TorchRL's loss built over the same actor and critic weights and fed the
same batch and the same random draws: every output and every gradient agree (to float32 rounding),
and SAC's critic copies start where ``SACLoss`` starts them. A wrong key, sign, target, temperature,
clip bound or mean fails.
"""

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.objectives import ClipPPOLoss, SACLoss, ValueEstimators

from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.networks.ddpg import ACTION, STATE_ACTION_VALUE, make_q_value
from uavvlc.learn.networks.probabilistic import ACTION_LOG_PROB, STATE_VALUE

register_configs()
SMALL = ["train.actor_hidden=[16]", "train.local_critic_hidden=[16, 8]", "scenario.num_uavs=2", "scenario.num_users=3"]
AGENTS = {"reward": ("agents", "reward"), "done": ("agents", "done"), "terminated": ("agents", "terminated")}


def algorithm_for(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        run = to_run_config(compose(config_name="config", overrides=[*SMALL, *overrides]))
    torch.manual_seed(0)
    env = make_env(run, 4, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env, run


def close(ours, theirs, what):
    torch.testing.assert_close(ours, theirs, rtol=2e-5, atol=2e-6, msg=what)


# -- SAC -------------------------------------------------------------------------------------------
def torchrl_sac(algorithm, env, run) -> SACLoss:
    """TorchRL's ``SACLoss`` over the family's actor and a copy of its critics (its ``copies`` in
    TorchRL's expanded layout), the same temperature and target entropy."""
    ours, algo = algorithm.loss, run.algo
    critic = make_q_value(env, run.train.local_critic_hidden, algo.centralised_critic, algorithm.split)
    reference = SACLoss(
        actor_network=ours.actor_network,
        qvalue_network=critic,
        num_qvalue_nets=algo.num_qvalue_nets,
        loss_function="l2",
        alpha_init=algo.alpha_init,
        target_entropy=float(ours.target_entropy),
        delay_qvalue=True,
    )
    reference.set_keys(action=ACTION, state_action_value=STATE_ACTION_VALUE, **AGENTS)
    reference.make_value_estimator(ValueEstimators.TD0, gamma=run.train.gamma)
    copies = algo.num_qvalue_nets
    with torch.no_grad():
        for target, source in (
            (reference.qvalue_network_params, ours.qvalue_network.net),
            (reference.target_qvalue_network_params, ours.target_qvalue_network.net),
        ):
            for key, value in target.items(True, True):
                value.copy_(getattr(source, key[-1]).unflatten(0, (copies, -1)))
        reference.log_alpha.copy_(ours.log_alpha[0])
    return reference


def sac_batch(algorithm, env):
    with torch.no_grad():
        data = env.rollout(6, policy=algorithm.collection_policy(), break_when_any_done=False)
    batch = AgentDone.from_env(env)(data).reshape(-1)
    batch["next", "agents", "reward"] = torch.randn_like(batch["next", "agents", "reward"])
    return batch


@pytest.mark.parametrize(
    "overrides",
    [["algo=masac"], ["algo=isac", "control.allocation=heuristic"], ["algo=isac", "algo.num_qvalue_nets=3"]],
    ids=["masac", "isac-heuristic-allocation", "isac-three-critics"],
)
def test_seed_sac_loss_is_torchrls_sac_loss(overrides):
    algorithm, env, run = algorithm_for(*overrides, "train.gamma=0.9", "algo.alpha_init=0.7")
    ours, reference = algorithm.loss, torchrl_sac(algorithm, env, algorithm.run)
    batch = sac_batch(algorithm, env)
    torch.manual_seed(3)
    mine = ours(batch.clone())
    torch.manual_seed(3)  # the same draws: the next state's actions first, then the actor's
    theirs = reference(batch.clone())
    for key in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"):
        close(mine[key][0], theirs[key], key)
    own = [*ours.actor_network.parameters(), *ours.qvalue_network.parameters(), ours.log_alpha]
    their_critics = list(reference.qvalue_network_params.values(True, True))
    for term in ("loss_actor", "loss_qvalue", "loss_alpha"):
        mine_grads = torch.autograd.grad(mine[term].sum(), own, allow_unused=True, retain_graph=True)
        their_grads = torch.autograd.grad(
            theirs[term],
            [*ours.actor_network.parameters(), *their_critics, reference.log_alpha],
            allow_unused=True,
            retain_graph=True,
        )
        for index, (a, b) in enumerate(zip(mine_grads, their_grads, strict=True)):
            if a is None or b is None:
                assert a is None and b is None or (a if b is None else b).abs().max() == 0, (term, index)
                continue
            close(a, b.reshape(a.shape), f"{term} gradient {index}")


def test_sacs_critic_copies_start_where_torchrls_start_them():
    algorithm, env, run = algorithm_for("algo=masac")
    torch.manual_seed(7)
    ours = type(algorithm.loss.qvalue_network)(  # QEnsemble, as the family builds it
        env.full_observation_spec_unbatched["agents", "observation"].shape[-1] + env.cfg.action_dim,
        run.scenario.num_uavs,
        2,
        run.train.local_critic_hidden,
        centralised=True,
    )
    torch.manual_seed(7)
    critic = make_q_value(env, run.train.local_critic_hidden, True, algorithm.split)
    reference = SACLoss(actor_network=algorithm.actor, qvalue_network=critic, num_qvalue_nets=2, target_entropy=-1.0)
    for key, value in reference.qvalue_network_params.items(True, True):
        assert torch.equal(getattr(ours.net, key[-1]).unflatten(0, (2, -1)), value.data), key


# -- PPO -------------------------------------------------------------------------------------------
def torchrl_ppo(algorithm, run) -> ClipPPOLoss:
    ours, algo = algorithm.loss, run.algo
    reference = ClipPPOLoss(
        actor_network=ours.actor_network,
        critic_network=ours.critic_network,
        clip_epsilon=algo.clip_epsilon,
        entropy_coeff=algo.entropy_coef,
        critic_coeff=algo.critic_coef,
        loss_critic_type="l2",
        normalize_advantage=algo.normalize_advantage,
    )
    reference.set_keys(
        action=ACTION,
        sample_log_prob=ACTION_LOG_PROB,
        value=STATE_VALUE,
        advantage=("agents", "advantage"),
        value_target=("agents", "value_target"),
        **AGENTS,
    )
    return reference


@pytest.mark.parametrize(
    "overrides",
    [["algo=mappo"], ["algo=ippo", "algo.normalize_advantage=true", "algo.entropy_coef=0.01"]],
    ids=["mappo", "ippo-normalized"],
)
def test_seed_ppo_loss_is_torchrls_clip_ppo_loss(overrides):
    algorithm, env, run = algorithm_for(*overrides, "algo.rollout_frames=1", "algo.clip_epsilon=0.1")
    ours, reference = algorithm.loss, torchrl_ppo(algorithm, algorithm.run)
    with torch.no_grad():
        data = env.rollout(8, policy=algorithm.collection_policy(), break_when_any_done=False)
    batch = algorithm.process_batch(AgentDone.from_env(env)(data)).reshape(-1)
    with torch.no_grad():  # the policy moved away from the one that collected: ratios off 1, some clipped
        for param in ours.actor_network.parameters():
            param.add_(0.05 * torch.randn_like(param))
    torch.manual_seed(4)
    mine = ours(batch.clone())
    torch.manual_seed(4)  # the Monte-Carlo entropy's draw
    theirs = reference(batch.clone())
    assert 0 < float(theirs["clip_fraction"]) < 1
    assert list(mine.keys()) == list(theirs.keys())
    for key in theirs.keys():
        close(mine[key][0], theirs[key].mean(), key)  # TorchRL's ESS per agent: its logged mean
    params = [*ours.actor_network.parameters(), *ours.critic_network.parameters()]
    for term in ("loss_objective", "loss_critic", "loss_entropy"):
        mine_grads = torch.autograd.grad(mine[term].sum(), params, allow_unused=True, retain_graph=True)
        their_grads = torch.autograd.grad(theirs[term], params, allow_unused=True, retain_graph=True)
        for index, (a, b) in enumerate(zip(mine_grads, their_grads, strict=True)):
            assert (a is None) == (b is None), (term, index)
            if a is not None:
                close(a, b, f"{term} gradient {index}")
