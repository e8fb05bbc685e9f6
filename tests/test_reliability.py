"""No silent wrong results: each numbered case of the reliability issue, as a test.

1. a resume continues under its checkpoint's config and refuses overrides that change numbers;
2. a refused in-place resume leaves the run folder's metadata as it was;
3. ``+key`` overrides of keys the schema lacks fail; 4. NaN and inf config values fail;
5. signals are honoured within one update, a second one exits at once, a sweep stops after one;
6. the NaN guard's ``last_good.pt`` has finite weights; 7. a crafted checkpoint runs no code;
8. reset states are checked, the report survives malformed JSON, orphaned temporaries go, the
   buffer is saved to its filled length, run folders carry the seed and do not collide.
"""

import json
import os
import pickle
import re
import signal
import subprocess
import sys
import time

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import make_env, poison_critic_loss, start_from
from uavvlc.config import ConfigError
from uavvlc.learn.records import checkpoint
from uavvlc.learn.run.guards import NonFiniteWeights, StopSignals
from uavvlc.train import CONF_DIR, train

TINY = [
    "train.total_decisions=320",
    "train.num_envs=4",
    "train.init_random_decisions=80",
    "train.updates_per_decision=0.1",
    "train.batch_size=32",
    "train.buffer_size=1000",
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "train.eval_every_decisions=160",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "train.checkpoint_every_decisions=160",
    "scenario.frames_per_episode=5",
    "progress=false",
]


def compose_run(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="config", overrides=[*TINY, *overrides])


def stopped_run(folder, *overrides):
    """A run stopped after 4 of its 8 frames: its last.pt."""
    train(compose_run(*overrides), folder, stop_after_frames=4, overrides=[*TINY, *overrides])
    return folder / "checkpoints" / "last.pt"


# 1 ------------------------------------------------------------------------------------------
def test_resume_takes_the_checkpoints_config_and_refuses_result_changing_overrides(tmp_path):
    last = stopped_run(tmp_path / "part", "scenario.alpha=0.6", "algo=maddpg")
    # the command line names only the checkpoint (and a display setting): the run is the checkpoint's
    summary = train(compose_run(f"resume={last}"), tmp_path / "resumed", overrides=[f"resume={last}", "progress=false"])
    saved = (tmp_path / "resumed" / "config.yaml").read_text()
    assert "alpha: 0.6" in saved and "name: maddpg" in saved and summary["frames"] == 8
    for changed, key in (("scenario.alpha=0.2", "scenario.alpha"), ("algo=ddpg", "algo.name"), ("seed=5", "seed")):
        with pytest.raises(ConfigError, match=rf"{key}: checkpoint .*, now"):
            train(compose_run(f"resume={last}", changed), tmp_path / "refused", overrides=[f"resume={last}", changed])
    assert not (tmp_path / "refused").exists()  # nothing written before the checkpoint matched
    allowed = [f"resume={last}", "train.threads=1", "logger.project=other"]
    train(compose_run(*allowed), tmp_path / "allowed", overrides=allowed)


# 2 ------------------------------------------------------------------------------------------
def test_refused_in_place_resume_keeps_the_run_folders_metadata(tmp_path):
    folder, hydra_dir = tmp_path / "run", tmp_path / "run" / ".hydra"
    hydra_dir.mkdir(parents=True)
    (hydra_dir / "overrides.yaml").write_text("- algo=maddpg\n")
    train(compose_run("algo=maddpg"), folder, stop_after_frames=4, overrides=["algo=maddpg"], hydra_dir=hydra_dir)
    before = (folder / "config.yaml").read_text()
    last = folder / "checkpoints" / "last.pt"
    (hydra_dir / "overrides.yaml").write_text(f"- resume={last}\n- algo=ddpg\n")  # what Hydra writes on the retry
    with pytest.raises(ConfigError, match="algo.name"):
        train(compose_run(f"resume={last}", "algo=ddpg"), folder, overrides=["algo=ddpg"], hydra_dir=hydra_dir)
    assert (folder / "config.yaml").read_text() == before
    assert (hydra_dir / "overrides.yaml").read_text() == "- algo=maddpg\n"  # restored from the checkpoint


# 3, 4 ---------------------------------------------------------------------------------------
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
        train(compose_run(override), tmp_path / "run")
    assert not (tmp_path / "run").exists()


# 5 ------------------------------------------------------------------------------------------
def test_a_signal_is_honoured_within_one_update(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_signal(self, batch):
        calls["n"] += 1
        if calls["n"] == 3:  # mid-frame: the frame owes more updates than this
            signal.raise_signal(signal.SIGTERM)
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_signal)
    summary = train(compose_run("train.updates_per_decision=1"), tmp_path)  # 40 updates a frame
    assert summary["stopped_by"] == "SIGTERM" and summary["updates"] == 3
    saved = checkpoint.load(tmp_path / "checkpoints" / "last.pt")
    assert saved["progress"]["updates"] == 3 and saved["progress"]["owed_updates"] == 37  # still owed
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_second_signal_exits_at_once():
    # the handler found on entry is put back (the default one, or SIG_IGN in a job started in the
    # background by a shell without job control, as nohup ... & does)
    before = signal.getsignal(signal.SIGINT)
    with StopSignals() as signals:
        signal.raise_signal(signal.SIGINT)
        assert signals.received == "SIGINT"
        with pytest.raises(SystemExit) as exit_status:
            signal.raise_signal(signal.SIGTERM)
    assert exit_status.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGINT) is before


def test_a_sequential_sweep_stops_launching_after_a_signal(tmp_path):
    long_run = [item for item in TINY if not item.startswith("train.total_decisions")] + ["train.total_decisions=40000"]
    command = [sys.executable, "-m", "uavvlc.train", "-m", f"hydra.sweep.dir={tmp_path}", *long_run, "seed=0,1,2"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    metrics = tmp_path / f"0_{'seed=0'}"
    deadline = time.time() + 120
    while time.time() < deadline and not any(tmp_path.glob("0_*/metrics.csv")):
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, output[-2000:]
    jobs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert len(jobs) == 1 and jobs[0].startswith("0_"), jobs  # jobs 1 and 2 never started
    assert (tmp_path / jobs[0] / "checkpoints" / "last.pt").is_file(), metrics


# 6 ------------------------------------------------------------------------------------------
def test_last_good_holds_finite_weights_when_an_update_poisons_them(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_poison(self, batch):
        out = original(self, batch)
        calls["n"] += 1
        if calls["n"] == 20:  # after the first checkpoint (frame 4): an update that breaks the weights
            with torch.no_grad():
                self.stages[0].groups[0]["params"][0].fill_(float("inf"))  # a critic's weight
        return out

    monkeypatch.setattr(Updater, "update", update_then_poison)
    with pytest.raises(NonFiniteWeights, match="last state with finite weights is in"):
        train(compose_run(), tmp_path)
    good = checkpoint.load(tmp_path / "checkpoints" / "last_good.pt")
    assert all(torch.isfinite(v).all() for v in good["loss"].values() if v.is_floating_point())
    assert good["progress"]["frame"] == 4
    last = checkpoint.load(tmp_path / "checkpoints" / "last.pt")  # never overwritten with poisoned weights
    assert all(torch.isfinite(v).all() for v in last["loss"].values() if v.is_floating_point())


# 7 ------------------------------------------------------------------------------------------
class Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_is_refused_without_running_its_code(tmp_path):
    from uavvlc.learn.evaluation.episodes import make_policy

    marker, crafted = tmp_path / "pwned", tmp_path / "crafted.pt"
    torch.save({"config": {}, "loss": Exploit(marker)}, crafted, pickle_protocol=pickle.HIGHEST_PROTOCOL)
    with pytest.raises(checkpoint.CheckpointError, match="weights_only"):
        checkpoint.load(crafted)
    with pytest.raises(checkpoint.CheckpointError):
        make_policy(f"checkpoint:{crafted}", make_env(1))
    with pytest.raises(checkpoint.CheckpointError):
        train(compose_run(f"resume={crafted}"), tmp_path / "run")
    assert not marker.exists()


# 8 ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "entry,value,message",
    [
        ("uav_position", torch.tensor([[[25.0, 25.0, float("nan")]]]), "NaN or infinity"),
        ("uav_position", torch.tensor([[[200.0, 25.0, 50.0]]]), "uav_position.*inside the disk"),
        ("uav_position", torch.tensor([[[25.0, 25.0, 300.0]]]), "uav_position"),
        ("uav_velocity", torch.tensor([[[30.0, 0.0, 0.0]]]), "uav_velocity"),
        ("user_position", torch.tensor([[[25.0, 25.0, 3.0]]]), "user_position.*z = 0"),
    ],
)
def test_reset_rejects_a_state_that_cannot_be(entry, value, message):
    env = make_env(1, num_uavs=1, num_users=1)
    with pytest.raises(ValueError, match=message):
        start_from(env, **{entry: value})


def test_report_reads_a_summary_that_is_not_a_json_object(tmp_path):
    from uavvlc.report.sweep import load_job

    job = tmp_path / "0_seed=0"
    job.mkdir()
    (job / "summary.json").write_text("[1, 2, 3]")
    loaded = load_job(job)
    assert loaded.status == "malformed" and "not an object" in loaded.note


def test_orphaned_temporaries_go_and_the_buffer_is_saved_to_its_filled_length(tmp_path):
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    orphan = folder / ".last.pt.abc123.tmp"
    orphan.write_bytes(b"\0" * 1000)
    stopped_run(tmp_path, "train.buffer_size=50000")
    assert not orphan.exists()
    saved = checkpoint.load(folder / "last.pt")
    assert saved["buffer"]["length"] == 160  # 4 frames of 4 scenarios x 10 decisions, not 50,000 slots
    assert (folder / "last.pt").stat().st_size < 2_000_000


def test_run_folders_carry_the_seed_and_do_not_collide():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        first = compose(config_name="config", overrides=["seed=3"], return_hydra_config=True).hydra.run.dir
        second = compose(config_name="config", overrides=["seed=3"], return_hydra_config=True).hydra.run.dir
    assert first.endswith("_modified_seed3") and first != second


# ---------------------------------------------------------------------------------------------
# round 2 (issue 20): every end leaves a summary or nothing new, every bad input one line
# ---------------------------------------------------------------------------------------------
HYDRA_TEXTS = {"config.yaml": "seed: 0\n", "hydra.yaml": "hydra: {}\n", "overrides.yaml": "- algo=maddpg\n"}


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """One run stopped after 4 of its 8 frames (shared: tests copy what they change)."""
    return stopped_run(tmp_path_factory.mktemp("stopped") / "run")


def run_cli(module, monkeypatch, *argv):
    """``python -m uavvlc.<module> argv`` in this process (Hydra's own main): its exit status or message."""
    import importlib

    monkeypatch.setattr(sys, "argv", [f"uavvlc.{module}", *argv])
    with pytest.raises(SystemExit) as exited:
        importlib.import_module(f"uavvlc.{module}").main()
    return exited.value.code


def hydra_run_folder(folder):
    """A run folder as Hydra starts it: ``.hydra/*.yaml`` (HYDRA_TEXTS) and the job's log."""
    (folder / ".hydra").mkdir(parents=True)
    for name, text in HYDRA_TEXTS.items():
        (folder / ".hydra" / name).write_text(text)
    (folder / "train.log").write_text("")
    return folder / ".hydra"


def hydra_files(hydra_dir):
    return {name: (hydra_dir / name).read_text() for name in HYDRA_TEXTS}


def test_a_failed_resume_in_place_puts_the_runs_hydra_metadata_back(tmp_path, monkeypatch, stopped):
    folder = tmp_path / "run"
    hydra_dir = hydra_run_folder(folder)
    train(compose_run("algo=maddpg"), folder, stop_after_frames=4, overrides=["algo=maddpg"], hydra_dir=hydra_dir)
    assert hydra_files(hydra_dir / "original") == HYDRA_TEXTS  # the run's own copy, kept when it started
    cut = folder / "checkpoints" / "cut.pt"
    cut.write_bytes((folder / "checkpoints" / "last.pt").read_bytes()[:5000])
    before = {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()}
    for bad in (folder / "checkpoints" / "nope.pt", cut):
        # the real Hydra rewrites .hydra/*.yaml for this attempt before uavvlc runs; then it is refused
        message = run_cli("train", monkeypatch, f"resume={bad}", f"hydra.run.dir={folder}", "progress=false")
        assert isinstance(message, str) and f"resume: {bad}" in message and "\n" not in message
        assert hydra_files(hydra_dir) == HYDRA_TEXTS, bad
        assert {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()} == before


def test_a_failed_start_in_a_fresh_folder_leaves_nothing(tmp_path, monkeypatch):
    folder = tmp_path / "fresh"
    message = run_cli("train", monkeypatch, "train.lr_actor=-1", f"hydra.run.dir={folder}")
    assert "train.lr_actor=-1.0: allowed a number > 0" in message
    assert not folder.exists()  # Hydra's .hydra/ and train.log of the attempt removed with it
    assert tmp_path.exists()


def test_only_a_folder_of_hydras_files_is_removed(tmp_path):
    from uavvlc.learn.records.run_folder import discard_failed_start

    for extra in ("notes.txt", ".hydra/original/config.yaml", "checkpoints/last.pt"):
        folder = tmp_path / extra.replace("/", "_")
        hydra_dir = hydra_run_folder(folder)
        (folder / extra).parent.mkdir(parents=True, exist_ok=True)
        (folder / extra).write_text("kept")
        assert not discard_failed_start(folder, hydra_dir, "train.log")
        assert (folder / extra).read_text() == "kept" and hydra_files(hydra_dir) == HYDRA_TEXTS
    folder = tmp_path / "only_hydra"
    assert discard_failed_start(folder, hydra_run_folder(folder), "train.log") and not folder.exists()


def test_a_checkpoint_cannot_choose_where_its_run_files_go(tmp_path):
    from uavvlc.learn.records.run_folder import restore_run_files

    hydra_dir = tmp_path / "run" / ".hydra"
    restore_run_files(hydra_dir, {"../../escaped.yaml": "x", "config.yaml": "seed: 1\n", "run.sh": "x"})
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["config.yaml"]


def test_a_second_run_in_a_folder_that_holds_one_is_refused(tmp_path, stopped):
    folder = tmp_path / "run"
    hydra_dir = hydra_run_folder(folder)
    train(compose_run(), folder, stop_after_frames=4, hydra_dir=hydra_dir)
    before = {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()}
    (hydra_dir / "overrides.yaml").write_text("- seed=1\n")  # what Hydra writes for the second start
    with pytest.raises(ConfigError, match="already holds a run .*metrics.csv.*resume="):
        train(compose_run("seed=1"), folder, overrides=["seed=1"], hydra_dir=hydra_dir)
    with pytest.raises(ConfigError, match="is not one of its checkpoints"):  # another run's checkpoint
        train(compose_run(f"resume={stopped}"), folder, overrides=[f"resume={stopped}"], hydra_dir=hydra_dir)
    assert {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()} == before


def test_a_signal_in_the_final_evaluation_leaves_a_summary_and_its_exit_status(tmp_path, monkeypatch, capsys):
    import uavvlc.learn.run.experiment as trainer

    original = trainer.evaluate_seeds

    def signal_midway(policy, env, seed, seeds, should_stop=None):
        calls = {"n": 0}

        def policy_then_signal(td):
            calls["n"] += 1
            if should_stop is not None and calls["n"] == 3:  # the final evaluation, at its third step
                signal.raise_signal(signal.SIGTERM)
            return policy(td)

        return original(policy_then_signal, env, seed, seeds, should_stop)

    monkeypatch.setattr(trainer, "evaluate_seeds", signal_midway)
    seen = []
    # outside the trainer, this test's own handler: a SIGTERM that got past the trainer lands here
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        status = run_cli("train", monkeypatch, *TINY, f"hydra.run.dir={tmp_path}")
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert status == 128 + signal.SIGTERM and not seen
    assert summary["stopped_by"] == "SIGTERM" and summary["final_eval"] is None and summary["frames"] == 8
    assert summary["checkpoint"].endswith("final.pt")
    assert checkpoint.load(tmp_path / "checkpoints" / "final.pt")["progress"]["frame"] == 8  # whole
    assert "SIGTERM received during the final evaluation" in capsys.readouterr().out
    monkeypatch.setattr(trainer, "evaluate_seeds", original)  # resumed in place, final.pt redoes the evaluation
    final = tmp_path / "checkpoints" / "final.pt"
    redone = train(compose_run(f"resume={final}"), tmp_path, overrides=[f"resume={final}"])
    assert redone["stopped_by"] is None and redone["final_eval"] is not None and redone["frames"] == 8


def test_a_second_signal_exits_at_once_with_a_summary(tmp_path, monkeypatch):
    from uavvlc.learn.run.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_signals(self, batch):
        calls["n"] += 1
        if calls["n"] == 3:
            signal.raise_signal(signal.SIGTERM)
            signal.raise_signal(signal.SIGINT)  # before the first is honoured
        return original(self, batch)

    monkeypatch.setattr(Updater, "update", update_then_signals)
    before = signal.getsignal(signal.SIGINT)  # the handler found on entry is put back
    with pytest.raises(SystemExit) as exit_status:
        train(compose_run("train.updates_per_decision=1", "train.checkpoint_every_decisions=40"), tmp_path)
    assert exit_status.value.code == 128 + signal.SIGINT
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == "SIGTERM, then SIGINT" and summary["final_eval"] is None
    assert summary["checkpoint"].endswith("last.pt") and summary["frames"] == 1  # the last one written
    assert checkpoint.load(summary["checkpoint"])["progress"]["frame"] == 1
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("rate", [2e9, 1e12, 1e300])
def test_the_heuristic_meets_any_minimum_rate_the_config_accepts(rate):
    from uavvlc.config import ScenarioConfig
    from uavvlc.learn.evaluation.episodes import evaluate
    from uavvlc.policies import CeilingPolicy, HeuristicPolicy

    ScenarioConfig(min_user_rate=rate).validate()  # accepted
    env = make_env(2, min_user_rate=rate, frames_per_episode=2, decisions_per_frame=5)
    assert torch.isfinite(HeuristicPolicy(env).action(env.reset())).all()
    for policy in (HeuristicPolicy(env), CeilingPolicy(env)):
        metrics = evaluate(policy, env, 0)
        assert metrics["outage"] == 1.0  # nobody can get such a rate: everyone in outage, no NaN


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
        ("mismatch", saved | {"config": _wider(saved["config"])}, "does not fit this run's networks"),
    ):
        torch.save(payload, tmp_path / f"{name}.pt")
        cases[name] = (tmp_path / f"{name}.pt", message)
    for name, (path, message) in cases.items():
        with pytest.raises(checkpoint.CheckpointError, match=f"resume: {re.escape(str(path))}.*{message}"):
            train(compose_run(f"resume={path}"), tmp_path / name, overrides=[f"resume={path}"])
        assert not (tmp_path / name).exists(), name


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
        train(compose_run("train.device=cuda"), tmp_path / "run")
    status = run_cli("evaluate", monkeypatch, "device=cuda", f"hydra.run.dir={tmp_path / 'eval'}")
    assert "device='cuda': allowed cpu" in status and not (tmp_path / "eval").exists()
    for seed in (-1, 2**63):
        argv = [f"seed={seed}", f"hydra.run.dir={tmp_path / 'eval'}"]
        assert f"seed={seed}: allowed an integer in [0, 2**63)" in run_cli("evaluate", monkeypatch, *argv)


def _wider(config: dict) -> dict:
    """A checkpoint's config whose actor is wider than its weights."""
    return config | {"train": config["train"] | {"actor_hidden": [32]}}


def test_evaluate_names_a_checkpoint_it_cannot_use(tmp_path, monkeypatch, stopped):
    saved = checkpoint.load(stopped)
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "cut.pt").write_bytes(stopped.read_bytes()[:5000])
    torch.save(saved | {"config": _wider(saved["config"])}, tmp_path / "mismatch.pt")
    torch.save(saved | {"config": {"seed": 0}}, tmp_path / "partial.pt")
    expected = {"empty": "not loadable", "cut": "not loadable", "mismatch": "do not fit", "partial": "not a valid"}
    for name, message in expected.items():
        argv = [f"policy=checkpoint:{tmp_path / name}.pt", "envs=1", f"hydra.run.dir={tmp_path / 'eval'}"]
        status = run_cli("evaluate", monkeypatch, *argv)
        assert not (tmp_path / "eval").exists() and isinstance(status, str), status
        assert f"{tmp_path / name}.pt" in status and message in status, status
        assert "\n" not in status


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_checkpoints_and_summaries_respect_the_umask(tmp_path, umask):
    from uavvlc.learn.records.run_folder import write_text_atomic

    previous = os.umask(umask)
    try:
        checkpoint.save_atomic({"x": torch.zeros(1)}, tmp_path / "a.pt")
        write_text_atomic(tmp_path / "summary.json", "{}")
    finally:
        os.umask(previous)
    for name in ("a.pt", "summary.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~umask, name


def test_a_nan_ends_the_run_with_a_summary_naming_it(tmp_path, monkeypatch):
    from uavvlc.report.sweep import load_job

    poison_critic_loss(monkeypatch)
    message = run_cli("train", monkeypatch, *TINY, f"hydra.run.dir={tmp_path}")  # one line, exit status 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == message and "loss_local_critic is nan" in message and "\n" not in message
    assert summary["stopped_by"] is None and summary["checkpoint"].endswith("last_good.pt")
    job = load_job(tmp_path)
    assert job.status == "failed" and "loss_local_critic is nan" in job.note


def test_the_steady_state_is_the_last_tenth_of_an_episodes_frames():
    from uavvlc.learn.evaluation.episodes import summarize_episodes

    # 20 frames of 2 decisions, 3 scenarios: the steady state is frames 19 and 20 (steps 36 to 39)
    frames, per_frame, scenarios = 20, 2, 3
    step = torch.arange(frames * per_frame, dtype=torch.float64)
    values = step.unsqueeze(1) + torch.tensor([0.0, 10.0, 20.0], dtype=torch.float64)  # [steps, B]
    out = summarize_episodes({"reward": values}, per_frame, frames)
    assert out["steady_reward"] == pytest.approx(37.5 + 10.0)  # mean of steps 36..39, over the scenarios
    assert out["steady_reward_sd"] == pytest.approx(10.0)
    assert out["reward"] == pytest.approx(19.5 + 10.0) and out["scenarios"] == scenarios
