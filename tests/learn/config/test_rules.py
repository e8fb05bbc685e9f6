"""The rules the algorithm families' configs share (``uavvlc/learn/config/rules.py``): what a family
does not do is refused naming the key; a run that cannot train (its decisions cannot fill a batch
or owe an update) is refused at start naming the keys, with nothing written."""

import pytest

from runs import TINY_16, compose_run, run_cli
from uavvlc.config import ConfigError
from uavvlc.train import train


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["algo=masac", "design.demonstrations=10", "design.bc_weight=1.0"], "design.bc_weight"),
        (["algo=isac", "train.actor_saturation_penalty=0.1"], "train.actor_saturation_penalty"),
        (["algo=mappo", "train.n_step=3"], "train.n_step"),
        (["algo=ippo", "design.demonstrations=10"], "design.demonstrations"),
        (["algo=mappo", "algo.rollout_frames=9"], "algo.rollout_frames"),
        (["algo=masac", "algo.family=ppo"], "algo.family"),
        (["algo=mappo", "algo.lmbda=1.5"], "algo.lmbda"),
    ],
)
def test_what_a_family_does_not_do_is_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["train.batch_size=500"], "train.batch_size=500: allowed at most the 320 decisions the run collects"),
        (
            ["train.total_decisions=20", "train.init_random_decisions=40", "train.batch_size=64"],
            "train.batch_size=64: allowed at most the 40 decisions the run collects (train.total_decisions=20:",
        ),
        (["train.total_decisions=20", "train.init_random_decisions=41"], "train.init_random_decisions=41: allowed"),
        (["train.updates_per_decision=0.001"], "train.updates_per_decision=0.001: allowed a number giving at least"),
        (
            ["design.critic_burn_in=28"],
            "design.critic_burn_in=28: allowed small enough that the policy is stepped at least once in the run's "
            "28 updates (it is stepped at update 30",
        ),
        (["algo=masac", "train.batch_size=400"], "train.batch_size=400: allowed at most the 320 decisions"),
        (  # round 4: under symmetric sampling the demonstrations do not fill the learner's replay
            ["design.demonstrations=400", "design.symmetric_sampling=true", "train.batch_size=400"],
            "train.batch_size=400: allowed at most the 320 decisions the run collects",
        ),
    ],
)
def test_a_run_that_cannot_train_is_refused_at_start_naming_the_keys(tmp_path, monkeypatch, overrides, message):
    status = run_cli("train", monkeypatch, *TINY_16, *overrides, f"hydra.run.dir={tmp_path}")
    assert isinstance(status, str) and message in status, status
    assert not tmp_path.exists() or not any(tmp_path.iterdir())
