"""The Hydra callback that takes a run's folder before Hydra writes into it.

Hydra writes ``.hydra/*.yaml`` and the job's log into ``hydra.run.dir`` before the task runs
(``hydra.core.utils.run_job``), and creates the folder first: a folder that cannot be written
ended in Hydra's own traceback, and a run refused in a folder another run was starting in had
already replaced that run's ``.hydra/``. This callback runs first (``on_run_start``, called before
``run_job``): it refuses, in one line naming the key, a folder that cannot be written or that
holds a run (unless this one resumes it), and claims the folder for this process
(:mod:`uavvlc.learn.records.claim`: one process at a time), so a second run started into it
together with the first is refused having written nothing. ``on_multirun_start`` checks that
``hydra.sweep.dir`` can be written. Registered in ``conf/config.yaml`` and ``conf/evaluate.yaml``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from uavvlc.config import ConfigError
from uavvlc.learn.records.claim import claim, release, unwritable
from uavvlc.learn.records.run_folder import check_run_folder


class RunFolderCheck(Callback):
    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        folder = Path(os.path.abspath(str(config.hydra.run.dir)))  # as run_job resolves it
        resume = config.get("resume")
        try:
            check_run_folder(folder, resume)  # before the claim: a refused folder gains no claim file
            claim(folder, "hydra.run.dir")
            check_run_folder(folder, resume)  # again, held: nothing can have started in it since
        except ConfigError as err:
            release(folder)
            raise SystemExit(str(err)) from None

    def on_run_end(self, config: DictConfig, **kwargs) -> None:
        release(os.path.abspath(str(config.hydra.run.dir)))

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        folder = Path(os.path.abspath(str(config.hydra.sweep.dir)))
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):  # whether a file can be made in it
                pass
        except OSError as err:
            raise SystemExit(str(unwritable("hydra.sweep.dir", folder, err))) from None
