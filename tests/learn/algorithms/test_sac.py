"""Soft actor-critic's wiring (``uavvlc/learn/algorithms/sac.py``), checked against what its loss
must compute, so that a planted wiring bug fails here: the critics' target is the agents' own
reward plus the discounted soft value of the next state (a wrong reward key, the critic fed the
agents' part instead of the executed action, a wrong discount fail); a terminated transition
bootstraps nothing; the target critics move by ``tau`` toward the online ones at every update (no
target update fails)."""

import pytest
import torch

from runs import algorithm_for, collected, loop_for


def q_values(loss, batch) -> torch.Tensor:
    """Every online critic's ``Q_k`` ``[K, n, F]`` on ``batch`` (its stored action, as executed)."""
    action = loss.executed(batch, batch.get(("agents", "action")))
    return loss.qvalue_network(batch.get(("agents", "observation")), action).squeeze(-1)


@pytest.mark.parametrize("control", ["agents", "heuristic"], ids=["full", "heuristic-allocation"])
def test_sac_regresses_each_critic_on_the_agents_own_reward(control):
    """gamma = 0: every critic's target is ``r_f`` exactly, whatever the next state's sample."""
    algorithm, env, _ = algorithm_for("algo=masac", "train.gamma=0", f"control.allocation={control}")
    batch = collected(algorithm, env).reshape(-1)
    expected = (q_values(algorithm.loss, batch) - batch.get(("next", "agents", "reward")).squeeze(-1)).pow(2)
    out = algorithm.loss(batch.clone())
    torch.testing.assert_close(out["loss_qvalue"], expected.sum(0).mean().reshape(1))
    if control == "heuristic":  # the critic sees the executed action: the heuristic's part changes Q
        moved = batch.clone()
        moved.set(("agents", "heuristic_action"), -moved.get(("agents", "heuristic_action")))
        assert not torch.allclose(q_values(algorithm.loss, moved), q_values(algorithm.loss, batch))


def test_sac_bootstraps_from_the_next_state_discounted_unless_terminated():
    """With gamma > 0 the target moves with the next state's value; a terminated transition
    bootstraps nothing (the target is r_f)."""
    algorithm, env, _ = algorithm_for("algo=isac", "train.gamma=0.9")
    batch = collected(algorithm, env).reshape(-1)
    terminated = batch.clone()
    terminated.set(("next", "agents", "terminated"), torch.ones_like(batch.get(("next", "agents", "terminated"))))
    terminated.set(("next", "agents", "done"), torch.ones_like(batch.get(("next", "agents", "done"))))
    reward = batch.get(("next", "agents", "reward")).squeeze(-1)
    expected = (q_values(algorithm.loss, batch) - reward).pow(2).sum(0).mean()
    torch.testing.assert_close(algorithm.loss(terminated)["loss_qvalue"], expected.reshape(1))
    torch.manual_seed(0)
    live = algorithm.loss(batch.clone())["loss_qvalue"]
    assert not torch.isclose(live, expected)


def test_sac_moves_its_target_critics_by_tau_at_every_update():
    loop, algorithm, env, run = loop_for("algo=masac", "train.tau=0.25")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    before = [p.clone() for p in loss.target_qvalue_network.parameters()]
    loop.update(1)
    pairs = zip(before, loss.target_qvalue_network.parameters(), loss.qvalue_network.parameters(), strict=True)
    for old, after, online in pairs:
        torch.testing.assert_close(after, 0.75 * old + 0.25 * online.detach())
    assert any(not torch.equal(a, b) for a, b in zip(before, loss.target_qvalue_network.parameters(), strict=True))
    assert loop.updates == 1
