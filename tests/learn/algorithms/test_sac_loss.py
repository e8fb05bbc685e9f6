"""SAC's seed-batched loss (``uavvlc/learn/algorithms/sac_loss.py``) against TorchRL's own on the same
batch and weights.

``SeedSACLoss`` and ``SeedClipPPOLoss`` are drop-ins of TorchRL's ``SACLoss`` and ``ClipPPOLoss``
that carry a seed dimension (uavvlc/learn/algorithms/sac_loss.py, ppo_loss.py: why). Here, for one
seed, each is compared with TorchRL's loss built over the same actor and critic weights and fed the
same batch and the same random draws: every output and every gradient agree (to float32 rounding),
and SAC's critic copies start where ``SACLoss`` starts them. A wrong key, sign, target or
temperature fails."""

import pytest
import torch
from torchrl.objectives import SACLoss, ValueEstimators

from seed_losses import AGENTS, algorithm_for, close
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.networks.ddpg import ACTION, STATE_ACTION_VALUE, make_q_value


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
