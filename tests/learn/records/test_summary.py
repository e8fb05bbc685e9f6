"""A run's ``summary.json`` and its printed line (``uavvlc/learn/records/summary.py``): a run that did
no update is summarized and printed as untrained, and the report reads it so."""

import json
import sys

from runs import TINY_16
from uavvlc.learn.records.summary import POLICIES_LEGEND
from uavvlc.train import main


def test_a_run_that_did_no_update_is_summarized_and_printed_as_untrained(tmp_path, capsys, monkeypatch):
    from uavvlc.report.sweep import load_job

    # every frame's n-step windows one decision late: the replay never holds the batch the start allowed
    argv = [*TINY_16, "train.batch_size=320", "train.n_step=2", f"hydra.run.dir={tmp_path}"]
    monkeypatch.setattr(sys, "argv", ["uavvlc.train", *argv])
    main()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["updates"] == 0 and summary["trained"] is False and summary["final_eval"] is not None
    *_, line, legend, folder = capsys.readouterr().out.strip().splitlines()  # then what the policies are, the folder
    assert (
        "untrained (no update of the policy" in line and "learned" not in line and folder == f"run folder: {tmp_path}"
    )
    assert legend == POLICIES_LEGEND and "ceiling: no trajectory" in legend
    job = load_job(tmp_path)
    assert job.status == "untrained" and not job.ok


def test_trained_means_the_policy_was_stepped_not_that_a_critic_was():
    from uavvlc.learn.records.summary import run_summary

    rows = [{"frame": 1, "decisions": 40, "updates": 25, "train/reward": -1.0}]
    assert run_summary(rows, {}, None, {}, None, policy_updates=0)["trained"] is False
    assert run_summary(rows, {}, None, {}, None, policy_updates=1)["trained"] is True
    assert run_summary(rows, {}, None, {}, None)["policy_updates"] == 25  # a caller without the count


def test_a_batch_ends_as_the_seed_that_ended_it():
    """Seeds one after another, seed 1 stopped by SIGTERM: the batch says so (its exit status is then
    143), not seed 0's done."""
    from uavvlc.learn.records.summary import batch_summary

    done = {"final_eval": {"reward": 1.0}, "stopped_by": None, "error": None}
    stopped = {"final_eval": None, "stopped_by": "SIGTERM", "error": None}
    summary = batch_summary([done, stopped], [0, 1])
    assert summary["stopped_by"] == "SIGTERM" and summary["error"] is None and summary["final_eval"] is None
    failed = {"final_eval": None, "stopped_by": None, "error": "loss_actor is nan"}
    assert batch_summary([done, failed], [0, 1])["error"] == "loss_actor is nan"
