"""The learning ladder's tables [D16] (``uavvlc/report/ladder.py``): the closure formula on made-up
numbers; per rung and seed, the learned policy beside its references at the heuristic's best
margin, and the verdict."""

import json
import math

import pytest

from uavvlc.report import ladder as ladder_report


def test_closure_formula_on_made_up_numbers():
    assert ladder_report.closure(0.5, 0.0, 1.0) == 0.5
    assert ladder_report.closure(-0.005, -0.005, 0.106) == 0.0
    assert ladder_report.closure(0.106, -0.005, 0.106) == pytest.approx(1.0)
    assert ladder_report.closure(-1.0, -0.005, 0.106) == pytest.approx((-1.0 + 0.005) / 0.111)
    assert ladder_report.closure(0.3, 0.2, 0.2) is None and ladder_report.closure(None, 0.0, 1.0) is None


def fake_job(folder, rung, seed, learned, ceiling, random):
    folder.mkdir(parents=True)
    (folder / ".hydra").mkdir()
    (folder / ".hydra" / "overrides.yaml").write_text(f"- scenario={rung}\n- seed={seed}\n- +experiment=ladder\n")
    (folder / "config.yaml").write_text(f"seed: {seed}\nexperiment: ladder\n")

    def block(steady, episode):
        return {"steady_reward": steady, "reward": episode}

    summary = {
        "frames": 10,
        "checkpoint": str(folder / "checkpoints" / "final.pt"),
        "final_eval": block(*learned),
        "ceiling_policy_eval": block(*ceiling),
        "random_policy_eval": block(*random),
        "heuristic_policy_eval": block(9.0, 9.0),  # the run's own (margin 10 m) heuristic: not the bar
    }
    (folder / "summary.json").write_text(json.dumps(summary))


def test_a_gap_below_min_gap_leaves_the_closure_and_the_verdict_undefined(tmp_path):
    """A heuristic 0.004 above the ceiling: nothing to close; the verdict says so, never "sound"."""
    fake_job(tmp_path / "0_a", "L1", 0, learned=(0.003, 0.0), ceiling=(0.0, -0.1), random=(-1.0, -1.1))
    scan = {0.0: {"steady_reward": 0.004, "reward": 0.1}}
    rows = ladder_report.write_tables(tmp_path, {"L1": scan}, "python -m uavvlc.ladder", 0.9, min_gap=0.01)
    assert "steady_closure_ceiling" in rows[0].undefined and "steady_closure_ceiling" not in rows[0].values
    assert rows[0].values["steady_closure_random"] == pytest.approx(1.003 / 1.004)  # that gap is wide
    assert ladder_report.sound(rows, 0.9) is None
    text = (tmp_path / "ladder.md").read_text()
    assert "all undefined (no ceiling-to-heuristic gap)" in text and "| undefined |" in text
    assert "all sound" not in text
    assert "undefined" in (tmp_path / "ladder.csv").read_text().splitlines()[1]
    # without the rule the same numbers read as 75% closed
    rows = ladder_report.write_tables(tmp_path, {"L1": scan}, "python -m uavvlc.ladder", 0.7, min_gap=0.0)
    assert rows[0].values["steady_closure_ceiling"] == pytest.approx(0.75) and ladder_report.sound(rows, 0.7)


def test_ladder_table_rows_closures_best_margin_and_verdict(tmp_path):
    fake_job(tmp_path / "0_a", "L1", 0, learned=(0.35, 0.0), ceiling=(0.0, -0.1), random=(-1.0, -1.1))
    fake_job(tmp_path / "1_b", "L1", 1, learned=(0.39, 0.05), ceiling=(0.0, -0.1), random=(-1.0, -1.1))
    scan = {0.0: {"steady_reward": 0.4, "reward": 0.1}, 10.0: {"steady_reward": 0.3, "reward": 0.2}}
    rows = ladder_report.write_tables(tmp_path, {"L1": scan}, "python -m uavvlc.ladder rungs=L1", 0.9)
    assert [(r.rung, r.seed, r.margin) for r in rows] == [("L1", 0, 0.0), ("L1", 1, 0.0)]
    assert rows[0].values["steady_heuristic"] == 0.4  # the best margin's, not the run's own heuristic
    assert rows[0].values["steady_closure_ceiling"] == pytest.approx(0.35 / 0.4)
    assert rows[1].values["steady_closure_random"] == pytest.approx(1.39 / 1.4)
    assert rows[0].values["episode_closure_ceiling"] == pytest.approx(0.1 / 0.2)
    assert not ladder_report.sound(rows, 0.9) and ladder_report.sound(rows, 0.85)
    text = (tmp_path / "ladder.md").read_text()
    assert "python -m uavvlc.ladder rungs=L1" in text and "not sound" in text and "0.4 (0)" in text
    csv_rows = (tmp_path / "ladder.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + 2 + 2  # header, two seeds, the rung's mean and half-width
    mean = dict(zip(csv_rows[0].split(","), csv_rows[3].split(","), strict=True))
    assert mean["seed"] == "mean" and float(mean["steady_learned"]) == pytest.approx(0.37)
    half = dict(zip(csv_rows[0].split(","), csv_rows[4].split(","), strict=True))
    assert float(half["steady_learned"]) == pytest.approx(12.706 * 0.02 * math.sqrt(2) / math.sqrt(2), rel=1e-3)
