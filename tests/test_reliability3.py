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

import torch

from test_reliability import compose_run
from uavvlc.evaluate import run_evaluation
from uavvlc.learn.records import checkpoint
from uavvlc.train import train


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
            train(compose_run(), policy.parents[1], stop_after_frames=4)
        result = run_evaluation(evaluate_config(f"checkpoint:{policy}", *overrides), tmp_path / "eval", overrides)
        assert result["scenario"]["dtype"] == "float64" and result["metrics"]["scenarios"] == 2
        assert json.loads((tmp_path / "eval" / "evaluation.json").read_text())["policy"] == f"checkpoint:{policy}"
