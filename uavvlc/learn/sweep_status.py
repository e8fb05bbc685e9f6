"""A Hydra callback that makes a sweep's exit status say whether every job succeeded.

Hydra's launchers run the jobs of a multirun; a job that fails writes ``error.txt`` into its
folder and returns (the others go on, ``uavvlc.train.main``). At the end of the multirun this
callback looks for those files in the sweep folder and, if there are any, names them and ends
the process with status 1. It is registered in ``conf/config.yaml`` (``hydra.callbacks``).
"""

from __future__ import annotations

from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class FailedJobsExitStatus(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        failed = sorted(Path(config.hydra.sweep.dir).glob("*/error.txt"))
        if failed:
            names = ", ".join(path.parent.name for path in failed)
            print(f"{len(failed)} job(s) of the sweep failed (error.txt in each): {names}")
            raise SystemExit(1)
