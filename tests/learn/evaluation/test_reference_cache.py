"""The references from a cache (``uavvlc/learn/evaluation/reference_cache.py``): a second run of the
same evaluation setting reads them instead of computing them (the same numbers), a change of any
part of the key computes them afresh, a broken file is ignored, and writers racing leave a whole
file; the final evaluation's progress counts its steps."""

import json
import threading

import pytest

from runs import compose_run
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.evaluation import reference_cache
from uavvlc.learn.evaluation.progress import FinalProgress
from uavvlc.learn.evaluation.reference_cache import cache_dir, cached_references, reference_key, store_references
from uavvlc.learn.run import experiment
from uavvlc.train import train

REFERENCES = ("heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval")


# without the worker the references are computed in the run's process (the simpler path): slow only
@pytest.mark.parametrize("worker", [True, pytest.param(False, marks=pytest.mark.slow)], ids=["worker", "no_worker"])
def test_a_second_run_reads_the_references_and_they_are_the_same(tmp_path, monkeypatch, worker):
    overrides = (f"train.evaluation_worker={worker}",)
    first = train(compose_run(*overrides), tmp_path / "first")
    assert len(list(cache_dir().glob("*.json"))) == 1

    def computed(*args, **kwargs):
        raise AssertionError("the references were computed, not read")

    monkeypatch.setattr(experiment, "reference_evaluations", computed)
    second = train(compose_run(*overrides, "seed=1"), tmp_path / "second")  # the seed is not in the key
    for key in REFERENCES:
        assert second[key] == first[key]
    with pytest.raises(AssertionError, match="computed, not read"):  # off: computed (here: refused)
        train(compose_run(*overrides, "train.reference_cache=false", "train.evaluation_worker=false"), tmp_path / "off")


def test_every_part_of_the_key_changes_it(monkeypatch):
    base = to_run_config(compose_run())
    keys = {reference_key(base)}
    for override in (
        "scenario.alpha=0.5",
        "control.allocation=heuristic",
        "train.final_eval_envs=3",
        "train.eval_seed=7",
    ):
        keys.add(reference_key(to_run_config(compose_run(override))))
    assert reference_key(to_run_config(compose_run("seed=5", "algo=masac"))) == reference_key(base)
    monkeypatch.setattr(reference_cache, "code_digest", lambda: "another code")
    keys.add(reference_key(base))
    assert len(keys) == 6


def test_a_broken_or_partial_file_is_not_read_and_racing_writers_leave_a_whole_one():
    run = to_run_config(compose_run())
    references = {
        name: {"reward": float(i), "steady_reward": -float(i)}
        for i, name in enumerate(("heuristic", "ceiling", "random"))
    }
    path = cache_dir() / f"{reference_key(run)}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('{"heuristic": {"reward": 1')  # cut
    assert cached_references(run) is None
    path.write_text(json.dumps({"heuristic": {}}))  # not every reference
    assert cached_references(run) is None
    writers = [threading.Thread(target=store_references, args=(run, references)) for _ in range(8)]
    for writer in writers:
        writer.start()
    for writer in writers:
        writer.join()
    assert cached_references(run) == references
    assert list(cache_dir().glob("*.tmp")) == []


def test_the_final_evaluations_progress_counts_its_steps(capsys):
    run = to_run_config(compose_run())  # progress=false: one line at the start
    asked = []
    with FinalProgress(run, "the learned policy", 3) as progress:
        ask = progress.ticking(lambda: asked.append(1) or len(asked) > 4)
        answers = [ask() for _ in range(5)]
    assert answers == [False, False, False, False, True]
    assert progress.steps == 3 * run.scenario.decisions_per_episode
    assert (
        "final evaluation of the learned policy: one 5-frame episode on each of 2 held-out scenarios"
        in capsys.readouterr().out
    )
