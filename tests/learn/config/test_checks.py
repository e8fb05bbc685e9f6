"""The checks of a run config before any work starts (``uavvlc/learn/config/checks.py``): one
ConfigError names every bad key and its allowed values, and nothing is written: bad values, keys
the schema lacks, NaN and inf, seeds out of range, unknown devices and one this machine lacks,
the partial-control split, and the designs' settings (jump-start, residual, RLPD, ``train.seeds``)."""

import pytest
import torch

from runs import DEMOS, compose_run, compose_run_16, run_cli
from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.learn.config import ControlConfig, control_split
from uavvlc.train import train


@pytest.mark.parametrize(
    "override,key",
    [
        ("train.lr_actor=-0.001", "train.lr_actor"),
        ("train.lr_critic=0", "train.lr_critic"),
        ("train.batch_size=2000", "train.batch_size"),
        ("algo.name=ppo", "algo.name"),
        ("scenario.alpha=3", "scenario.alpha"),
    ],
)
def test_bad_values_fail_before_any_work(tmp_path, override, key):
    with pytest.raises(ConfigError, match=rf"{key}=.*allowed"):
        train(compose_run(override), tmp_path / "run")
    assert not (tmp_path / "run").exists()  # nothing half-written


@pytest.mark.parametrize(
    "override,key",
    [
        ("+scenario.num_usrs=15", "scenario.num_usrs"),
        ("+train.lr_actr=0.1", "train.lr_actr"),
        ("scenario.max_uav_power=inf", "scenario.max_uav_power"),
        ("scenario.area_center_x=nan", "scenario.area_center_x"),
        ("scenario.channel.bandwidth=inf", "scenario.channel.bandwidth"),
        ("scenario.altitude_max=inf", "scenario.altitude_max"),
        ("train.lr_critic=inf", "train.lr_critic"),
        ("train.updates_per_decision=inf", "train.updates_per_decision"),
        ("train.updates_per_decision=1000", "train.updates_per_decision"),
    ],
)
def test_unknown_keys_and_non_finite_values_fail_before_any_work(tmp_path, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        train(compose_run_16(override), tmp_path / "run")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "override,message",
    [
        ("seed=-1", "seed=-1: allowed an integer in [0, 2**63)"),
        ("train.eval_seed=-5", "train.eval_seed=-5: allowed an integer in [0, 2**63)"),
        ("seed=9223372036854775808", "seed=9223372036854775808: allowed an integer in [0, 2**63)"),
        ("train.device=gpu", "train.device='gpu': allowed cpu, cuda or cuda:N"),
    ],
)
def test_negative_seeds_and_unknown_devices_are_refused_by_key(tmp_path, monkeypatch, override, message):
    status = run_cli("train", monkeypatch, override, f"hydra.run.dir={tmp_path / 'run'}")
    assert message in status and not (tmp_path / "run").exists()


def test_a_device_this_machine_lacks_is_refused_by_key(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # as on a machine without CUDA
    with pytest.raises(ConfigError, match=r"train.device='cuda': allowed cpu: torch.cuda.is_available\(\) is False"):
        train(compose_run_16("train.device=cuda"), tmp_path / "run")
    status = run_cli("evaluate", monkeypatch, "device=cuda", f"hydra.run.dir={tmp_path / 'eval'}")
    assert "device='cuda': allowed cpu" in status and not (tmp_path / "eval").exists()
    for seed in (-1, 2**63):
        argv = [f"seed={seed}", f"hydra.run.dir={tmp_path / 'eval'}"]
        assert f"seed={seed}: allowed an integer in [0, 2**63)" in run_cli("evaluate", monkeypatch, *argv)


def test_control_config_is_checked_with_the_keys_named():
    scenario = ScenarioConfig()
    assert control_split(ControlConfig(), scenario).full
    with pytest.raises(ConfigError, match="control.motion='flying'"):
        control_split(ControlConfig(motion="flying"), scenario)
    with pytest.raises(ConfigError, match="must choose a part"):
        control_split(ControlConfig(motion="heuristic", allocation="heuristic"), scenario)


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["design.jump_start=true", "design.residual=heuristic"], "design.jump_start"),
        (["design.jump_start=true", "algo=ippo", "algo.rollout_frames=2"], "design.jump_start"),
        (["design.jump_start_stages=0"], "design.jump_start_stages"),
    ],
)
def test_bad_jump_start_settings_are_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["design.residual=ceiling", "design.residual_motion=target"], "design.residual_motion"),
        (
            ["design.residual=heuristic", "design.residual_motion=target", "control.motion=heuristic"],
            "design.residual_motion",
        ),
        (["design.residual=heuristic", "design.residual_motion=waypoint"], "design.residual_motion"),
        (["design.residual=heuristic", "design.waypoint=users"], "design.residual"),
        (["design.residual=ceiling", "design.residual_base_margin=5"], "design.residual_base_margin"),
        (["design.residual=base"], "design.residual"),
        (["design.residual=heuristic", "design.residual_scale=0"], "design.residual_scale"),
        (["algo=mappo", "design.critic_burn_in=10", "algo.rollout_frames=2"], "design.critic_burn_in"),
    ],
)
def test_bad_residual_settings_are_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["design.symmetric_sampling=true"], "design.symmetric_sampling"),
        (["design.symmetric_sampling=true", *DEMOS, "train.batch_size=31"], "design.symmetric_sampling"),
        (["design.bc_alpha=2.5", *DEMOS], "design.bc_alpha"),
        (["design.bc_alpha=0", *DEMOS, "design.bc_weight=1.0"], "design.bc_alpha"),
        (["algo=mappo", "design.critic_layer_norm=true", "design.symmetric_sampling=true", *DEMOS], "design."),
    ],
)
def test_rlpd_settings_out_of_range_are_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}.*=.*allowed"):
        train(compose_run(*overrides), tmp_path)


@pytest.mark.parametrize(
    "overrides, allowed",
    [
        (["train.seeds=0"], "an integer >= 1"),
        (["train.seeds=2", "resume=x.pt"], "1 with resume="),
    ],
)
def test_bad_seeds_fail_at_start_naming_the_key(tmp_path, overrides, allowed):
    with pytest.raises(ConfigError, match=rf"train\.seeds=.*{allowed}"):
        train(compose_run(*overrides), tmp_path)
    assert not any(tmp_path.iterdir())
