"""One training run end to end (``uavvlc/learn/run/experiment.py``): every system baseline, and the
SAC and PPO families; a seeded run repeats exactly; a resumed run (the paper's family with and
without the designs that keep state, SAC, PPO mid-rollout) ends with the numbers of an
uninterrupted one; periodic evaluations come every ``train.eval_every_decisions`` whatever the time
scale; a NaN loss stops the run naming it, with finite weights in ``last_good.pt`` and a summary."""

import json

import pytest
import torch

from helpers import poison_critic_loss
from runs import LOSS_COLUMN, NEW, TINY_16, compose_run, ends_beside_the_references, resumes_exactly, rows, run_cli
from uavvlc.learn.records import checkpoint
from uavvlc.train import train


@pytest.mark.parametrize(
    "overrides",
    [
        ["algo=modified", "scenario.comp=false"],
        ["algo=modified", "scenario.motion=constant_velocity"],
        ["algo=modified", "algo.twin_local_critic=true"],
    ],
    ids=["no_comp", "constant_velocity", "twin_local_critic"],
)
def test_every_baseline_runs_end_to_end(tmp_path, overrides):
    """The system baselines end to end (each algorithm's own run: tests/test_stored_numbers.py)."""
    summary = train(compose_run(*overrides), tmp_path)
    assert summary["frames"] == 8 and summary["decisions"] == 320
    assert summary["updates"] == 28  # 0.1 per decision from the frame that completes the 80 random ones: 7 x 4
    table = rows(tmp_path)
    assert len(table) == 8
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["final_eval"]["reward"] == pytest.approx(summary["final_eval"]["reward"])
    assert (tmp_path / "checkpoints" / "final.pt").is_file()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0]
    for column in (
        "train/reward",
        "train/total_rate_mbps",
        "train/total_power_w",
        "train/loss_local_critic",
        "eval/reward",
    ):
        assert column in header
    if "algo=modified" in overrides:
        assert "train/loss_global_critic" in header


def test_seeded_run_repeats_exactly(tmp_path):
    train(compose_run("seed=3"), tmp_path / "a")
    train(compose_run("seed=3"), tmp_path / "b")
    train(compose_run("seed=4"), tmp_path / "c")
    assert rows(tmp_path / "a") == rows(tmp_path / "b")
    assert rows(tmp_path / "a") != rows(tmp_path / "c")


# the designs with state of their own: n-step windows pending, demonstrations in a replay of their own
RESUMED_DESIGNS = {
    "paper": [],
    "designs": [
        "train.n_step=3",
        "design.demonstrations=40",
        "design.bc_weight=1.0",
        "design.waypoint=users",
        "design.relative_features=true",
        "control.allocation=heuristic",
    ],
}


@pytest.mark.parametrize("design", list(RESUMED_DESIGNS))
def test_resume_equals_uninterrupted(tmp_path, design):
    extra = RESUMED_DESIGNS[design]
    full = train(compose_run(*extra), tmp_path / "full")
    train(compose_run(*extra), tmp_path / "part", stop_after_frames=4)
    last = tmp_path / "part" / "checkpoints" / "last.pt"
    assert checkpoint.load(last)["progress"]["frame"] == 4
    resumed = train(compose_run(f"resume={last}", *extra), tmp_path / "resumed")
    assert rows(tmp_path / "resumed") == rows(tmp_path / "full")
    assert resumed["final_eval"] == full["final_eval"]
    loaded = [checkpoint.load(tmp_path / d / "checkpoints" / "final.pt")["loss"] for d in ("full", "resumed")]
    for key in loaded[0].keys():
        assert torch.equal(loaded[0][key], loaded[1][key]), key


@pytest.mark.parametrize("algo", ["masac", "mappo"])
def test_a_resumed_run_ends_with_the_numbers_of_an_uninterrupted_one(tmp_path, algo):
    extra = [f"algo={algo}", *NEW[algo], "train.checkpoint_every_decisions=120"]
    full, _ = resumes_exactly(tmp_path, *extra)  # stopped after frame 3: mid-rollout for mappo
    ends_beside_the_references(full, tmp_path / "full", LOSS_COLUMN["sac" if "sac" in algo else "ppo"])
    loaded = [checkpoint.load(tmp_path / d / "checkpoints" / "final.pt")["loss"] for d in ("full", "resumed")]
    assert all(torch.equal(loaded[0][key], loaded[1][key]) for key in loaded[0])


def evaluation_frames(folder) -> list[int]:
    lines = (folder / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    frame, reward = header.index("frame"), header.index("eval/reward")
    return [int(row.split(",")[frame]) for row in lines[1:] if row.split(",")[reward]]


@pytest.mark.parametrize("per_frame", [10, 1])
def test_periodic_evaluations_come_every_eval_every_decisions_whatever_the_time_scale(tmp_path, per_frame):
    # 320 decisions of 4 scenarios: 8 frames at 10 decisions a frame, 80 at one; an evaluation at
    # 120 and 240 decisions in either, and the last frame's
    overrides = [f"scenario.decisions_per_frame={per_frame}", "train.total_decisions=320"]
    overrides += ["train.eval_every_decisions=120", "train.updates_per_decision=0.01"]
    train(compose_run(*overrides), tmp_path)
    frames_per_batch = 320 // (4 * per_frame)
    expected = [
        f for f in range(1, frames_per_batch + 1) if (f * 4 * per_frame) // 120 > ((f - 1) * 4 * per_frame) // 120
    ]
    assert evaluation_frames(tmp_path) == sorted({*expected, frames_per_batch})
    assert len(expected) == 2  # 120 and 240 decisions: as many evaluations at either time scale


def test_nan_loss_stops_naming_it_with_last_good_checkpoint(tmp_path, monkeypatch):
    poison_critic_loss(monkeypatch)
    with pytest.raises(RuntimeError, match="loss_local_critic is nan"):
        train(compose_run(), tmp_path)
    saved = checkpoint.load(tmp_path / "checkpoints" / "last_good.pt")
    assert saved["progress"]["updates"] == 5
    assert all(torch.isfinite(v).all() for v in saved["loss"].values() if v.is_floating_point())


def test_a_nan_ends_the_run_with_a_summary_naming_it(tmp_path, monkeypatch):
    from uavvlc.report.sweep import load_job

    poison_critic_loss(monkeypatch)
    message = run_cli("train", monkeypatch, *TINY_16, f"hydra.run.dir={tmp_path}")  # one line, exit status 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == message and "loss_local_critic is nan" in message and "\n" not in message
    assert summary["stopped_by"] is None and summary["checkpoint"].endswith("last_good.pt")
    job = load_job(tmp_path)
    assert job.status == "failed" and "loss_local_critic is nan" in job.note
