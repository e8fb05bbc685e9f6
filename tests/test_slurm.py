"""Sweeps through ``hydra/launcher=slurm`` on a live single-node SLURM (``scripts/slurm_local.sh``).

Run by ``.ci/run`` after the test suite, between ``slurm_local.sh start`` and ``stop`` (marker
``slurm``, out of the default run): ``SLURM_CONF`` must point at the running cluster's config.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slurm

TINY = [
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
SLURM = ["hydra/launcher=slurm", "hydra.launcher.partition=debug", "hydra.launcher.cpus_per_task=1"]
SLURM += ["hydra.launcher.mem_gb=2"]


@pytest.fixture(scope="module", autouse=True)
def live_cluster():
    if "SLURM_CONF" not in os.environ:
        pytest.fail("SLURM_CONF is not set: start the cluster with scripts/slurm_local.sh start and export it")
    state = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True)
    assert state.returncode == 0 and "idle" in state.stdout, f"no idle SLURM node: {state.stdout} {state.stderr}"


def sweep(folder, *overrides, status=0, timeout=300):
    command = [sys.executable, "-m", "uavvlc.train", "-m", *SLURM, f"hydra.sweep.dir={folder}", *TINY, *overrides]
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == status, (done.stdout + done.stderr)[-3000:]
    return sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))


def test_two_job_sweep_runs_on_slurm_and_the_report_reads_it(tmp_path):
    jobs = sweep(tmp_path / "sweep", "hydra.launcher.timeout_min=10", "train.total_decisions=160", "seed=0,1")
    assert len(jobs) == 2
    for job in jobs:
        summary = json.loads((job / "summary.json").read_text())
        assert summary["decisions"] == 160 and summary["final_eval"] is not None and summary["stopped_by"] is None
        assert (job / "checkpoints" / "final.pt").is_file()
    report = subprocess.run(
        [sys.executable, "-m", "uavvlc.report", str(tmp_path / "sweep"), "--no-trajectory"],
        capture_output=True,
        text=True,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    assert "2 ok" in (tmp_path / "sweep" / "report.md").read_text()


def test_a_job_stopped_by_its_time_limit_resumes_from_its_checkpoint(tmp_path):
    # a 2-minute limit on a longer run: SLURM warns (USR2, signal_delay_s = 30 s before the limit),
    # the run checkpoints and stops, and the sweep says so (status 1)
    overrides = ("hydra.launcher.timeout_min=2", "train.total_decisions=100000", "seed=0")
    (job,) = sweep(tmp_path / "sweep", *overrides, status=1, timeout=600)
    summary = json.loads((job / "summary.json").read_text())
    assert summary["stopped_by"] in ("SIGUSR2", "SIGTERM") and 0 < summary["frames"] < 5000
    # resume= continues from the checkpoint (stopped again here after a few frames: it is long)
    last = job / "checkpoints" / "last.pt"
    # quoted for Hydra's override grammar: sweep folder names hold '=', ',' and brackets
    command = [sys.executable, "-m", "uavvlc.train", f"resume='{last}'", f"hydra.run.dir='{job}'"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and _rows(job / "metrics.csv") < summary["frames"] + 20:
        time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, output[-3000:]
    resumed = json.loads((job / "summary.json").read_text())
    assert resumed["frames"] >= summary["frames"] + 20 and resumed["stopped_by"] == "SIGTERM"


def _rows(metrics) -> int:
    try:
        return max(0, len(metrics.read_text().splitlines()) - 1)
    except OSError:
        return 0
