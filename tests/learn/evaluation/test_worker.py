"""The evaluations computed beside training (``train.evaluation_worker``): the inline numbers, bit for
bit, in a single and a batched run; waited for only once begun; a failed worker leaves the run to
compute the rest itself; a stop while waiting stops."""

import json
import os
import pickle
import struct
import sys

import pytest
import torch

from runs import compose_run, rows
from uavvlc.learn.algorithms.ddpg import build_loss
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.config import control_split
from uavvlc.learn.evaluation import worker as evaluation_worker
from uavvlc.learn.evaluation.episodes import EvaluationStopped
from uavvlc.learn.evaluation.references import reference_evaluations
from uavvlc.learn.evaluation.worker import EvaluationWorker, periodic_env, periodic_evaluation, reference_env
from uavvlc.learn.records import checkpoint
from uavvlc.learn.run import experiment
from uavvlc.learn.run import rows as rows_module
from uavvlc.train import train

REFERENCES = ("heuristic", "ceiling", "random")


def message_code(message) -> str:
    """Python code that writes ``message`` as the worker frames it on its stdout."""
    payload = pickle.dumps(message)
    return f"import sys; sys.stdout.buffer.write({struct.pack('>Q', len(payload)) + payload!r}); sys.stdout.flush(); "


BEGUN = message_code(("begun",))


def fake_worker(monkeypatch, code: str) -> None:
    """The worker replaced by ``python -c code`` (its config still appended as the argument)."""
    monkeypatch.setattr(evaluation_worker, "WORKER", [sys.executable, "-c", code])


class BegunWorker(EvaluationWorker):
    """The real worker, waited for until it has begun (a tiny run is shorter than its start), and
    recording what it delivers."""

    delivered: list = []

    def __init__(self, run, seeds=1, references=True):
        super().__init__(run, seeds, references)
        assert self.wait_until_begun(120), self.failure

    def _file(self, message):
        BegunWorker.delivered.append(message[0])
        super()._file(message)


def summaries_alike(one: dict, other: dict) -> None:
    drop = ("elapsed_s", "update_time_s", "decisions_per_s", "updates_per_s", "checkpoint")
    assert {k: v for k, v in one.items() if k not in drop} == {k: v for k, v in other.items() if k not in drop}


@pytest.mark.parametrize(("seeds", "control"), [(1, "control.allocation=heuristic"), (2, "control.motion=agents")])
def test_the_workers_numbers_are_the_inline_ones(seeds, control):
    run = to_run_config(compose_run(control, "train.final_eval_envs=3"))
    torch.manual_seed(7)
    env = periodic_env(run, seeds)
    actor = build_loss(env, run.algo, run.train, control_split(run.control, run.scenario), seeds=seeds).actor_network
    with EvaluationWorker(run, seeds) as worker:
        assert worker.wait_until_begun(120), worker.failure
        worker.submit("a frame", actor.state_dict())
        found = worker.policy("a frame", wait=True)
        references = worker.reference_results()
    assert found == periodic_evaluation(actor, env, run, seeds)  # every metric of every seed, exactly
    assert len(found) == seeds
    assert references == reference_evaluations(reference_env(run), control_split(run.control, run.scenario), 10_000)


# the single run is the batched one's code at S=1 (no branch on the seed count): slow only
@pytest.mark.parametrize(
    "batch", [pytest.param([], marks=pytest.mark.slow), ["train.seeds=2"]], ids=["single", "batched"]
)
def test_a_run_with_the_worker_is_the_run_without(tmp_path, monkeypatch, batch):
    # the cache of references off: the beside run must take them from its worker, not from this run
    no_cache = "train.reference_cache=false"
    inline = train(compose_run(*batch, "train.evaluation_worker=false", no_cache), tmp_path / "inline")
    monkeypatch.setattr(experiment, "EvaluationWorker", BegunWorker)
    BegunWorker.delivered, inline_calls = [], []
    original = rows_module.periodic_evaluation
    monkeypatch.setattr(rows_module, "periodic_evaluation", lambda *a: inline_calls.append(1) or original(*a))
    beside = train(compose_run(*batch, no_cache), tmp_path / "beside")
    # every periodic evaluation (frames 4 and 8) and the references came from the worker, and the
    # run computed none itself (the last one too: its row is written before the worker is closed)
    assert BegunWorker.delivered.count("policy") == 2 and "references" in BegunWorker.delivered
    assert inline_calls == []
    folders = ["."] if not batch else ["seed0", "seed1"]
    for folder in folders:
        assert rows(tmp_path / "beside" / folder) == rows(tmp_path / "inline" / folder)
        summaries_alike(
            json.loads((tmp_path / "beside" / folder / "summary.json").read_text()),
            json.loads((tmp_path / "inline" / folder / "summary.json").read_text()),
        )
    assert beside["final_eval"] == inline["final_eval"]


def test_the_run_takes_the_workers_references(tmp_path, monkeypatch):
    """A worker that begins at once, sends made-up references and exits: they are the summary's
    (the periodic evaluation it then owes, at the last frame, the run computes itself)."""
    made_up = {name: {"steady_reward": 1000.0 + i, "reward": 0.0} for i, name in enumerate(REFERENCES)}
    fake_worker(monkeypatch, BEGUN + message_code(("references", made_up)))
    summary = train(compose_run("train.eval_every_decisions=4000"), tmp_path)
    assert summary["heuristic_policy_eval"]["steady_reward"] == 1000.0
    assert summary["random_policy_eval"]["steady_reward"] == 1002.0


@pytest.mark.parametrize(
    ("code", "note"),
    [
        ("import time; time.sleep(600)", None),  # never begins: killed, no note
        # the same path as "failed" but for the note's words: slow only
        pytest.param(
            BEGUN + "sys.exit('the worker ran out of memory')", "the worker ran out of memory", marks=pytest.mark.slow
        ),
        (BEGUN + message_code(("error", "RuntimeError: a broken env")), "failed: RuntimeError: a broken env"),
    ],
    ids=["not-begun", "died", "failed"],
)
def test_a_worker_that_cannot_deliver_leaves_the_run_to_compute_them(tmp_path, monkeypatch, capsys, code, note):
    inline = train(compose_run("train.evaluation_worker=false"), tmp_path / "inline")
    fake_worker(monkeypatch, code)
    summary = train(compose_run(), tmp_path / "beside")
    out = capsys.readouterr().out
    if note is None:
        assert "evaluation worker" not in out
    else:
        assert note in out and "computes the rest of its evaluations itself" in out
    assert rows(tmp_path / "beside") == rows(tmp_path / "inline")
    for name in REFERENCES:
        assert summary[f"{name}_policy_eval"] == inline[f"{name}_policy_eval"]


# the single run is the batched one's code at S=1 (no branch on the seed count): slow only
@pytest.mark.parametrize(
    "batch", [pytest.param([], marks=pytest.mark.slow), ["train.seeds=2"]], ids=["single", "batched"]
)
def test_a_checkpoint_holds_the_pending_rows_and_a_resume_finishes_them(tmp_path, monkeypatch, batch):
    """A checkpoint written while its frame's evaluation is in the worker holds that frame's row
    and the actor's weights, and does not wait: a resume (here without a worker) evaluates them and
    ends with the uninterrupted run's rows."""
    full = train(compose_run(*batch, "train.evaluation_worker=false"), tmp_path / "full")
    # begins, takes the first request, answers nothing for 3 s, exits: the run computes it itself
    take_request = "import struct, time; sys.stdin.buffer.read(struct.unpack('>Q', sys.stdin.buffer.read(8))[0]); "
    fake_worker(monkeypatch, BEGUN + take_request + "time.sleep(3)")
    train(compose_run(*batch), tmp_path / "part", stop_after_frames=4)
    folder = "." if not batch else "seed1"
    last = tmp_path / "part" / folder / "checkpoints" / "last.pt"
    state = checkpoint.load(last)
    assert [row["frame"] for row in state["rows"]] == [1, 2, 3]
    (held,) = state["held_rows"]
    assert held["frame"] == 4 and "eval/reward" not in held["rows"][0] and held["actor_state"]
    if not batch:
        resumed = train(compose_run(f"resume={last}", "train.evaluation_worker=false"), tmp_path / "resumed")
        assert rows(tmp_path / "resumed") == rows(tmp_path / "full")
        assert resumed["final_eval"] == full["final_eval"]
        return
    # seed 1's part, as a single run holds it: it resumes as one (a single run's last bits differ
    # from a batched one's, so here its rows are checked for their evaluations, not against the batch)
    train(compose_run(f"resume={last}", "seed=1", "train.evaluation_worker=false"), tmp_path / "resumed")
    lines = (tmp_path / "resumed" / "metrics.csv").read_text().splitlines()
    header, values = lines[0].split(","), [line.split(",") for line in lines[1:]]
    evaluated = [row[header.index("frame")] for row in values if row[header.index("eval/reward")]]
    assert evaluated == ["4", "8"]


def test_a_stop_while_waiting_stops_and_close_kills_the_worker(monkeypatch):
    fake_worker(monkeypatch, BEGUN + "import time; time.sleep(600)")
    worker = EvaluationWorker(to_run_config(compose_run()))
    assert worker.wait_until_begun(60)
    with pytest.raises(EvaluationStopped):
        worker.reference_results(should_stop=lambda: True)
    assert worker.policy("a frame", wait=False) is None
    worker.close()
    assert worker.process.returncode == -9


def test_a_worker_needs_cores_for_as_many_threads_as_the_run():
    assert evaluation_worker.no_room(1, 2) is None and evaluation_worker.no_room(4, 8) is None
    why = evaluation_worker.no_room(2, 2)
    assert "2 torch threads" in why and "share 2 cores" in why and "train.threads=1 leaves it room" in why
    assert "train.threads" not in evaluation_worker.no_room(1, 1)  # one core: no thread count leaves room
    assert 1 <= evaluation_worker.available_cores() <= (os.cpu_count() or 1)


@pytest.mark.parametrize("worker", [True, False])
def test_a_run_without_a_core_for_the_worker_does_not_start_it(tmp_path, monkeypatch, capsys, worker):
    """Two torch threads on two cores: no worker (it would fight the run for them), one line saying
    so when the worker was asked for; the evaluations are the run's own."""

    def no_worker(*args):
        raise AssertionError("a worker was started")

    monkeypatch.setattr(experiment, "EvaluationWorker", no_worker)
    monkeypatch.setattr(experiment, "available_cores", lambda: 2)
    summary = train(compose_run("train.threads=2", f"train.evaluation_worker={worker}"), tmp_path)
    out = capsys.readouterr().out
    assert ("the evaluation worker is not started: the run's 2 torch threads" in out) == worker
    assert "eval/reward" in (tmp_path / "metrics.csv").read_text().splitlines()[0]
    assert summary["heuristic_policy_eval"]["steady_reward"] is not None
