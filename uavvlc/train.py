"""Train the UAVs: ``python -m uavvlc.train [algo=...] [train=quick|standard|paper] [key=value ...]``.

The Hydra entry point over ``conf/``: it composes the run config, builds a
:class:`uavvlc.learn.experiment.Experiment` in Hydra's run folder, fits it and prints the
summary line. Everything it runs lives in :mod:`uavvlc.learn`.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn import checkpoint
from uavvlc.learn.checkpoint import CheckpointError
from uavvlc.learn.config import CONF_DIR, RunConfig, register_configs
from uavvlc.learn.dashboard import check_logger_available
from uavvlc.learn.experiment import Experiment
from uavvlc.learn.run_config import resume_config, to_run_config
from uavvlc.learn.summary import summary_line

register_configs()
# submitit's warnings about a cluster without accounting (every job poll) are noise: see
# conf/hydra/launcher/slurm.yaml; a user's own SUBMITIT_LOG_LEVEL wins
os.environ.setdefault("SUBMITIT_LOG_LEVEL", "ERROR")


def train(
    cfg: DictConfig | RunConfig,
    output_dir: str | Path,
    stop_after_frames: int | None = None,
    overrides: list[str] | None = None,
    hydra_dir: str | Path | None = None,
) -> dict:
    """Run one training job into ``output_dir``; returns its summary (also written as summary.json).

    With ``resume=PATH`` the run continues under its checkpoint's config: ``overrides`` (the
    command line's) may change only what cannot change its numbers (``RESUME_ALLOWED``), and
    nothing is written into the run folder before the checkpoint has loaded and matched.
    ``hydra_dir``: the run's ``.hydra`` folder (kept in its checkpoints, restored on a resume).
    ``stop_after_frames`` acts like a SIGTERM after that many frames (for tests of resume).
    """
    run = to_run_config(cfg)
    saved = None
    if run.resume:
        saved = checkpoint.load(run.resume)
        restore_run_files(hydra_dir, saved.get("run_files") or {})  # Hydra rewrote them for this attempt
        run = resume_config(saved["config"], run, overrides)
    check_logger_available(run.logger.backend)
    out = Path(output_dir)
    experiment = Experiment(run, out, stop_after_frames=stop_after_frames, run_files=read_run_files(hydra_dir))
    if saved is not None:
        experiment.load_state_dict(saved)
    out.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(run), out / "config.yaml")  # the resolved config, also outside Hydra
    return experiment.fit()


def read_run_files(hydra_dir: str | Path | None) -> dict[str, str]:
    """The texts of a run's Hydra metadata (``.hydra/*.yaml``)."""
    if hydra_dir is None or not Path(hydra_dir).is_dir():
        return {}
    return {path.name: path.read_text() for path in sorted(Path(hydra_dir).glob("*.yaml"))}


def restore_run_files(hydra_dir: str | Path | None, files: dict[str, str]) -> None:
    """Put back the original run's Hydra metadata (the report groups runs by its overrides)."""
    if hydra_dir is None or not files:
        return
    Path(hydra_dir).mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (Path(hydra_dir) / name).write_text(text)


@hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    """One run; returns its steady-state evaluation reward ([D14]), the objective a Hydra sweeper
    (``+experiment=tuning``, Optuna) maximizes; None when the run failed or stopped early."""
    import traceback

    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    hydra_dir = output_dir / hydra_cfg.output_subdir if hydra_cfg.output_subdir else None
    try:
        summary = train(cfg, output_dir, overrides=list(hydra_cfg.overrides.task), hydra_dir=hydra_dir)
    except Exception as err:
        if hydra_cfg.mode != RunMode.MULTIRUN:
            if isinstance(err, ConfigError | CheckpointError):
                raise SystemExit(str(err)) from None
            raise
        # in a sweep, one failed job must not stop or corrupt the others: record it and go on
        # (the report marks a job folder with error.txt and no summary.json as failed)
        (output_dir / "error.txt").write_text(traceback.format_exc())
        print(f"job {hydra_cfg.job.num} failed; traceback in {output_dir / 'error.txt'}")
        return None
    print(summary_line(summary))
    stopped_by_signal = summary["stopped_by"] in signal.Signals.__members__
    # 128 + N after signal N, so that a shell, or Hydra's basic launcher, runs nothing more; a job
    # under submitit (its own process) returns instead: submitit needs the job's result to finish
    if stopped_by_signal and "SUBMITIT_FOLDER" not in os.environ:
        raise SystemExit(128 + signal.Signals[summary["stopped_by"]].value)
    return summary["final_eval"]["steady_reward"] if summary["final_eval"] else None


if __name__ == "__main__":
    main()
