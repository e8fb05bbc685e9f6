"""Reading a sweep folder (``uavvlc/report/sweep.py``) on synthetic folders with known numbers: the
final window is the last tenth; parts under one parent read as one sweep; a job folder is counted
once (symlinks) and a seed twice in a variant is flagged; a job with a file it cannot read exactly
(cut, short rows, text, a summary that is not a JSON object, ...) is malformed and none of its
numbers used; a stop in the final evaluation or an error is not ok."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from reports import motion_sweep, table_rows, write_job
from uavvlc import report
from uavvlc.report import build_report, claims_for, final_window_means, read_sweep


def test_final_window_is_the_last_tenth():
    import numpy as np

    curves = {"train/reward": np.arange(1.0, 21.0), "train/outage": np.array([1.0, np.nan, 3.0])}
    means = final_window_means(curves)
    assert means["reward"] == pytest.approx(19.5)  # frames 19, 20
    assert means["outage"] == pytest.approx(3.0)  # max(1, 3 // 10) = 1 frame


def test_sweep_parts_under_one_parent_read_as_one_sweep(tmp_path):
    # a sweep run in parts (README: one swept key fixed per part, each its own multirun folder)
    ca, cv = [-0.90, -0.91, -0.89], [-1.00, -1.01, -0.99]
    whole = read_sweep(motion_sweep(tmp_path / "whole", ca, cv))
    motion_sweep(tmp_path / "parts" / "tmp", ca, cv)
    for job in sorted((tmp_path / "parts" / "tmp").iterdir()):
        part = tmp_path / "parts" / ("part1" if "constant_acceleration" in job.name else "part2")
        part.mkdir(exist_ok=True)
        job.rename(part / job.name)
    (tmp_path / "parts" / "tmp").rmdir()
    parts = read_sweep(tmp_path / "parts")
    assert len(parts.jobs) == len(whole.jobs) == 9
    (claim,) = claims_for(report.EXPERIMENTS["motion"], parts.variants["motion"])
    (expected,) = claims_for(report.EXPERIMENTS["motion"], whole.variants["motion"])
    assert claim.verdict == expected.verdict == "reproduced" and claim.lines == expected.lines


def test_the_report_counts_a_job_folder_once_and_flags_a_seed_twice(tmp_path):
    import shutil

    from reports import motion_sweep
    from uavvlc.report import build_report, read_sweep

    root = motion_sweep(tmp_path / "sweep", [-1.0, -0.9], [-1.1, -1.0])  # 3 variants x seeds 0, 1
    first = sorted(root.iterdir())[0]
    (root / "latest").symlink_to(first)  # a link to one of its job folders
    (root / "loop").symlink_to(root)  # to its own folder, and to the folder above it
    (root / "up").symlink_to(tmp_path)
    sweep = read_sweep(root)
    assert len(sweep.jobs) == 6 and {os.path.realpath(job.path) for job in sweep.jobs} == {
        os.path.realpath(path) for path in root.iterdir() if not path.is_symlink()
    }
    assert all(sorted(job.seed for job in v.ok_jobs) == [0, 1] for vs in sweep.variants.values() for v in vs)
    assert "twice" not in build_report(root, trajectory=False).read_text()
    shutil.copytree(first, root / "9_copy")  # the same variant and seed in a second folder: flagged
    md = build_report(root, trajectory=False).read_text()
    assert f"**seed 0 twice** in `scenario.motion=constant_acceleration`: `{first.name}`, `9_copy`" in md


def test_report_reads_a_summary_that_is_not_a_json_object(tmp_path):
    from uavvlc.report.sweep import load_job

    job = tmp_path / "0_seed=0"
    job.mkdir()
    (job / "summary.json").write_text("[1, 2, 3]")
    loaded = load_job(job)
    assert loaded.status == "malformed" and "not an object" in loaded.note


# files the report cannot read exactly: the job is malformed, none of its numbers used
def _edit_metrics(job: Path, edit) -> None:
    lines = (job / "metrics.csv").read_text().splitlines()
    (job / "metrics.csv").write_text(edit(lines))


def _edit_summary(job: Path, edit) -> None:
    summary = json.loads((job / "summary.json").read_text())
    edit(summary)
    (job / "summary.json").write_text(json.dumps(summary))


def _cell(lines: list[str], row: int, column: int, value: str) -> list[str]:
    cells = lines[row].split(",")
    cells[column] = value
    return lines[:row] + [",".join(cells)] + lines[row + 1 :]


DAMAGES = {
    # a write cut short: the last row's last number shorter ("-0.5" -> "-0."), no line end
    "cut": (lambda job: _edit_metrics(job, lambda lines: "\n".join(lines)[:-2]), "metrics.csv: its last line"),
    "cells": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(lines[:5] + [lines[5][:-5]] + lines[6:]) + "\n"),
        "metrics.csv line 6: 7 cells, the header has 8",
    ),
    "text": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(_cell(lines, 7, 3, "n/a")) + "\n"),
        "metrics.csv line 8, column train/reward: 'n/a' is not a number",
    ),
    "empty": (lambda job: (job / "metrics.csv").write_text(""), "metrics.csv: empty"),
    "rows": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(lines[:-1]) + "\n"),
        "metrics.csv: 19 rows, summary.json says 20 frames",
    ),
    "no_key": (lambda job: _edit_summary(job, lambda s: s.pop("final_eval")), "summary.json: no final_eval"),
    "no_frames": (lambda job: _edit_summary(job, lambda s: s.pop("frames")), "summary.json: no frames"),
    "no_checkpoint": (lambda job: _edit_summary(job, lambda s: s.pop("checkpoint")), "summary.json: no checkpoint"),
    "not_number": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].update(steady_reward="-1.0")),
        "summary.json: final_eval holds values that are not finite numbers (steady_reward)",
    ),
    # round 4 (issue 41): NaN and Infinity are JSON to Python's reader, not numbers to the report
    "nan": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].update(steady_reward=float("nan"))),
        "summary.json: final_eval holds values that are not finite numbers (steady_reward)",
    ),
    "infinity": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].update(reward=float("inf"))),
        "summary.json: final_eval holds values that are not finite numbers (reward)",
    ),
    "trained_string": (
        lambda job: _edit_summary(job, lambda s: s.update(trained="false")),
        "summary.json: trained is 'false', not bool",
    ),
    "updates_float": (
        lambda job: _edit_summary(job, lambda s: s.update(updates=float("inf"))),
        "summary.json: updates is inf, not int",
    ),
    "no_metric": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].pop("steady_reward")),
        "summary.json: final_eval has no steady_reward",
    ),
    "config": (lambda job: (job / "config.yaml").write_text("scenario: [\n"), "config.yaml: unreadable YAML"),
    "overrides": (
        lambda job: (job / ".hydra" / "overrides.yaml").write_text("seed: 0\n"),
        ".hydra/overrides.yaml: a YAML dict, not a list",
    ),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_job_with_a_file_it_cannot_read_exactly_is_malformed(tmp_path, damage):
    from uavvlc.report.sweep import load_job

    job = write_job(tmp_path, "w", ["seed=0"], seed=0, experiment=None)
    assert load_job(job).ok
    edit, note = DAMAGES[damage]
    edit(job)
    loaded = load_job(job)
    assert loaded.status == "malformed" and note in loaded.note, loaded.note
    assert not (loaded.final_eval or loaded.steady_eval or loaded.final_window or loaded.curves or loaded.summary)


def test_a_cut_metrics_row_takes_its_job_out_of_every_number(tmp_path):
    root = motion_sweep(tmp_path / "sweep", [-0.9, -0.7], [-1.0, -1.01])
    job = next(root.glob("1_*"))  # seed 1 of constant_acceleration: its last row cut inside a number
    _edit_metrics(job, lambda lines: "\n".join(lines)[:-2])
    md = build_report(root, trajectory=False).read_text()
    rows = table_rows(md, "motion", "Training final window")
    assert rows["scenario.motion=constant_acceleration"][1] == "1 (seed 0)"
    assert "1 malformed (seed 1)" in rows["scenario.motion=constant_acceleration"][2]
    assert rows["scenario.motion=constant_acceleration"][3].startswith("-0.9 ")  # seed 0's alone
    assert f"`{job.name}` (seed 1): malformed; metrics.csv: its last line has no line end" in md


def test_stops_in_the_final_evaluation_and_errors_are_not_ok(tmp_path):
    from uavvlc.report.sweep import load_job

    job = write_job(tmp_path, "w", ["seed=0"], seed=0, experiment=None)
    _edit_summary(job, lambda s: s.update(final_eval=None, stopped_by="SIGTERM"))
    loaded = load_job(job)
    assert loaded.status == "incomplete" and "stopped by SIGTERM during the final evaluation" in loaded.note
    _edit_summary(job, lambda s: s.update(stopped_by=None, error="non-finite loss: loss_actor is nan"))
    loaded = load_job(job)
    assert loaded.status == "failed" and "loss_actor is nan" in loaded.note and not loaded.final_window


def test_a_spread_over_one_scenario_may_be_nan_and_the_job_stays_ok(tmp_path):
    from uavvlc.report.sweep import load_job

    job = write_job(tmp_path, "w", ["seed=0"], seed=0, experiment=None)
    _edit_summary(job, lambda s: s["final_eval"].update(reward_sd=float("nan")))
    assert load_job(job).ok


def test_runs_made_before_a_scenario_key_existed_share_the_references_setting_of_its_default(tmp_path):
    """A run whose config lacks a key added later (it ran at the key's default) is in the same
    reference setting as a newer run at that default; a key at another value is another setting."""
    from uavvlc.report.sweep import reference_groups

    for num, (algo, extra) in enumerate([("modified", {}), ("maddpg", {"differentiable": False})]):
        overrides = [f"algo={algo}", "seed=0", "+experiment=algorithms"]
        write_job(tmp_path, f"{num}_j", overrides, seed=0, experiment="algorithms", scenario=extra, algo=algo)
    variants = read_sweep(tmp_path).variants["algorithms"]
    assert [len(jobs) for jobs in reference_groups(variants).values()] == [2]
    overrides = ["algo=ddpg", "seed=0", "+experiment=algorithms"]
    write_job(tmp_path, "2_j", overrides, seed=0, experiment="algorithms", scenario={"alpha": 0.2}, algo="ddpg")
    variants = read_sweep(tmp_path).variants["algorithms"]
    assert sorted(len(jobs) for jobs in reference_groups(variants).values()) == [1, 2]
