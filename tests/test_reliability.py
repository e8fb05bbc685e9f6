"""No silent wrong results: each numbered case of the reliability issue, as a test.

1. a resume continues under its checkpoint's config and refuses overrides that change numbers;
2. a refused in-place resume leaves the run folder's metadata as it was;
3. ``+key`` overrides of keys the schema lacks fail; 4. NaN and inf config values fail;
5. signals are honoured within one update, a second one exits at once, a sweep stops after one;
6. the NaN guard's ``last_good.pt`` has finite weights; 7. a crafted checkpoint runs no code;
8. reset states are checked, the report survives malformed JSON, orphaned temporaries go, the
   buffer is saved to its filled length, run folders carry the seed and do not collide.
"""

import os
import pickle
import signal
import subprocess
import sys
import time

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import make_env, start_from
from uavvlc.config import ConfigError
from uavvlc.learn import checkpoint
from uavvlc.learn.guards import NonFiniteWeights, StopSignals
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
    "train.eval_every_frames=4",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "train.checkpoint_every_frames=4",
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
    from uavvlc.learn.update import Updater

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
    with StopSignals() as signals:
        signal.raise_signal(signal.SIGINT)
        assert signals.received == "SIGINT"
        with pytest.raises(SystemExit) as exit_status:
            signal.raise_signal(signal.SIGTERM)
    assert exit_status.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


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
    from uavvlc.learn.update import Updater

    original, calls = Updater.update, {"n": 0}

    def update_then_poison(self, batch):
        out = original(self, batch)
        calls["n"] += 1
        if calls["n"] == 20:  # after the first checkpoint (frame 4): an update that breaks the weights
            with torch.no_grad():
                next(iter(self.loss.critic_parameters())).fill_(float("inf"))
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
    from uavvlc.learn.evaluation import make_policy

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
    assert loaded.status == "failed" and "not an object" in loaded.note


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
