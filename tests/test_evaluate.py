"""``python -m uavvlc.evaluate`` (``uavvlc/evaluate.py``): it evaluates the reference policies as
training does, a checkpoint as its training did in its own scenario (overrides on top, F and M
checked), random under partial control; it prints a table and writes ``evaluation.json``; a
float64 scenario evaluates a float64 run and a float32 one; a policy or a checkpoint it cannot
use is named in one line, with nothing written."""

import json
import sys

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import EVAL_SEED, make_env
from runs import compose_run_16, run_cli, wider
from uavvlc import evaluate as evaluate_cli
from uavvlc.config import ConfigError
from uavvlc.env.actions import ControlSplit
from uavvlc.evaluate import run_evaluation
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.episodes import evaluate, make_policy
from uavvlc.learn.records import checkpoint
from uavvlc.learn.records.metrics import ENV_METRICS
from uavvlc.policies import RandomPolicy
from uavvlc.train import train


def compose_evaluate(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=list(overrides))


@pytest.mark.parametrize("policy", ["heuristic", "ceiling", "random"])
def test_cli_evaluates_reference_policies_like_training(tmp_path, policy):
    overrides = [f"policy={policy}", "envs=3", "scenario.frames_per_episode=2", "scenario.decisions_per_frame=5"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*overrides), tmp_path, overrides)
    saved = json.loads((tmp_path / "evaluation.json").read_text())
    assert saved == json.loads(json.dumps(result))
    for name in ENV_METRICS:  # episode and steady-state means with their spread over the scenarios
        assert {name, f"{name}_sd", f"steady_{name}", f"steady_{name}_sd"} <= set(saved["metrics"])
    assert saved["metrics"]["scenarios"] == 3 and saved["frames"] == 2 and saved["decisions_per_scenario"] == 10
    assert saved["policy"] == policy and saved["scenario_source"] == "config"
    env = make_env(3, decisions_per_frame=5, frames_per_episode=2)
    assert saved["metrics"] == evaluate(make_policy(policy, env, seed=EVAL_SEED), env, EVAL_SEED)


def test_cli_main_prints_a_table_and_writes_evaluation_json(tmp_path, monkeypatch, capsys):
    argv = [
        "uavvlc.evaluate",
        "policy=heuristic",
        "envs=2",
        "scenario.frames_per_episode=1",
        f"hydra.run.dir={tmp_path}",
    ]
    monkeypatch.setattr(sys, "argv", argv)
    evaluate_cli.main()
    printed = capsys.readouterr().out
    assert "| reward |" in printed and "| outage |" in printed
    assert json.loads((tmp_path / "evaluation.json").read_text())["envs"] == 2


def test_cli_rejects_an_unknown_policy(tmp_path):
    with pytest.raises(ConfigError, match="allowed random, heuristic, ceiling, checkpoint:PATH"):
        evaluate_cli.run_evaluation(compose_evaluate("policy=greedy"), tmp_path)


def test_cli_evaluates_a_checkpoint_as_training_did_in_the_checkpoints_scenario(tmp_path):
    trained = [
        "train.total_decisions=80",
        "train.num_envs=4",
        "train.init_random_decisions=40",
        "train.updates_per_decision=0.1",
        "train.batch_size=16",
        "train.buffer_size=200",
        "train.actor_hidden=[16]",
        "train.local_critic_hidden=[16]",
        "train.global_critic_hidden=[16]",
        "train.eval_envs=2",
        "train.final_eval_envs=2",
        "scenario.num_uavs=2",
        "scenario.num_users=4",
        "scenario.decisions_per_frame=5",
        "scenario.frames_per_episode=2",
        "scenario.alpha=0.6",
        "progress=false",
    ]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        summary = train(compose(config_name="config", overrides=trained), tmp_path / "run")
    spec = f"policy=checkpoint:{summary['checkpoint']}"
    same = [spec, "envs=2", f"seed={EVAL_SEED}"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*same), tmp_path / "eval", same)
    assert result["scenario_source"] == "checkpoint"
    assert (result["scenario"]["num_uavs"], result["scenario"]["alpha"]) == (2, 0.6)
    assert result["metrics"] == pytest.approx(summary["final_eval"], rel=1e-6)
    # the references of the training summary are the CLI's reference policies
    rand = ["policy=random", "envs=2", "scenario.num_uavs=2", "scenario.num_users=4"]
    rand += ["scenario.decisions_per_frame=5", "scenario.frames_per_episode=2", "scenario.alpha=0.6"]
    for name in ("random", "heuristic"):
        args = [f"policy={name}", *rand[1:]]
        reference = evaluate_cli.run_evaluation(compose_evaluate(*args), tmp_path / name, args)
        assert reference["metrics"] == pytest.approx(summary[f"{name}_policy_eval"], rel=1e-6)
    # overrides apply on top of the checkpoint's scenario; F and M must match its networks
    changed = [*same, "scenario.alpha=1.0"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*changed), tmp_path / "eval2", changed)
    assert (result["scenario"]["num_uavs"], result["scenario"]["alpha"]) == (2, 1.0)
    assert result["scenario_source"] == "checkpoint, with scenario.alpha=1.0"  # the header says so too
    wrong = [*same, "scenario.num_uavs=3"]
    with pytest.raises(ConfigError, match="trained for num_uavs=2, num_users=4"):
        evaluate_cli.run_evaluation(compose_evaluate(*wrong), tmp_path / "eval3", wrong)


def test_evaluate_cli_random_under_partial_control_and_refusals(tmp_path):
    from uavvlc import evaluate as evaluate_cli
    from uavvlc.learn.evaluation.episodes import evaluate

    def composed(*overrides):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            return compose(config_name="evaluate", overrides=list(overrides))

    base = ["envs=2", "scenario.num_uavs=2", "scenario.num_users=3", "scenario.frames_per_episode=2"]
    overrides = ["policy=random", "control.allocation=heuristic", *base]
    result = evaluate_cli.run_evaluation(composed(*overrides), tmp_path, overrides)
    assert result["control"] == {"motion": "agents", "allocation": "heuristic"}
    env = with_control(
        make_env(2, num_uavs=2, num_users=3, frames_per_episode=2), ControlSplit(3, "agents", "heuristic")
    )
    assert result["metrics"] == evaluate(RandomPolicy(env, seed=10_000), env, 10_000)
    overrides = ["policy=heuristic", "control.motion=heuristic", *base]
    with pytest.raises(ConfigError, match="applies to policy=random"):
        evaluate_cli.run_evaluation(composed(*overrides), tmp_path, overrides)


def evaluate_config(policy, *overrides):
    from hydra import compose, initialize_config_dir

    from uavvlc.train import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=[f"policy={policy}", "envs=2", *overrides])


def test_float64_scenarios_train_and_evaluate(tmp_path):
    summary = train(compose_run_16("scenario.dtype=float64"), tmp_path / "run")
    assert summary["final_eval"] is not None and summary["updates"] == 28
    final = tmp_path / "run" / "checkpoints" / "final.pt"
    weights = checkpoint.load(final)["loss"]
    assert {v.dtype for v in weights.values() if v.is_floating_point()} == {torch.float64}
    for policy, overrides in (
        (final, []),
        (tmp_path / "float32" / "checkpoints" / "last.pt", ["scenario.dtype=float64"]),
    ):
        if not policy.is_file():  # a float32 run, evaluated in float64 physics
            train(compose_run_16("train.evaluation_worker=false"), policy.parents[1], stop_after_frames=4)
        result = run_evaluation(evaluate_config(f"checkpoint:{policy}", *overrides), tmp_path / "eval", overrides)
        assert result["scenario"]["dtype"] == "float64" and result["metrics"]["scenarios"] == 2
        assert json.loads((tmp_path / "eval" / "evaluation.json").read_text())["policy"] == f"checkpoint:{policy}"


def test_evaluate_names_a_checkpoint_it_cannot_use(tmp_path, monkeypatch, stopped):
    saved = checkpoint.load(stopped)
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "cut.pt").write_bytes(stopped.read_bytes()[:5000])
    torch.save(saved | {"config": wider(saved["config"])}, tmp_path / "mismatch.pt")
    torch.save(saved | {"config": {"seed": 0}}, tmp_path / "partial.pt")
    expected = {"empty": "not loadable", "cut": "not loadable", "mismatch": "do not fit", "partial": "not a valid"}
    for name, message in expected.items():
        argv = [f"policy=checkpoint:{tmp_path / name}.pt", "envs=1", f"hydra.run.dir={tmp_path / 'eval'}"]
        status = run_cli("evaluate", monkeypatch, *argv)
        assert not (tmp_path / "eval").exists() and isinstance(status, str), status
        assert f"{tmp_path / name}.pt" in status and message in status, status
        assert "\n" not in status
