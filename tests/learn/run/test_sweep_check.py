"""Every job of a sweep checked before the first starts (``uavvlc/learn/run/sweep_check.py``, round 4
of issue 41): a job a family would refuse stops the sweep at once, naming it and why; every
experiment of ``conf/experiment/`` passes."""

import subprocess
import sys

import pytest
from hydra import compose, initialize_config_dir

from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.run.sweep_check import refused_jobs, sweep_jobs

register_configs()


def multirun_config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        config = compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
        return config, refused_jobs(config)


def test_a_refused_job_stops_the_sweep_before_any_starts(tmp_path):
    command = [sys.executable, "-m", "uavvlc.train", "-m", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    command += ["algo=masac,mappo", "design.critic_burn_in=0,5", "train=smoke"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stdout[-2000:] + done.stderr[-2000:]
    assert "1 job(s) of the sweep would be refused at their start; none started" in done.stderr
    assert "job 3 (algo=mappo,design.critic_burn_in=5,train=smoke): invalid run config: design.critic_burn_in=5" in (
        done.stderr
    )
    assert not (tmp_path / "sweep").exists()


# the ladder's experiment is swept by python -m uavvlc.ladder (rungs and seeds on its command line);
# tuning's by Optuna, whose jobs come one at a time (each checked at its start)
SWEPT_HERE = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml") if p.stem not in ("ladder", "tuning"))


@pytest.mark.parametrize("experiment", SWEPT_HERE)
def test_every_experiment_of_conf_passes_the_check(experiment):
    config, problems = multirun_config(f"+experiment={experiment}", "budget=standard")
    assert problems == [] and len(sweep_jobs(config)) >= 2
