"""The TD3 family on TorchRL's ``TD3Loss`` (``uavvlc/learn/algorithms/td3.py``, the worked example of
adding a family): end to end through the loop, its refusals, and its stages as TorchRL's TD3 script
runs them (the critics every update; the actor and the target networks every ``policy_delay``-th)."""

import pytest
import torch

from runs import collected, compose_run, ends_beside_the_references, loop_for, resumes_exactly
from uavvlc.config import ConfigError
from uavvlc.train import train


@pytest.mark.parametrize(
    "extra",
    [["algo=matd3"], ["algo=itd3", "scenario=L1", "design.critic_burn_in=5", "design.action_penalty=0.5"]],
    ids=["matd3", "itd3-L1-burn-in-penalty"],
)
def test_td3_trains_end_to_end(tmp_path, extra):
    summary = train(compose_run(*extra), tmp_path)
    ends_beside_the_references(summary, tmp_path, "train/loss_qvalue")
    assert "exploration_sigma" in (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")


def test_td3_resumes_to_the_numbers_of_an_uninterrupted_run(tmp_path):
    resumes_exactly(tmp_path, "algo=itd3", "train.checkpoint_every_decisions=120")


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["algo=matd3", "train.n_step=3"], "train.n_step"),
        (["algo=itd3", "control.allocation=heuristic"], "control.allocation"),
        (["algo=itd3", "design.demonstrations=10", "design.bc_weight=1.0"], "design.bc_weight"),
        (["algo=matd3", "algo.policy_delay=0"], "algo.policy_delay"),
    ],
)
def test_what_td3_does_not_do_is_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


def test_td3s_actor_and_targets_move_every_policy_delay_updates_its_critics_every_update():
    loop, algorithm, env, _ = loop_for("algo=itd3", "algo.policy_delay=3")
    loop.store(collected(algorithm, env, steps=10))
    loss = algorithm.loss
    actor = [p.detach().clone() for p in loss.actor_network_params.values(True, True)]
    critics = [p.detach().clone() for p in loss.qvalue_network_params.values(True, True)]
    targets = [p.detach().clone() for p in loss.target_qvalue_network_params.values(True, True)]

    def moved(before, now) -> bool:
        return any(not torch.equal(a, b) for a, b in zip(before, now, strict=True))

    out, _ = loop.update(2)
    assert moved(critics, loss.qvalue_network_params.values(True, True))
    assert not moved(actor, loss.actor_network_params.values(True, True))
    assert not moved(targets, loss.target_qvalue_network_params.values(True, True))
    assert "loss_actor" not in out.keys()
    out, _ = loop.update(1)  # the third update: the actor's step, then the targets
    assert moved(actor, loss.actor_network_params.values(True, True))
    assert moved(targets, loss.target_qvalue_network_params.values(True, True))
    assert "loss_actor" in out.keys() and loop.updates == 3
