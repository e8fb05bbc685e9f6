"""``python -m uavvlc.train`` (``uavvlc/train.py``) and the configs it composes (``conf/``): the paper's
preset, run folders that carry the seed and do not collide, the paper's experiments as Hydra
sweeps (each composes into its intended jobs; the joblib launcher runs them, a failing job does
not stop the others); a ``resume=`` it cannot use (a missing path, a folder, a cut or hand-made
checkpoint) is named in one line with nothing written; an unexpected failure leaves its
traceback in ``error.txt`` and a summary."""

import itertools
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser

from runs import QUICK, compose_run, compose_run_16, run_cli, wider
from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.records import checkpoint
from uavvlc.train import train

register_configs()  # the structured configs the conf/ files name (as the entry points do)


def test_paper_preset_composes_to_spec_8():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=["train=paper"])
    assert cfg.train.total_decisions == 50_000 and cfg.train.updates_per_decision == 1.0
    assert list(cfg.train.actor_hidden) == [1024, 512] and list(cfg.train.local_critic_hidden) == [512, 256]
    assert list(cfg.train.global_critic_hidden) == [1024, 512, 256]
    assert (cfg.train.lr_critic, cfg.train.lr_actor, cfg.train.gamma, cfg.train.tau) == (1e-3, 1e-4, 0.99, 0.0005)
    assert (cfg.train.batch_size, cfg.train.buffer_size) == (64, 50_000)
    assert (cfg.scenario.decisions_per_frame, cfg.scenario.frames_per_episode) == (100, 500)


def test_run_folders_carry_the_seed_and_do_not_collide():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        first = compose(config_name="config", overrides=["seed=3"], return_hydra_config=True).hydra.run.dir
        second = compose(config_name="config", overrides=["seed=3"], return_hydra_config=True).hydra.run.dir
    assert first.endswith("_modified_seed3") and first != second


def jobs_of(experiment, *overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(
            config_name="config", overrides=[f"+experiment={experiment}", *overrides], return_hydra_config=True
        )
    params = [f"{key}={value}" for key, value in cfg.hydra.sweeper.params.items()]
    # the basic sweeper's jobs: sweeper.params, then the command line (which wins for a key), and
    # the cartesian product of every key's values
    swept = {}
    for override in OverridesParser.create().parse_overrides([*params, *overrides]):
        if override.is_sweep_override():
            swept[override.get_key_element()] = list(override.sweep_string_iterator())
        else:
            swept[override.get_key_element()] = [override.get_value_element_as_str()]
    keys, values = list(swept), list(swept.values())
    return cfg, [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]


def seeds_of(cfg, jobs):
    """The seeds every job trains: no seed is swept, each job trains seed .. seed + train.seeds - 1."""
    assert not any("seed" in job for job in jobs)
    return list(range(cfg.seed, cfg.seed + cfg.train.seeds))


@pytest.mark.parametrize("budget,seeds", [("quick", 3), ("paper", 5)])
def test_alpha_sweep(budget, seeds):
    cfg, jobs = jobs_of("alpha_sweep", f"budget={budget}")
    assert len(jobs) == 6  # one job per variant, training all its seeds (train.seeds)
    assert sorted({float(j["scenario.alpha"]) for j in jobs}) == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert seeds_of(cfg, jobs) == list(range(seeds))
    assert cfg.experiment == "alpha_sweep"
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    if budget == "paper":  # SPEC 8: the paper's sizes and budget
        assert cfg.train.total_decisions == 50_000 and list(cfg.train.actor_hidden) == [1024, 512]
        assert cfg.scenario.decisions_per_frame == 100
    else:
        assert cfg.train.total_decisions == 8000 and cfg.train.threads == 1


def test_min_rate_sweep_is_log_spaced_past_where_it_binds():
    cfg, jobs = jobs_of("min_rate_sweep")
    rates = sorted({float(j["scenario.min_user_rate"]) for j in jobs})
    assert rates[0] == 100.0 and rates[-1] >= 1e7  # from the default 0.1 kb/s to past a link's rate
    ratios = {round(b / a, 6) for a, b in zip(rates, rates[1:], strict=False)}
    assert ratios == {10.0}
    assert len(jobs) == len(rates) and seeds_of(cfg, jobs) == [0, 1, 2]


def test_algorithms():
    cfg, jobs = jobs_of("algorithms")
    # SPEC 10's E3: the four algorithms, `modified` with both global rewards [D12]; the SAC and PPO
    # families; the analytic-gradient learner through the differentiable env (SPEC 8c)
    paper = ["ddpg", "dec_maddpg", "maddpg", "modified", "modified_team"]
    assert sorted({j["algo"] for j in jobs}) == sorted([*paper, "masac", "isac", "mappo", "ippo", "shac"])
    assert len(jobs) == 10 and seeds_of(cfg, jobs) == [0, 1, 2]


def test_comp_at_five_uavs_fifteen_users():
    cfg, jobs = jobs_of("comp")
    assert (cfg.scenario.num_uavs, cfg.scenario.num_users) == (5, 15)
    assert sorted({j["scenario.comp"] for j in jobs}) == ["False", "True"]
    assert len(jobs) == 2


def test_grid():
    _, jobs = jobs_of("grid")
    combos = {(j["scenario.num_uavs"], j["scenario.num_users"], j["scenario.alpha"], j["scenario.comp"]) for j in jobs}
    assert len(combos) == 2 * 2 * 2 * 2 and len(jobs) == 16


def test_motion_at_alpha_08():
    cfg, jobs = jobs_of("motion")
    assert cfg.scenario.alpha == 0.8
    motions = ["constant_acceleration", "constant_velocity", "constant_velocity_bounded"]
    assert sorted({j["scenario.motion"] for j in jobs}) == motions


@pytest.mark.parametrize(
    "experiment,seeds",
    [("algorithms", 5), ("comp", 5), ("motion", 5), ("alpha_sweep", 3), ("min_rate_sweep", 3), ("grid", 3)],
)
def test_standard_budget(experiment, seeds):
    # issue 11: train=standard; 5 seeds for E3, E4, E6, 3 for the many-variant E1, E2, E5
    cfg, jobs = jobs_of(experiment, "budget=standard")
    assert seeds_of(cfg, jobs) == list(range(seeds))
    assert cfg.train.total_decisions == 120_000 and cfg.train.threads == 1 and cfg.progress is False


def test_sweep_part_by_command_line():
    # a sweep split into parts: a swept key fixed on the command line runs only that part
    _, jobs = jobs_of("grid", "budget=standard", "scenario.num_uavs=3")
    assert {j["scenario.num_uavs"] for j in jobs} == {"3"} and len(jobs) == 8
    assert {j["budget"] for j in jobs} == {"standard"}


def test_resume_from_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="resume: .*nope.pt: no such checkpoint file"):
        train(compose_run(f"resume={tmp_path / 'nope.pt'}"), tmp_path)


def test_bad_resume_paths_and_hand_made_checkpoints_are_named(tmp_path, stopped):
    saved = checkpoint.load(stopped)
    cases = {"missing": (tmp_path / "nope.pt", "no such checkpoint file"), "folder": (tmp_path, "a folder")}
    cases["empty"] = (tmp_path / "empty.pt", "not loadable")
    (tmp_path / "empty.pt").write_bytes(b"")
    for name, payload, message in (
        ("no_config", {k: v for k, v in saved.items() if k != "config"}, "no run config"),
        ("partial_config", saved | {"config": {"seed": 0}}, "its config is not a valid run config"),
        ("no_buffer", {k: v for k, v in saved.items() if k != "buffer"}, "it has no buffer"),
        ("bad_progress", saved | {"progress": {"frames": 4}}, "does not fit"),
        ("mismatch", saved | {"config": wider(saved["config"])}, "does not fit this run's networks"),
    ):
        torch.save(payload, tmp_path / f"{name}.pt")
        cases[name] = (tmp_path / f"{name}.pt", message)
    for name, (path, message) in cases.items():
        with pytest.raises(checkpoint.CheckpointError, match=f"resume: {re.escape(str(path))}.*{message}"):
            train(compose_run_16(f"resume={path}"), tmp_path / name, overrides=[f"resume={path}"])
        assert not (tmp_path / name).exists(), name


def test_an_unexpected_failure_leaves_error_txt_and_a_summary(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater
    from uavvlc.report.sweep import load_job

    original, calls = Updater.update, {"n": 0}

    def update_then_fail(self, batch):
        calls["n"] += 1
        if calls["n"] == 15:  # after the first checkpoint (frame 4: 12 updates): a bug, not bad input
            raise RuntimeError("Input dtypes must be the same")
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_fail)
    message = run_cli("train", monkeypatch, *QUICK, f"hydra.run.dir={tmp_path}")
    assert message == f"RuntimeError: Input dtypes must be the same (the traceback: {tmp_path / 'error.txt'})"
    assert "Traceback" in (tmp_path / "error.txt").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == "RuntimeError: Input dtypes must be the same"
    assert summary["checkpoint"].endswith("last.pt") and summary["final_eval"] is None
    assert load_job(tmp_path).status == "failed"


SWEEP_TINY = [
    "train.total_decisions=160",
    "train.num_envs=2",
    "train.init_random_decisions=40",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "scenario.frames_per_episode=5",
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "progress=false",
]


def multirun(tmp_path, launcher, sweep, status=0):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "uavvlc.train", "-m", f"hydra/launcher={launcher}", f"hydra.sweep.dir={tmp_path}"]
    if launcher == "submitit_local":
        command.append("hydra.launcher.timeout_min=5")
    done = subprocess.run([*command, *SWEEP_TINY, *sweep], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == status, done.stderr[-3000:]
    return sorted(p for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith(".")), done


# submitit_local is slow (a job per process, polled): `pytest -m slow` runs it; joblib is the default's
@pytest.mark.parametrize("launcher", ["joblib", pytest.param("submitit_local", marks=pytest.mark.slow)])
def test_tiny_multirun_produces_two_run_folders(tmp_path, launcher):
    folders, _ = multirun(tmp_path, launcher, ["seed=0,1"])
    assert len(folders) == 2
    for folder in folders:
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["decisions"] == 160
        assert (folder / ".hydra" / "overrides.yaml").is_file()
    from uavvlc.report import main as report

    report([str(tmp_path), "--no-trajectory"])
    text = (tmp_path / "report.md").read_text()
    assert "2 ok" in text and "seed" in text


@pytest.mark.slow
def test_a_multirun_of_batched_seeds_reads_as_a_seed_sweep(tmp_path):
    """One job per variant, each training two seeds in one process: the report reads four runs."""
    folders, _ = multirun(tmp_path, "joblib", ["scenario.alpha=0.2,0.8", "train.seeds=2"])
    assert len(folders) == 2
    for folder in folders:
        assert sorted(p.name for p in folder.iterdir() if p.name.startswith("seed")) == ["seed0", "seed1"]
    from uavvlc.report import main as report

    report([str(tmp_path), "--no-trajectory"])
    text = (tmp_path / "report.md").read_text()
    assert "4 ok" in text, text[:2000]


def test_a_failing_job_does_not_stop_the_others(tmp_path):
    # the others go on, and the sweep's exit status says a job failed (a failure only its start can
    # find: a config a job would refuse stops the sweep before any starts, tests/learn/run/test_sweep_check.py)
    missing = "no_such_checkpoint.pt"  # no folder in it: the job's folder name holds the override
    folders, done = multirun(tmp_path / "sweep", "joblib", [f"resume=null,{missing}"], status=1)
    assert "1 job(s) of the sweep failed" in done.stdout
    assert len(folders) == 2
    ok = [f for f in folders if (f / "summary.json").exists()]
    failed = [f for f in folders if (f / "error.txt").exists()]
    assert len(ok) == 1 and len(failed) == 1
    assert missing in (failed[0] / "error.txt").read_text()


FAST_SMOKE = ("mappo", "apg")  # of the families whose schedules once refused a tiny budget (ippo: slow)


@pytest.mark.parametrize(
    "algo",
    [
        name if name in FAST_SMOKE else pytest.param(name, marks=pytest.mark.slow)
        for name in sorted(path.stem for path in (CONF_DIR / "algo").glob("*.yaml"))
    ],
)
def test_train_smoke_is_a_whole_run_of_every_family_in_seconds(tmp_path, algo):
    """``train=smoke`` (conf/train/smoke.yaml): 10 frames of 4 scenarios, trained and evaluated."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=["train=smoke", f"algo={algo}", "progress=false"])
    summary = train(cfg, tmp_path)
    assert (summary["frames"], summary["decisions"], summary["trained"]) == (10, 400, True)
    assert summary["final_eval"] is not None and summary["heuristic_policy_eval"] is not None


def test_the_end_of_a_run_names_its_folder_its_job_and_what_its_policies_are(capsys):
    """A sweep's job says which it is on each line; a single run also says what the four policies are."""
    from uavvlc.learn.records.summary import POLICIES_LEGEND
    from uavvlc.train import job_done

    evaluation = {"steady_reward": 0.5, "reward": 0.25, "scenarios": 2}
    summary = {
        "first_frames_reward": -1.0,
        "last_frames_reward": -0.5,
        "final_eval": evaluation,
        "heuristic_policy_eval": evaluation,
        "ceiling_policy_eval": evaluation,
        "random_policy_eval": evaluation,
        "stopped_by": None,
        "trained": True,
    }
    assert job_done(summary, Path("outputs/run"), "job 3 (algo=masac,seed=1)") == 0.5
    first, folder = capsys.readouterr().out.splitlines()
    assert first.startswith("job 3 (algo=masac,seed=1): reward: training first frames -1.0000")
    assert folder == "job 3 (algo=masac,seed=1): run folder: outputs/run"
    job_done(summary, Path("outputs/run"))
    assert capsys.readouterr().out.splitlines()[1:] == [POLICIES_LEGEND, "run folder: outputs/run"]
