"""The placement bound in a sweep's report (``uavvlc/report/bound.py``, SPEC 8c): for each reference
setting the heuristic and the setting's best learned run, computed once into placement_bound.json,
read back by the report; the learned row is its checkpoint's policy, the heuristic's the setting's
own scenario and held-out scenarios."""

from __future__ import annotations

import json

import pytest
import yaml

from reports import motion_sweep, write_job
from runs import compose_run
from uavvlc.learn.evaluation.placement import BoundSearch
from uavvlc.report import build_report, fmt, read_sweep
from uavvlc.report.bound import BOUND_FILE, bound_plan, compute_bounds, current_bounds, read_bounds
from uavvlc.report.markdown import main
from uavvlc.train import train

SMALL_SEARCH = BoundSearch(candidates=4, rounds=1)
SHORT = {"frames_per_episode": 3}  # one steady frame: one instant


def short_motion_sweep(root):
    """motion_sweep with episodes short enough for a bound in a second."""
    motion_sweep(root, [-1.0, -0.5], [-1.2, -0.9])
    for config in root.glob("*/config.yaml"):
        cfg = yaml.safe_load(config.read_text())
        cfg["scenario"] |= SHORT
        config.write_text(yaml.safe_dump(cfg))
    return root


def test_the_bound_file_holds_the_heuristic_per_setting_and_the_best_run_without_its_checkpoint(tmp_path):
    sweep = read_sweep(short_motion_sweep(tmp_path))
    logged = []
    compute_bounds(sweep, SMALL_SEARCH, log=logged.append)
    entries = read_bounds(tmp_path)
    heuristic = [e for e in entries if e["policy"] == "heuristic"]
    learned = [e for e in entries if e["policy"] == "learned"]
    assert len(heuristic) == len(learned) == 3  # one per motion model
    for entry in heuristic:
        bound = entry["bound"]
        assert bound["candidates"] == 4 and bound["rounds"] == 1 and bound["scenarios"] == 2
        assert bound["best_hover"]["mean"] >= bound["hover_at_heuristic_targets"]["mean"] - 1e-9
    # the best seed on the steady reward: seed 1 of constant acceleration (-0.5); no checkpoint kept
    best = next(e for e in learned if "constant_acceleration" in e["label"])
    assert best["bound"] is None and best["steady_reward"] == -0.5 and best["run_label"].endswith("seed 1")
    # computed once: a second call computes nothing, another search recomputes
    logged.clear()
    compute_bounds(sweep, SMALL_SEARCH, log=logged.append)
    assert not [line for line in logged if "no checkpoint" not in line]
    compute_bounds(sweep, BoundSearch(candidates=5, rounds=1), log=logged.append)
    assert all(e["bound"]["candidates"] == 5 for e in read_bounds(tmp_path) if e["bound"])


def test_a_new_best_run_replaces_the_old_ones_row(tmp_path):
    short_motion_sweep(tmp_path)
    compute_bounds(read_sweep(tmp_path), SMALL_SEARCH, log=lambda line: None)
    overrides = ["scenario.motion=constant_acceleration", "seed=2", "+experiment=motion", "budget=quick"]
    name = "6_" + ",".join(overrides)
    write_job(tmp_path, name, overrides, seed=2, experiment="motion", final={"reward": 0.25})
    config = tmp_path / name / "config.yaml"
    cfg = yaml.safe_load(config.read_text())
    cfg["scenario"] |= SHORT | {"motion": "constant_acceleration"}
    config.write_text(yaml.safe_dump(cfg))
    sweep = read_sweep(tmp_path)
    assert len(current_bounds(sweep)) == 5  # the old best of constant acceleration is not shown
    compute_bounds(sweep, SMALL_SEARCH, log=lambda line: None)
    runs = [e["run"] for e in read_bounds(tmp_path) if e["policy"] == "learned"]
    assert name in runs and not [r for r in runs if r.startswith("1_")] and len(runs) == 3


def test_the_heuristics_row_is_its_evaluation_in_the_settings_own_scenario(tmp_path):
    """The bound's steady reward of the heuristic is the heuristic's [D14] evaluation on the job's
    scenario and held-out seed: a bound made in another scenario would differ."""
    from uavvlc.config import ScenarioConfig
    from uavvlc.env import UavVlcEnv
    from uavvlc.learn.evaluation.episodes import evaluate, make_policy

    sweep = read_sweep(short_motion_sweep(tmp_path))
    compute_bounds(sweep, SMALL_SEARCH, log=lambda line: None)
    for entry in (e for e in read_bounds(tmp_path) if e["policy"] == "heuristic"):
        scenario = ScenarioConfig.from_node(json.loads(entry["setting"])["scenario"])
        env = UavVlcEnv(scenario, batch_size=2, seed=10000)
        steady = evaluate(make_policy("heuristic", env, seed=10000), env, 10000)["steady_reward"]
        assert entry["bound"]["policy_steady"]["mean"] == pytest.approx(steady, rel=1e-5)
    motions = {json.loads(e["setting"])["scenario"]["motion"] for e in read_bounds(tmp_path)}
    assert motions == {"constant_acceleration", "constant_velocity", "constant_velocity_bounded"}


def test_the_report_shows_the_bound_and_says_how_to_compute_it_when_absent(tmp_path):
    short_motion_sweep(tmp_path)
    md = build_report(tmp_path, trajectory=False).read_text()
    assert f"python -m uavvlc.report {tmp_path} --bound` computes it" in md
    main([str(tmp_path), "--bound", "--bound-candidates", "4", "--bound-rounds", "1", "--no-trajectory"])
    md = (tmp_path / "report.md").read_text()
    table = md.split("### The placement bound", 1)[1].split("\n\n")[2]
    rows = [line for line in table.splitlines() if line.startswith("| scenario.motion=")]
    assert len(rows) == 6  # 3 settings x (heuristic, the best run)
    heuristic = next(e for e in read_bounds(tmp_path) if e["policy"] == "heuristic")
    best = f"| {fmt(heuristic['bound']['best_hover']['mean'])} ± "
    assert any(best in row for row in rows if "| heuristic |" in row)
    assert "| setting | policy | its steady reward (eval) | the policy, where its UAVs are |" in md
    assert sum("its checkpoint was not kept" in row for row in rows) == 3


def test_a_too_small_search_is_refused_before_any_work(tmp_path, capsys):
    short_motion_sweep(tmp_path)
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--bound", "--bound-candidates", "1"])
    assert "--bound-candidates=1 (allowed >= 2)" in capsys.readouterr().err
    assert not (tmp_path / BOUND_FILE).exists() and not (tmp_path / "report.md").exists()


def test_the_learned_row_is_the_checkpoints_policy(tmp_path):
    """A real tiny run: the learned entry's steady reward at the bound is the run's own final
    evaluation (the same held-out scenarios and policy), and the file says so after a copy
    without checkpoints (the report of docs/results reads the file)."""
    job = tmp_path / "sweep" / "0_algo=modified"
    summary = train(compose_run("algo=modified", "scenario.frames_per_episode=3"), job)
    sweep = read_sweep(tmp_path / "sweep")
    plan = bound_plan(sweep)
    assert [e["policy"] for e in plan] == ["heuristic", "learned"]
    compute_bounds(sweep, SMALL_SEARCH, log=lambda line: None)
    learned = next(e for e in read_bounds(tmp_path / "sweep") if e["policy"] == "learned")
    steady = summary["final_eval"]["steady_reward"]
    assert learned["bound"]["policy_steady"]["mean"] == pytest.approx(steady, rel=1e-5)
    assert learned["steady_reward"] == pytest.approx(steady)
    heuristic = summary["heuristic_policy_eval"]["steady_reward"]
    assert learned["bound"]["policy_steady"]["mean"] != pytest.approx(heuristic, rel=1e-5)


def test_a_parent_folder_takes_the_bounds_its_parts_computed(tmp_path):
    """A sweep run in parts: the parent's --bound computes nothing its parts' files already hold,
    and its rows are theirs (the runs' folders made relative to the parent)."""
    short_motion_sweep(tmp_path / "part_a")
    compute_bounds(read_sweep(tmp_path / "part_a"), SMALL_SEARCH, log=lambda line: None)
    logged = []
    compute_bounds(read_sweep(tmp_path), SMALL_SEARCH, log=logged.append)
    assert not [line for line in logged if "no checkpoint" not in line]  # nothing computed again
    part = {e["label"]: e["bound"] for e in read_bounds(tmp_path / "part_a") if e["policy"] == "heuristic"}
    parent = {e["label"]: e["bound"] for e in read_bounds(tmp_path) if e["policy"] == "heuristic"}
    assert parent == part and len(parent) == 3
    assert all(e["run"].startswith("part_a/") for e in read_bounds(tmp_path) if e["policy"] == "learned")
