"""A Hydra callback that checks every job of a sweep before the first starts.

A config a family refuses (``algo=mappo design.critic_burn_in=5``) is refused at a run's start
(:func:`uavvlc.learn.config.validate_run`), but inside a sweep that start may come hours in, and
the reason lands in that job's ``error.txt``. The checks are cheap, so ``on_multirun_start`` composes
each job of the sweep (Hydra's basic sweeper: ``hydra.sweeper.params`` and the command line's sweep
overrides, expanded as it expands them), checks it as the run would, and if any is refused names
every such job with its one-line reason and exits with status 1 before any job starts. Other
sweepers (Optuna's, whose jobs come one at a time) are checked job by job at their start.
Registered in ``conf/config.yaml``.
"""

from __future__ import annotations

import itertools

from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, open_dict

from uavvlc.config import ConfigError
from uavvlc.learn.compose import to_run_config


def sweep_jobs(config: DictConfig) -> list[list[str]]:
    """The jobs' overrides of a basic sweep, in the order Hydra's basic sweeper launches them (the
    product of every key's values, keys in the order given: ``hydra.sweeper.params``, then the
    command line's; a key given twice keeps its place and takes the later values)."""
    params = [f"{key}={value}" for key, value in (config.hydra.sweeper.get("params") or {}).items()]
    values: dict[str, list[str]] = {}
    for override in OverridesParser.create().parse_overrides([*params, *config.hydra.overrides.task]):
        key = override.get_key_element()
        if override.is_sweep_override():
            values[key] = [f"{key}={value}" for value in override.sweep_string_iterator()]
        else:
            values[key] = [f"{key}={override.get_value_element_as_str()}"]
    return [list(job) for job in itertools.product(*values.values())]


def refused_jobs(config: DictConfig) -> list[str]:
    """``job N (overrides): why`` for every job of the sweep its checks refuse."""
    hydra = GlobalHydra.instance().hydra
    problems = []
    for number, job in enumerate(sweep_jobs(config)):
        composed = hydra.compose_config(config.hydra.job.config_name, job, run_mode=RunMode.MULTIRUN)
        with open_dict(composed):
            del composed["hydra"]  # the job's own config, as the task gets it
        try:
            to_run_config(composed)
        except ConfigError as err:
            reason = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
            problems.append(f"job {number} ({','.join(job) or 'no overrides'}): {reason}")
    return problems


class SweepCheck(Callback):
    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        if config.hydra.runtime.choices.get("hydra/sweeper") != "basic":
            return
        problems = refused_jobs(config)
        if problems:
            lines = "\n  ".join(problems)
            head = f"{len(problems)} job(s) of the sweep would be refused at their start; none started"
            raise SystemExit(f"{head}:\n  {lines}")
