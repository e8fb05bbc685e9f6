"""The trainer end to end: every algorithm and system baseline, determinism, resume, config errors."""

import json

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException

from helpers import poison_critic_loss
from uavvlc.config import ConfigError
from uavvlc.learn.records import checkpoint
from uavvlc.train import CONF_DIR, train

# a few hundred decisions: 4 scenarios x 10 decisions per frame x 8 frames
TINY = [
    "train.total_decisions=320",
    "train.num_envs=4",
    "train.init_random_decisions=80",
    "train.updates_per_decision=0.1",
    "train.batch_size=32",
    "train.buffer_size=1000",
    "train.actor_hidden=[32]",
    "train.local_critic_hidden=[32]",
    "train.global_critic_hidden=[32]",
    "train.eval_every_decisions=160",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "train.checkpoint_every_decisions=160",
    "scenario.frames_per_episode=5",
    "progress=false",
]
TIMING = ("decisions_per_s", "updates_per_s")


def compose_run(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="config", overrides=[*TINY, *overrides])


def rows(folder):
    lines = (folder / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in TIMING]
    return [[line.split(",")[i] for i in keep] for line in lines[1:]]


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


def test_resume_from_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="resume: .*nope.pt: no such checkpoint file"):
        train(compose_run(f"resume={tmp_path / 'nope.pt'}"), tmp_path)


def test_unknown_algo_fails_at_composition():
    with pytest.raises(ConfigCompositionException, match="algo"):
        compose_run("algo=ppo")


def test_misspelt_key_fails_at_composition():
    with pytest.raises(ConfigCompositionException, match="lr_actr"):
        compose_run("train.lr_actr=0.1")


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


def test_wandb_logger_works_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_SILENT", "true")
    train(compose_run("logger=wandb", "train.total_decisions=80", "train.init_random_decisions=40"), tmp_path)
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and any(runs[0].glob("*.wandb"))


def test_paper_preset_composes_to_spec_8():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=["train=paper"])
    assert cfg.train.total_decisions == 50_000 and cfg.train.updates_per_decision == 1.0
    assert list(cfg.train.actor_hidden) == [1024, 512] and list(cfg.train.local_critic_hidden) == [512, 256]
    assert list(cfg.train.global_critic_hidden) == [1024, 512, 256]
    assert (cfg.train.lr_critic, cfg.train.lr_actor, cfg.train.gamma, cfg.train.tau) == (1e-3, 1e-4, 0.99, 0.0005)
    assert (cfg.train.batch_size, cfg.train.buffer_size) == (64, 50_000)
    assert (cfg.scenario.decisions_per_frame, cfg.scenario.frames_per_episode) == (100, 500)


def test_nan_loss_stops_naming_it_with_last_good_checkpoint(tmp_path, monkeypatch):
    poison_critic_loss(monkeypatch)
    with pytest.raises(RuntimeError, match="loss_local_critic is nan"):
        train(compose_run(), tmp_path)
    saved = checkpoint.load(tmp_path / "checkpoints" / "last_good.pt")
    assert saved["progress"]["updates"] == 5
    assert all(torch.isfinite(v).all() for v in saved["loss"].values() if v.is_floating_point())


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


def test_episode_means_and_resolved_config_in_run_folder(tmp_path):
    train(compose_run(), tmp_path)  # 5-frame episodes, 8 frames: one episode row
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    values = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    episode_rows = [v for v in values if v["episode/reward"]]
    assert [v["frame"] for v in episode_rows] == ["5"]
    expected = sum(float(v["train/reward"]) for v in values[:5]) / 5
    assert float(episode_rows[0]["episode/reward"]) == pytest.approx(expected)
    from omegaconf import OmegaConf

    saved = OmegaConf.load(tmp_path / "config.yaml")
    assert saved.algo.name == "modified" and saved.train.total_decisions == 320


def test_e7_rollout_puts_the_heuristic_on_the_learned_policys_scenario(tmp_path):
    from uavvlc.report.figures import figure_trajectories, rollout_trajectories

    train(compose_run("algo=modified"), tmp_path)
    traj = rollout_trajectories(tmp_path / "checkpoints" / "final.pt", frames=2)
    steps = 2 * 10  # frames x K
    assert traj["uav"].shape == traj["heuristic_uav"].shape == (steps + 1, 3, 3)
    # the same scenario: same start, and the users (whom no policy moves) walk the same tracks
    assert (traj["uav"][0] == traj["heuristic_uav"][0]).all()
    assert (traj["user"] == traj["heuristic_user"]).all()
    assert not (traj["uav"][1:] == traj["heuristic_uav"][1:]).all()  # but two different policies fly
    paths = figure_trajectories(traj, tmp_path, "e7", "title")
    assert {p.suffix for p in paths} == {".png", ".pdf"} and all(p.stat().st_size > 1000 for p in paths)
