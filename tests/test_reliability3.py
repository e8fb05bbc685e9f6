"""Reliability, round 3 (issue 28): no run reported as trained that never trained, one result per
run folder under a race, every end leaves its summary. Each numbered case of the issue, as a test:

1, 2. a run that cannot train is refused at start naming the keys; one that did no update is
   summarized and printed as untrained; 3. two runs started together into one folder: one runs,
   the other touches nothing; 4. the report counts a job folder once (symlinks) and flags a seed
   twice in a variant; 5. ``scenario.dtype=float64`` trains and evaluates, an unexpected failure
   leaves ``error.txt`` and a summary; 6. the ladder's and 7. the benchmarks' bad arguments are
   named; 8. an output folder that cannot be written is named before Hydra writes; 9, 10. a
   write the disk refuses ends the run with a summary (or a line naming the path) and keeps the
   last whole checkpoint.
"""

import json
import sys

import pytest
import torch

from test_reliability import TINY, compose_run, run_cli
from uavvlc.evaluate import run_evaluation
from uavvlc.learn.records import checkpoint
from uavvlc.train import main, train


def evaluate_config(policy, *overrides):
    from hydra import compose, initialize_config_dir

    from uavvlc.train import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=[f"policy={policy}", "envs=2", *overrides])


# 5 ------------------------------------------------------------------------------------------
def test_float64_scenarios_train_and_evaluate(tmp_path):
    summary = train(compose_run("scenario.dtype=float64"), tmp_path / "run")
    assert summary["final_eval"] is not None and summary["updates"] == 28
    final = tmp_path / "run" / "checkpoints" / "final.pt"
    weights = checkpoint.load(final)["loss"]
    assert {v.dtype for v in weights.values() if v.is_floating_point()} == {torch.float64}
    for policy, overrides in (
        (final, []),
        (tmp_path / "float32" / "checkpoints" / "last.pt", ["scenario.dtype=float64"]),
    ):
        if not policy.is_file():  # a float32 run, evaluated in float64 physics
            train(compose_run("train.evaluation_worker=false"), policy.parents[1], stop_after_frames=4)
        result = run_evaluation(evaluate_config(f"checkpoint:{policy}", *overrides), tmp_path / "eval", overrides)
        assert result["scenario"]["dtype"] == "float64" and result["metrics"]["scenarios"] == 2
        assert json.loads((tmp_path / "eval" / "evaluation.json").read_text())["policy"] == f"checkpoint:{policy}"


# 1, 2 ---------------------------------------------------------------------------------------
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
        (["design.critic_burn_in=28"], "design.critic_burn_in=28: allowed fewer than the run's 28 updates"),
        (["algo=masac", "train.batch_size=400"], "train.batch_size=400: allowed at most the 320 decisions"),
    ],
)
def test_a_run_that_cannot_train_is_refused_at_start_naming_the_keys(tmp_path, monkeypatch, overrides, message):
    status = run_cli("train", monkeypatch, *TINY, *overrides, f"hydra.run.dir={tmp_path}")
    assert isinstance(status, str) and message in status, status
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_a_run_that_did_no_update_is_summarized_and_printed_as_untrained(tmp_path, capsys, monkeypatch):
    from uavvlc.report.sweep import load_job

    # every frame's n-step windows one decision late: the replay never holds the batch the start allowed
    argv = [*TINY, "train.batch_size=320", "train.n_step=2", f"hydra.run.dir={tmp_path}"]
    monkeypatch.setattr(sys, "argv", ["uavvlc.train", *argv])
    main()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["updates"] == 0 and summary["trained"] is False and summary["final_eval"] is not None
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "untrained (0 updates" in line and "learned" not in line
    job = load_job(tmp_path)
    assert job.status == "untrained" and not job.ok
