"""PPO's seed-batched clipped losses (``uavvlc/learn/algorithms/ppo_loss.py``) against TorchRL's own on
the same batch and weights.

``SeedSACLoss`` and ``SeedClipPPOLoss`` are drop-ins of TorchRL's ``SACLoss`` and ``ClipPPOLoss``
that carry a seed dimension (uavvlc/learn/algorithms/sac_loss.py, ppo_loss.py: why). Here, for one
seed, each is compared with TorchRL's loss built over the same actor and critic weights and fed the
same batch and the same random draws: every output and every gradient agree (to float32 rounding).
A wrong key, sign, clip bound or mean fails."""

import pytest
import torch
from torchrl.objectives import ClipPPOLoss

from seed_losses import AGENTS, algorithm_for, close
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.networks.ddpg import ACTION
from uavvlc.learn.networks.probabilistic import ACTION_LOG_PROB, STATE_VALUE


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
