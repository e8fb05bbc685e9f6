"""Checkpoints (``uavvlc/learn/records/checkpoint.py``): written atomically, loaded without running
any code, and small. A crafted checkpoint is refused without running its code; orphaned
temporaries go and the buffer is saved to its filled length; files respect the umask; a write the
disk refuses (a read-only folder, a full disk) ends the run with a summary (or one line naming
both paths) and keeps the last whole checkpoint, with no temporary left."""

import errno
import json
import os
import pickle

import pytest
import torch

from helpers import make_env
from runs import QUICK, compose_run_16, run_cli, stopped_run
from uavvlc.learn.records import checkpoint
from uavvlc.train import train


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
        train(compose_run_16(f"resume={crafted}"), tmp_path / "run")
    assert not marker.exists()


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


def refuse_writes(monkeypatch, module, name, err, after=0, only=None):
    """``module.name`` (a writing function) raising ``err`` after ``after`` calls (``only``: calls
    with an argument that is a path ending in it)."""
    original, calls = getattr(module, name), {"n": 0}

    def refusing(*args, **kwargs):
        if only is None or any(str(arg).endswith(only) for arg in [*args, *kwargs.values()]):
            calls["n"] += 1
            if calls["n"] > after:
                raise err
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, refusing)


def test_a_checkpoints_folder_turned_read_only_ends_with_a_summary_and_the_last_checkpoint(tmp_path, monkeypatch):
    # as root a chmod refuses nothing: the folder's refusal, where a save meets it first (its temporary)
    denied = PermissionError(errno.EACCES, "Permission denied")
    refuse_writes(monkeypatch, checkpoint.tempfile, "mkstemp", denied, after=1, only="/checkpoints")
    message = run_cli("train", monkeypatch, *QUICK, f"hydra.run.dir={tmp_path}")
    last = tmp_path / "checkpoints" / "last.pt"
    assert message == (
        f"could not write {last}: Permission denied; the last whole checkpoint: {last}"  # frame 8's refused, 4's kept
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == message and summary["checkpoint"] == str(last) and summary["frames"] == 8
    assert checkpoint.load(last)["progress"]["frame"] == 4  # whole
    assert sorted(p.name for p in last.parent.iterdir()) == ["last.pt"]  # no temporary left


def test_a_full_disk_ends_with_a_summary_or_a_line_naming_the_paths(tmp_path, monkeypatch):
    full = OSError(errno.ENOSPC, "No space left on device")
    refuse_writes(monkeypatch, checkpoint.torch, "save", full, after=1)  # the second checkpoint
    message = run_cli("train", monkeypatch, *QUICK, f"hydra.run.dir={tmp_path / 'a'}")
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert message.startswith(f"could not write {tmp_path / 'a' / 'checkpoints' / 'last.pt'}: No space left")
    assert summary["error"] == message and checkpoint.load(summary["checkpoint"])["progress"]["frame"] == 4
    # the summary refused too: the line names both, the checkpoint is whole
    from uavvlc.learn.records import run_folder

    monkeypatch.undo()
    refuse_writes(monkeypatch, checkpoint.torch, "save", full, after=1)
    refuse_writes(monkeypatch, run_folder.tempfile, "mkstemp", full, only=".summary.json.")
    message = run_cli("train", monkeypatch, *QUICK, f"hydra.run.dir={tmp_path / 'b'}")
    assert f"could not write {tmp_path / 'b' / 'summary.json'}: No space left on device" in message
    assert "the last whole checkpoint" in message and "\n" not in message
    assert not (tmp_path / "b" / "summary.json").exists()
    assert checkpoint.load(tmp_path / "b" / "checkpoints" / "last.pt")["progress"]["frame"] == 4


def test_checkpoint_keep_keeps_the_newest_periodic_checkpoints_by_frame(tmp_path):
    """TINY checkpoints every 2 frames (160 decisions of 4 x 10 x ... : frames 4 and 8 here)."""
    from runs import compose_run

    train(compose_run("train.checkpoint_every_decisions=80", "train.checkpoint_keep=2"), tmp_path)
    kept = sorted(p.name for p in (tmp_path / "checkpoints").glob("frame_*.pt"))
    assert kept == ["frame_0000006.pt", "frame_0000008.pt"]  # every 2 frames: 2, 4, 6, 8; the newest two
    assert checkpoint.load(tmp_path / "checkpoints" / kept[0])["progress"]["frame"] == 6
    assert checkpoint.load(tmp_path / "checkpoints" / kept[1])["progress"]["frame"] == 8


def test_checkpoint_replay_false_leaves_the_buffer_out_and_still_resumes(tmp_path, capsys):
    from runs import compose_run

    train(compose_run(), tmp_path / "whole", stop_after_frames=4)
    train(compose_run("train.checkpoint_replay=false"), tmp_path / "light", stop_after_frames=4)
    whole, light = (tmp_path / name / "checkpoints" / "last.pt" for name in ("whole", "light"))
    assert checkpoint.load(light)["buffer"] == {"left_out": True}
    assert checkpoint.load(whole)["buffer"]["length"] == 160  # what the light one left out
    assert light.stat().st_size < whole.stat().st_size
    summary = train(compose_run("train.checkpoint_replay=false", f"resume={light}"), tmp_path / "light")
    assert summary["frames"] == 8 and summary["final_eval"] is not None
    assert "the checkpoint has no replay buffer" in capsys.readouterr().out
