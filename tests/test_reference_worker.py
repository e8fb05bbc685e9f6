"""The references computed beside training (``train.reference_worker``): the inline numbers, bit for
bit; waited for only once begun; a failed or silent worker leaves the run to compute them itself."""

import json
import sys
import time

import pytest
from hydra import compose, initialize_config_dir

from test_train import TINY
from uavvlc.learn import reference_worker
from uavvlc.learn.evaluation import EvaluationStopped
from uavvlc.learn.reference_worker import ReferenceWorker, run_references
from uavvlc.learn.run_config import resume_config, to_run_config
from uavvlc.train import CONF_DIR, train

BEGIN = "import sys; sys.stdout.buffer.write(b'\\x01'); sys.stdout.flush(); "


def composed(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="config", overrides=[*TINY, *overrides])


def fake_worker(monkeypatch, code: str) -> None:
    """The worker replaced by ``python -c code`` (the config still appended as its argument)."""
    monkeypatch.setattr(reference_worker, "WORKER", [sys.executable, "-c", code])


@pytest.mark.parametrize("control", ["control.motion=agents", "control.allocation=heuristic"])
def test_the_workers_references_are_the_inline_ones(control):
    run = to_run_config(composed(control, "train.final_eval_envs=3", "train.threads=1"))
    with ReferenceWorker(run) as worker:
        assert worker.begun(timeout=120)
        found = worker.result()
    assert set(found) == {"heuristic", "ceiling", "random"}
    assert found == run_references(run)  # every metric, exactly


def test_a_run_takes_the_workers_numbers_once_it_has_begun(tmp_path, monkeypatch):
    """A worker that begins at once and sends made-up numbers: they are the summary's references."""
    inline = train(composed("train.reference_worker=false"), tmp_path / "inline")
    names = ("heuristic", "ceiling", "random")
    made_up = {name: {"steady_reward": 1000.0 + i, "reward": 0.0} for i, name in enumerate(names)}
    fake_worker(monkeypatch, BEGIN + f"import pickle; sys.stdout.buffer.write(pickle.dumps({made_up!r}))")
    summary = train(composed(), tmp_path / "worker")
    assert summary["heuristic_policy_eval"]["steady_reward"] == 1000.0
    assert summary["random_policy_eval"]["steady_reward"] == 1002.0
    assert summary["final_eval"] == inline["final_eval"]  # the learned policy's own, unchanged


def test_a_worker_that_has_not_begun_is_killed_and_the_run_computes_them(tmp_path, monkeypatch):
    inline = train(composed("train.reference_worker=false"), tmp_path / "inline")
    fake_worker(monkeypatch, "import time; time.sleep(600)")
    started = time.perf_counter()
    summary = train(composed(), tmp_path / "worker")
    assert time.perf_counter() - started < 300  # not the sleeping worker's 600 s
    for name in ("heuristic", "ceiling", "random"):
        assert summary[f"{name}_policy_eval"] == inline[f"{name}_policy_eval"]
    saved = json.loads((tmp_path / "worker" / "summary.json").read_text())
    assert saved["heuristic_policy_eval"] == inline["heuristic_policy_eval"]


def test_a_failed_worker_is_named_and_the_run_computes_them(tmp_path, monkeypatch, capsys):
    inline = train(composed("train.reference_worker=false"), tmp_path / "inline")
    fake_worker(monkeypatch, BEGIN + "sys.exit('the worker ran out of memory')")
    summary = train(composed(), tmp_path / "worker")
    assert "reference worker failed (exit 1: the worker ran out of memory)" in capsys.readouterr().out
    assert summary["ceiling_policy_eval"] == inline["ceiling_policy_eval"]


def test_a_stop_while_waiting_raises_and_close_kills_the_worker(monkeypatch):
    fake_worker(monkeypatch, BEGIN + "import time; time.sleep(600)")
    run = to_run_config(composed())
    worker = ReferenceWorker(run)
    assert worker.begun(timeout=60)
    with pytest.raises(EvaluationStopped):
        worker.result(should_stop=lambda: True)
    worker.close()
    assert worker.process.returncode == -9


def test_a_resume_may_switch_the_worker():
    def run(*overrides):
        return to_run_config(composed(*overrides))

    resumed = resume_config(run(), run("train.reference_worker=false"), ["train.reference_worker=false"])
    assert resumed.train.reference_worker is False
    assert resume_config(run("train.reference_worker=false"), run(), None).train.reference_worker is True
