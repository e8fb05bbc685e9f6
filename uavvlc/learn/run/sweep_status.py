"""A Hydra callback that makes a sweep's exit status say whether every job succeeded.

Hydra's launchers run the jobs of a multirun; a job that fails writes ``error.txt`` into its
folder and returns (the others go on, ``uavvlc.train.main``); a job stopped by a signal (SLURM's
time limit) writes a summary with ``stopped_by``. At the end of the multirun this callback looks
for both in the sweep folder and, if there are any, names them and ends the process with
status 1. It is registered in ``conf/config.yaml`` (``hydra.callbacks``).
"""

from __future__ import annotations

import json
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class FailedJobsExitStatus(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        sweep = Path(config.hydra.sweep.dir)
        # a job's own files, or its seeds' (train.seeds: <job>/seed<k>/), named by the job
        failed = _jobs(sweep, "error.txt", lambda path: True)
        stopped = _jobs(sweep, "summary.json", _stopped)
        if failed:
            print(f"{len(failed)} job(s) of the sweep failed (error.txt in each): {', '.join(failed)}")
        if stopped:
            print(f"{len(stopped)} job(s) stopped early with a checkpoint to resume: {', '.join(stopped)}")
        if failed or stopped:
            raise SystemExit(1)


def _jobs(sweep: Path, name: str, holds) -> list[str]:
    """The job folders of ``sweep`` whose own ``name`` or a seed's satisfies ``holds``."""
    paths = [*sweep.glob(f"*/{name}"), *sweep.glob(f"*/seed*/{name}")]
    return sorted({path.relative_to(sweep).parts[0] for path in paths if holds(path)})


def _stopped(summary: Path) -> bool:
    try:
        data = json.loads(summary.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and bool(data.get("stopped_by"))
