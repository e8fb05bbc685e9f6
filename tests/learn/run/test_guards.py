"""What keeps a run from giving wrong results silently (``uavvlc/learn/run/guards.py``): a signal is
honoured within one update with a checkpoint and a summary (also in the final evaluation), the
handler found on entry is put back, a second signal exits at once, a sequential sweep stops
launching after one; non-finite weights stop the run with ``last_good.pt`` holding finite ones."""

import json
import signal
import subprocess
import sys
import time

import pytest
import torch

from runs import QUICK, TINY_16, compose_run, compose_run_16, run_cli
from uavvlc.learn.records import checkpoint
from uavvlc.learn.run.guards import NonFiniteWeights, StopSignals
from uavvlc.train import train


def test_sigterm_saves_a_checkpoint_and_exits_cleanly(tmp_path, monkeypatch):
    import signal

    import uavvlc.learn.run.experiment as trainer

    original = trainer.env_metrics
    frames = {"n": 0}

    def metrics_then_signal(data, prefix=""):
        if prefix == "train/":
            frames["n"] += 1
            if frames["n"] == 3:
                signal.raise_signal(signal.SIGTERM)
        return original(data, prefix)

    monkeypatch.setattr(trainer, "env_metrics", metrics_then_signal)
    summary = train(compose_run(), tmp_path)
    assert summary["frames"] == 3
    assert checkpoint.load(tmp_path / "checkpoints" / "last.pt")["progress"]["frame"] == 3
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is restored


def test_a_signal_is_honoured_within_one_update(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_signal(self, batch):
        calls["n"] += 1
        if calls["n"] == 3:  # mid-frame: the frame owes more updates than this
            signal.raise_signal(signal.SIGTERM)
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_signal)
    summary = train(compose_run_16("train.updates_per_decision=1"), tmp_path)  # 40 updates a frame
    assert summary["stopped_by"] == "SIGTERM" and summary["updates"] == 3
    saved = checkpoint.load(tmp_path / "checkpoints" / "last.pt")
    assert saved["progress"]["updates"] == 3 and saved["progress"]["owed_updates"] == 37  # still owed
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_second_signal_exits_at_once():
    # the handler found on entry is put back (the default one, or SIG_IGN in a job started in the
    # background by a shell without job control, as nohup ... & does)
    before = signal.getsignal(signal.SIGINT)
    with StopSignals() as signals:
        signal.raise_signal(signal.SIGINT)
        assert signals.received == "SIGINT"
        with pytest.raises(SystemExit) as exit_status:
            signal.raise_signal(signal.SIGTERM)
    assert exit_status.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGINT) is before


def test_a_sequential_sweep_stops_launching_after_a_signal(tmp_path):
    long_run = [item for item in TINY_16 if not item.startswith("train.total_decisions")] + [
        "train.total_decisions=40000"
    ]
    jobs, _ = signalled_sweep(tmp_path, [*long_run, "seed=0,1,2"], "0_*/metrics.csv", signal.SIGTERM)
    assert len(jobs) == 1 and jobs[0].startswith("0_"), jobs  # jobs 1 and 2 never started
    assert (tmp_path / jobs[0] / "checkpoints" / "last.pt").is_file()


def signalled_sweep(folder, overrides: list[str], once: str, signum) -> tuple[list[str], str]:
    """``python -m uavvlc.train -m`` into ``folder``, sent ``signum`` once a file matching ``once``
    exists: it exits 128 + signum (asserted); its job folders and its output."""
    command = [sys.executable, "-m", "uavvlc.train", "-m", f"hydra.sweep.dir={folder}", *overrides]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and not any(folder.glob(once)):
        time.sleep(0.1)
    process.send_signal(signum)
    output, _ = process.communicate(timeout=240)
    assert process.returncode == 128 + signum, output[-3000:]
    return sorted(p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")), output


def test_a_signal_in_the_final_evaluation_leaves_a_summary_and_its_exit_status(tmp_path, monkeypatch, capsys):
    import uavvlc.learn.run.experiment as trainer

    original = trainer.evaluate_seeds

    def signal_midway(policy, env, seed, seeds, should_stop=None):
        calls = {"n": 0}

        def policy_then_signal(td):
            calls["n"] += 1
            if should_stop is not None and calls["n"] == 3:  # the final evaluation, at its third step
                signal.raise_signal(signal.SIGTERM)
            return policy(td)

        return original(policy_then_signal, env, seed, seeds, should_stop)

    monkeypatch.setattr(trainer, "evaluate_seeds", signal_midway)
    seen = []
    # outside the trainer, this test's own handler: a SIGTERM that got past the trainer lands here
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        status = run_cli("train", monkeypatch, *TINY_16, f"hydra.run.dir={tmp_path}")
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert status == 128 + signal.SIGTERM and not seen
    assert summary["stopped_by"] == "SIGTERM" and summary["final_eval"] is None and summary["frames"] == 8
    assert summary["checkpoint"].endswith("final.pt")
    assert checkpoint.load(tmp_path / "checkpoints" / "final.pt")["progress"]["frame"] == 8  # whole
    assert "SIGTERM received during the final evaluation" in capsys.readouterr().out
    monkeypatch.setattr(trainer, "evaluate_seeds", original)  # resumed in place, final.pt redoes the evaluation
    final = tmp_path / "checkpoints" / "final.pt"
    redone = train(compose_run_16(f"resume={final}"), tmp_path, overrides=[f"resume={final}"])
    assert redone["stopped_by"] is None and redone["final_eval"] is not None and redone["frames"] == 8


def test_a_second_signal_exits_at_once_with_a_summary(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_signals(self, batch):
        calls["n"] += 1
        if calls["n"] == 3:
            signal.raise_signal(signal.SIGTERM)
            signal.raise_signal(signal.SIGINT)  # before the first is honoured
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_signals)
    before = signal.getsignal(signal.SIGINT)  # the handler found on entry is put back
    with pytest.raises(SystemExit) as exit_status:
        train(compose_run_16("train.updates_per_decision=1", "train.checkpoint_every_decisions=40"), tmp_path)
    assert exit_status.value.code == 128 + signal.SIGINT
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == "SIGTERM, then SIGINT" and summary["final_eval"] is None
    assert summary["checkpoint"].endswith("last.pt") and summary["frames"] == 1  # the last one written
    assert checkpoint.load(summary["checkpoint"])["progress"]["frame"] == 1
    assert signal.getsignal(signal.SIGINT) is before


def test_last_good_holds_finite_weights_when_an_update_poisons_them(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_poison(self, batch):
        out = original(self, batch)
        calls["n"] += 1
        if calls["n"] == 20:  # after the first checkpoint (frame 4): an update that breaks the weights
            with torch.no_grad():
                self.stages[0].groups[0]["params"][0].fill_(float("inf"))  # a critic's weight
        return out

    monkeypatch.setattr(Updater, "update", update_then_poison)
    with pytest.raises(NonFiniteWeights, match="last state with finite weights is in"):
        train(compose_run_16(), tmp_path)
    good = checkpoint.load(tmp_path / "checkpoints" / "last_good.pt")
    assert all(torch.isfinite(v).all() for v in good["loss"].values() if v.is_floating_point())
    assert good["progress"]["frame"] == 4
    last = checkpoint.load(tmp_path / "checkpoints" / "last.pt")  # never overwritten with poisoned weights
    assert all(torch.isfinite(v).all() for v in last["loss"].values() if v.is_floating_point())


def test_a_signal_in_a_sequence_of_seeds_stops_the_sweep_with_its_exit_status(tmp_path):
    """Round 4 (issue 41): ``-m algo=matd3,itd3 train.seeds=3`` (TD3 runs its seeds one after another),
    SIGINT while job 0's seed 1 trains: seed 1 stops with its checkpoint, seed 2 says it never started,
    the sweep launches no more jobs and exits 130 naming the stopped job."""
    longer = [item for item in QUICK if not item.startswith("train.total_decisions")] + ["train.total_decisions=1200"]
    overrides = [*longer, "algo=matd3,itd3", "train.seeds=3"]
    jobs, output = signalled_sweep(tmp_path, overrides, "0_*/seed1/metrics.csv", signal.SIGINT)
    assert len(jobs) == 1 and jobs[0].startswith("0_"), jobs  # job 1 (itd3) never started
    job = tmp_path / jobs[0]
    assert json.loads((job / "seed0" / "summary.json").read_text())["stopped_by"] is None
    assert json.loads((job / "seed1" / "summary.json").read_text())["stopped_by"] == "SIGINT"
    assert "seed 2 was not started" in (job / "seed2" / "not_started.txt").read_text()
    assert not (job / "seed2" / "summary.json").exists() and "seed 2: not started" in output
    from uavvlc.report.sweep import load_job

    assert load_job(job / "seed2").status == "not started"


@pytest.mark.parametrize("signals", [1, 2], ids=["one_signal", "two_signals"])
def test_signals_while_the_run_waits_for_its_last_evaluations_leave_every_row_and_a_summary(
    tmp_path, monkeypatch, capsys, signals
):
    """Round 4 (issue 41): the run's last wait (the worker's periodic evaluations of the held rows,
    after the final evaluation) made long; one SIGINT, or two, in it: every row written (the
    waiting ones without their evaluation), a summary saying the signal(s), exit status 130, and the
    line naming the checkpoint that finishes them."""
    import uavvlc.learn.run.experiment as trainer
    from uavvlc.learn.evaluation.worker import EvaluationWorker

    class SlowAtTheEnd(EvaluationWorker):
        """The real worker, begun before the run goes on, whose last periodic evaluation never comes."""

        def __init__(self, *args):
            super().__init__(*args)
            assert self.wait_until_begun(120), self.failure

        def policy(self, key, wait, should_stop=None):
            if not wait:
                return super().policy(key, wait, should_stop)
            assert should_stop is not None, "the run waits with no way for a signal to stop it"
            for _ in range(signals):  # the first stops the wait; a second exits at once
                signal.raise_signal(signal.SIGINT)
            return self._collect(lambda: None, wait, should_stop)  # waits until should_stop says stop

    monkeypatch.setattr(trainer, "EvaluationWorker", SlowAtTheEnd)
    config = compose_run("train.eval_every_decisions=320")  # one periodic evaluation: the last frame's
    if signals == 1:
        summary = train(config, tmp_path)
        assert summary["stopped_by"] == "SIGINT" and summary["final_eval"] is not None
    else:
        with pytest.raises(SystemExit) as exited:
            train(config, tmp_path)
        assert exited.value.code == 128 + signal.SIGINT
        summary = json.loads((tmp_path / "summary.json").read_text())
        assert summary["stopped_by"] == "SIGINT, then SIGINT" and summary["final_eval"] is not None
    assert summary["frames"] == 8 and len((tmp_path / "metrics.csv").read_text().splitlines()) == 1 + 8
    out = capsys.readouterr().out
    assert "periodic evaluations of frame(s) 8: their rows are written without them; resume=" in out
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_run_stopped_within_a_frames_updates_resumes_owing_the_rest(tmp_path, monkeypatch):
    """What docs/reliability.md says of a mid-frame stop (round 4): the resumed run does the updates
    the stopped frame still owed (with the next frame's, after collecting it), so it ends with the
    uninterrupted run's frames and updates; its numbers are not bit for bit that run's."""
    from uavvlc.learn.run.update import Updater

    overrides = ("train.updates_per_decision=1",)  # 40 updates a frame
    full = train(compose_run_16(*overrides), tmp_path / "full")
    original, calls = Updater.update, {"n": 0}

    def update_then_signal(self, batch):
        calls["n"] += 1
        if calls["n"] == 3:
            signal.raise_signal(signal.SIGTERM)
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_signal)
    train(compose_run_16(*overrides), tmp_path / "part")
    monkeypatch.undo()
    last = tmp_path / "part" / "checkpoints" / "last.pt"
    before = checkpoint.load(last)["progress"]["update_time_s"]
    resumed = train(compose_run_16(*overrides, f"resume={last}"), tmp_path / "part")
    assert (resumed["frames"], resumed["updates"]) == (full["frames"], full["updates"])
    assert resumed["update_time_s"] > before > 0  # the time in updates goes on counting over a resume
