"""Reliability, round 3 (issue 28): no run reported as trained that never trained, one result per
run folder under a race, every end leaves its summary. Each numbered case of the issue, as a test:

1, 2. a run that cannot train is refused at start naming the keys; one that did no update is
   summarized and printed as untrained; 3. two runs started together into one folder: one runs,
   the other touches nothing; 4. the report counts a job folder once (symlinks) and flags a seed
   twice in a variant; 5. ``scenario.dtype=float64`` trains and evaluates, an unexpected failure
   leaves ``error.txt`` and a summary; 6. the ladder's and 7. the benchmarks' bad arguments are
   named; 8. an output folder that cannot be written is named before Hydra writes; 9, 10. a
   write the disk refuses ends the run with a summary (or a line naming the path) and keeps the
   last whole checkpoint.
"""

import errno
import json
import os
import subprocess
import sys

import pytest
import torch

from test_reliability import TINY, compose_run, run_cli
from uavvlc.evaluate import run_evaluation
from uavvlc.learn.records import checkpoint
from uavvlc.train import main, train

QUICK = [*TINY, "train.evaluation_worker=false"]  # no worker process to start: faster


def evaluate_config(policy, *overrides):
    from hydra import compose, initialize_config_dir

    from uavvlc.train import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=[f"policy={policy}", "envs=2", *overrides])


# 5 ------------------------------------------------------------------------------------------
def test_float64_scenarios_train_and_evaluate(tmp_path):
    summary = train(compose_run("scenario.dtype=float64"), tmp_path / "run")
    assert summary["final_eval"] is not None and summary["updates"] == 28
    final = tmp_path / "run" / "checkpoints" / "final.pt"
    weights = checkpoint.load(final)["loss"]
    assert {v.dtype for v in weights.values() if v.is_floating_point()} == {torch.float64}
    for policy, overrides in (
        (final, []),
        (tmp_path / "float32" / "checkpoints" / "last.pt", ["scenario.dtype=float64"]),
    ):
        if not policy.is_file():  # a float32 run, evaluated in float64 physics
            train(compose_run("train.evaluation_worker=false"), policy.parents[1], stop_after_frames=4)
        result = run_evaluation(evaluate_config(f"checkpoint:{policy}", *overrides), tmp_path / "eval", overrides)
        assert result["scenario"]["dtype"] == "float64" and result["metrics"]["scenarios"] == 2
        assert json.loads((tmp_path / "eval" / "evaluation.json").read_text())["policy"] == f"checkpoint:{policy}"


# 1, 2 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "overrides,message",
    [
        (["train.batch_size=500"], "train.batch_size=500: allowed at most the 320 decisions the run collects"),
        (
            ["train.total_decisions=20", "train.init_random_decisions=40", "train.batch_size=64"],
            "train.batch_size=64: allowed at most the 40 decisions the run collects (train.total_decisions=20:",
        ),
        (["train.total_decisions=20", "train.init_random_decisions=41"], "train.init_random_decisions=41: allowed"),
        (["train.updates_per_decision=0.001"], "train.updates_per_decision=0.001: allowed a number giving at least"),
        (["design.critic_burn_in=28"], "design.critic_burn_in=28: allowed fewer than the run's 28 updates"),
        (["algo=masac", "train.batch_size=400"], "train.batch_size=400: allowed at most the 320 decisions"),
    ],
)
def test_a_run_that_cannot_train_is_refused_at_start_naming_the_keys(tmp_path, monkeypatch, overrides, message):
    status = run_cli("train", monkeypatch, *TINY, *overrides, f"hydra.run.dir={tmp_path}")
    assert isinstance(status, str) and message in status, status
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_a_run_that_did_no_update_is_summarized_and_printed_as_untrained(tmp_path, capsys, monkeypatch):
    from uavvlc.report.sweep import load_job

    # every frame's n-step windows one decision late: the replay never holds the batch the start allowed
    argv = [*TINY, "train.batch_size=320", "train.n_step=2", f"hydra.run.dir={tmp_path}"]
    monkeypatch.setattr(sys, "argv", ["uavvlc.train", *argv])
    main()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["updates"] == 0 and summary["trained"] is False and summary["final_eval"] is not None
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "untrained (0 updates" in line and "learned" not in line
    job = load_job(tmp_path)
    assert job.status == "untrained" and not job.ok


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


# 9, 10 --------------------------------------------------------------------------------------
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


def test_a_refused_metrics_row_leaves_whole_rows(tmp_path, monkeypatch):
    from uavvlc.learn.records import metrics
    from uavvlc.learn.records.run_folder import RecordWriteError

    table = metrics.CsvTable(tmp_path / "metrics.csv")
    table.append({"frame": 1, "x": 0.5})
    before = (tmp_path / "metrics.csv").read_text()

    class FullDisk:  # half a row written, then the disk is full
        def __init__(self, handle, fieldnames):
            self.handle = handle

        def writerow(self, row):
            self.handle.write("2,0.")
            self.handle.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(metrics.csv, "DictWriter", FullDisk)
    with pytest.raises(RecordWriteError, match="metrics.csv: No space left on device"):
        table.append({"frame": 2, "x": 0.25})
    assert (tmp_path / "metrics.csv").read_text() == before


# 3 ------------------------------------------------------------------------------------------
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


# 8 ------------------------------------------------------------------------------------------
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


# 4 ------------------------------------------------------------------------------------------
def test_the_report_counts_a_job_folder_once_and_flags_a_seed_twice(tmp_path):
    import shutil

    from test_report import motion_sweep
    from uavvlc.report import build_report, read_sweep

    root = motion_sweep(tmp_path / "sweep", [-1.0, -0.9], [-1.1, -1.0])  # 3 variants x seeds 0, 1
    first = sorted(root.iterdir())[0]
    (root / "latest").symlink_to(first)  # a link to one of its job folders
    (root / "loop").symlink_to(root)  # to its own folder, and to the folder above it
    (root / "up").symlink_to(tmp_path)
    sweep = read_sweep(root)
    assert len(sweep.jobs) == 6 and {os.path.realpath(job.path) for job in sweep.jobs} == {
        os.path.realpath(path) for path in root.iterdir() if not path.is_symlink()
    }
    assert all(sorted(job.seed for job in v.ok_jobs) == [0, 1] for vs in sweep.variants.values() for v in vs)
    assert "twice" not in build_report(root, trajectory=False).read_text()
    shutil.copytree(first, root / "9_copy")  # the same variant and seed in a second folder: flagged
    md = build_report(root, trajectory=False).read_text()
    assert f"**seed 0 twice** in `scenario.motion=constant_acceleration`: `{first.name}`, `9_copy`" in md


# 6 ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv,message",
    [
        (["rungs="], "rungs=None: allowed a non-empty list of ['L1', "),
        (["rungs=L9"], "rungs=['L9']: allowed a non-empty list of ['L1', "),
        (["heuristic_margins=foo"], "heuristic_margins='foo': allowed a non-empty list of numbers >= 0 (m)"),
        (["heuristic_margins=[0,-1]"], "heuristic_margins=[0, -1]: allowed a non-empty list of numbers >= 0 (m)"),
        (["cache_dir="], "cache_dir=None: allowed a folder's path"),
    ],
)
def test_the_ladders_bad_arguments_are_named(argv, message, tmp_path):
    from uavvlc import ladder

    with pytest.raises(SystemExit) as exited:
        ladder.main([*argv, f"hydra.sweep.dir={tmp_path / 'sweep'}"])
    assert exited.value.code.startswith("invalid ladder arguments:\n  " + message), exited.value.code
    assert not (tmp_path / "sweep").exists()


# 7 ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv,message",
    [
        (["env", "--batches", "0"], "argument --batches: 0: allowed an integer >= 1"),
        (["env", "--seconds", "-1"], "argument --seconds: -1: allowed a number > 0"),
        (
            ["env", "--device", "cuda"],
            "argument --device: 'cuda': allowed cpu: torch.cuda.is_available() is False on this machine",
        ),
        (["env", "--sizes", "0,9"], "argument --sizes: size '0,9': allowed F,M (integers >= 1) such as 3,9"),
        (["train", "--batch-size", "0"], "argument --batch-size: 0: allowed an integer >= 1"),
        (["train", "--rounds", "0"], "argument --rounds: 0: allowed an integer >= 1"),
        (["train", "--threads", "-1"], "argument --threads: -1: allowed an integer >= 1"),
        (["seeds", "--seeds", "0"], "argument --seeds: 0: allowed integers >= 1 separated by commas"),
        (["seeds", "--parallel", "0"], "argument --parallel: 0: allowed an integer >= 1"),
    ],
)
def test_the_benchmarks_bad_options_are_argparse_errors_naming_them(argv, message, monkeypatch, capsys):
    from uavvlc.bench.__main__ import main as bench

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # as on a machine without CUDA
    with pytest.raises(SystemExit) as exited:
        bench(argv)
    assert exited.value.code == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert line.startswith(f"python -m uavvlc.bench {argv[0]}: error: {message}"), line
