"""Train the UAVs: ``python -m uavvlc.train [algo=...] [train=quick|standard|paper] [key=value ...]``.

The Hydra entry point over ``conf/``: it composes the run config, builds a
:class:`uavvlc.learn.experiment.Experiment` in Hydra's run folder, fits it and prints the
summary line. Everything it runs lives in :mod:`uavvlc.learn`.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.config import CONF_DIR, RunConfig, register_configs
from uavvlc.learn.dashboard import check_logger_available
from uavvlc.learn.experiment import Experiment
from uavvlc.learn.run_config import to_run_config
from uavvlc.learn.summary import summary_line

register_configs()


def train(cfg: DictConfig | RunConfig, output_dir: str | Path, stop_after_frames: int | None = None) -> dict:
    """Run one training job into ``output_dir``; returns its summary (also written as summary.json).

    ``stop_after_frames`` acts like a SIGTERM after that many frames (for tests of resume).
    """
    run = to_run_config(cfg)
    check_logger_available(run.logger.backend)
    out = Path(output_dir)
    experiment = Experiment(run, out, stop_after_frames=stop_after_frames)
    if run.resume:
        from uavvlc.learn import checkpoint

        experiment.load_state_dict(checkpoint.load(run.resume))
    out.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(run), out / "config.yaml")  # the resolved config, also outside Hydra
    return experiment.fit()


@hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    """One run; returns its steady-state evaluation reward ([D14]), the objective a Hydra sweeper
    (``+experiment=tuning``, Optuna) maximizes; None when the run failed or stopped early."""
    import traceback

    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        summary = train(cfg, output_dir)
    except Exception as err:
        if hydra_cfg.mode != RunMode.MULTIRUN:
            if isinstance(err, ConfigError):
                raise SystemExit(str(err)) from None
            raise
        # in a sweep, one failed job must not stop or corrupt the others: record it and go on
        # (the report marks a job folder with error.txt and no summary.json as failed)
        (output_dir / "error.txt").write_text(traceback.format_exc())
        print(f"job {hydra_cfg.job.num} failed; traceback in {output_dir / 'error.txt'}")
        return None
    print(summary_line(summary))
    return summary["final_eval"]["steady_reward"] if summary["final_eval"] else None


if __name__ == "__main__":
    main()
