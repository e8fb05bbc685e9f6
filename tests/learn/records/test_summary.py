"""A run's ``summary.json`` and its printed line (``uavvlc/learn/records/summary.py``): a run that did
no update is summarized and printed as untrained, and the report reads it so."""

import json
import sys

from runs import TINY_16
from uavvlc.train import main


def test_a_run_that_did_no_update_is_summarized_and_printed_as_untrained(tmp_path, capsys, monkeypatch):
    from uavvlc.report.sweep import load_job

    # every frame's n-step windows one decision late: the replay never holds the batch the start allowed
    argv = [*TINY_16, "train.batch_size=320", "train.n_step=2", f"hydra.run.dir={tmp_path}"]
    monkeypatch.setattr(sys, "argv", ["uavvlc.train", *argv])
    main()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["updates"] == 0 and summary["trained"] is False and summary["final_eval"] is not None
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "untrained (0 updates" in line and "learned" not in line
    job = load_job(tmp_path)
    assert job.status == "untrained" and not job.ok
