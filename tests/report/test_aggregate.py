"""rliable's aggregate and the export (``uavvlc/report/aggregate.py``): the IQM is the mean of the
middle half, the probability of improvement of a variant above every run of another is 1, the
normalized score is the closure from random to the heuristic, and the export loads as rliable's input."""

import json

import numpy as np
import pytest

from reports import motion_sweep
from uavvlc.report.aggregate import aggregate_lines, export, logging_as_it_was, run_scores
from uavvlc.report.markdown import build_report, main
from uavvlc.report.sweep import read_sweep


def test_iqm_probability_of_improvement_and_the_normalized_score(tmp_path):
    root = motion_sweep(tmp_path, ca_rewards=[1.0, 2.0, 3.0, 4.0], cv_rewards=[-4.0, -3.0, -2.0, -1.0])
    (variants,) = read_sweep(root).variants.values()
    ca = next(v for v in variants if "constant_acceleration" in v.label)
    scores = run_scores(ca)
    assert scores["steady_reward"] == [1.0, 2.0, 3.0, 4.0] and scores["seeds"] == [0, 1, 2, 3]
    # random -2, heuristic -1.5 (reports.motion_sweep): (x + 2) / 0.5
    assert scores["normalized"] == pytest.approx([6.0, 8.0, 10.0, 12.0])
    lines = aggregate_lines(variants)
    ca_row = next(line for line in lines if line.startswith(f"| {ca.label} |"))
    assert "| 4 | 2.5 [" in ca_row  # IQM of 1, 2, 3, 4: the mean of 2 and 3
    others = [line for line in lines if line.startswith("| scenario.motion=constant_velocity")]
    assert all("| 0.00 [0.00, 0.00] |" in line for line in others)  # never above any CA run
    state = np.random.get_state()[1].copy()
    for _ in range(3):  # rliable draws from numpy's global generator: seeded, the same report each time
        assert aggregate_lines(variants) == lines
    assert (np.random.get_state()[1] == state).all()  # and the caller's generator as it was


def test_the_report_adds_the_aggregate_and_export_writes_what_rliable_reads(tmp_path):
    root = motion_sweep(tmp_path, ca_rewards=[1.0, 2.0, 3.0], cv_rewards=[0.0, 1.0, 2.0])
    assert "### rliable's aggregate" in build_report(root, trajectory=False).read_text()
    main([str(root), "--no-trajectory", "--export"])
    data = json.loads((root / "rliable_scores.json").read_text())
    scores = {name: np.array(m) for name, m in data["experiments"]["motion"]["steady_reward"].items()}
    assert all(matrix.shape == (3, 1) for matrix in scores.values())
    from rliable import library as rly
    from rliable import metrics

    with logging_as_it_was():  # rliable's first use adds a handler on this test's captured stderr
        point, _ = rly.get_interval_estimates(scores, lambda m: np.array([metrics.aggregate_mean(m)]), reps=50)
    assert sorted(round(float(v[0]), 6) for v in point.values()) == [1.0, 1.0, 2.0]
    assert export(read_sweep(root), tmp_path / "again.json").read_text() == (root / "rliable_scores.json").read_text()


def test_the_aggregate_leaves_the_root_loggers_handlers_as_they_were(tmp_path):
    import logging

    before = list(logging.root.handlers)
    root = motion_sweep(tmp_path, ca_rewards=[1.0, 2.0], cv_rewards=[0.0, 1.0])
    (variants,) = read_sweep(root).variants.values()
    assert aggregate_lines(variants) and logging.root.handlers == before
