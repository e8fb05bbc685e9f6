"""A run folder held by one process at a time (``uavvlc/learn/records/claim.py``): two runs started
together into one folder, one runs and the other touches nothing; a run started into a folder
another process holds writes nothing; an output folder that cannot be written is named before
Hydra writes into it."""

import errno
import os
import subprocess
import sys

from runs import QUICK, run_cli


def start(folder, *overrides):
    command = [sys.executable, "-m", "uavvlc.train", *QUICK, *overrides, f"hydra.run.dir={folder}"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def files_of(folder):
    return {path.relative_to(folder).as_posix(): path.read_bytes() for path in folder.rglob("*") if path.is_file()}


def test_two_runs_started_together_into_one_folder_one_runs_the_other_touches_nothing(tmp_path):
    folder = tmp_path / "run"
    runs = {algo: start(folder, "train.total_decisions=160", f"algo={algo}") for algo in ("maddpg", "ddpg")}
    outputs = {algo: process.communicate(timeout=300)[0] for algo, process in runs.items()}
    status = {algo: process.returncode for algo, process in runs.items()}
    assert sorted(status.values()) == [0, 1], outputs
    winner = next(algo for algo, code in status.items() if code == 0)
    loser = next(algo for algo in status if algo != winner)
    refusal = outputs[loser].strip().splitlines()[-1]
    # in use while the winner runs; a loser that came after it ended meets its run, refused the same
    assert f"hydra.run.dir='{folder}' is in use by another run" in refusal or "already holds a run" in refusal
    files = files_of(folder)
    assert files[".hydra/overrides.yaml"].decode().endswith(f"- algo={winner}\n")  # the winner's, not the loser's
    assert files[".hydra/original/overrides.yaml"] == files[".hydra/overrides.yaml"]
    assert (
        f"name: {winner}\n" in files["config.yaml"].decode()
        and f"name: {winner}\n" in files[".hydra/config.yaml"].decode()
    )
    frames = [line.split(",")[0] for line in files["metrics.csv"].decode().splitlines()[1:]]
    assert frames == [str(k) for k in range(1, 5)]  # one run's rows, each once


def test_a_run_started_into_a_folder_another_process_holds_writes_nothing(tmp_path):
    from uavvlc.learn.records.claim import claim, release

    folder = tmp_path / "run"
    claim(folder)  # as a run starting there now holds it
    try:
        before = files_of(folder)
        output, _ = start(folder).communicate(timeout=300)
        assert files_of(folder) == before and not (folder / ".hydra").exists()
    finally:
        release(folder)
    assert not folder.exists()  # the claim made it and it held nothing else: gone with the claim
    assert output.strip().splitlines()[-1].startswith(f"hydra.run.dir='{folder}' is in use by another run (process ")


def test_an_output_folder_that_cannot_be_written_is_named_before_hydra_writes(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    for folder, reason in ((tmp_path / "file", "a file stands there"), (tmp_path / "file" / "run", "Not a directory")):
        message = run_cli("train", monkeypatch, f"hydra.run.dir={folder}")
        assert message.startswith(f"hydra.run.dir='{folder}': cannot write there: {reason}; choose a folder"), message
    assert "hydra.sweep.dir=" in run_cli("train", monkeypatch, "-m", f"hydra.sweep.dir={tmp_path / 'file'}", "seed=0,1")
    message = run_cli("evaluate", monkeypatch, f"hydra.run.dir={tmp_path / 'file'}")
    assert message.startswith(f"hydra.run.dir='{tmp_path / 'file'}': cannot write there: a file stands there")
    # as root nothing is read-only to a chmod: the refusals a read-only file system and a folder
    # without write permission give, where the check meets them
    mkdir, open_file = os.mkdir, os.open

    def read_only_mkdir(path, *args, **kwargs):
        if str(path).startswith(str(tmp_path / "ro")):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return mkdir(path, *args, **kwargs)

    def denied_open(path, *args, **kwargs):
        if str(path).startswith(str(tmp_path / "locked")):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return open_file(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", read_only_mkdir)
    monkeypatch.setattr(os, "open", denied_open)
    (tmp_path / "locked").mkdir()
    for folder, reason in (
        (tmp_path / "ro" / "run", "Read-only file system"),
        (tmp_path / "locked", "Permission denied"),
    ):
        message = run_cli("train", monkeypatch, f"hydra.run.dir={folder}")
        assert message.startswith(f"hydra.run.dir='{folder}': cannot write there: {reason}"), message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "locked"] and not any((tmp_path / "locked").iterdir())
