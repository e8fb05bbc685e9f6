"""Where a run's metrics go besides ``metrics.csv``: wandb or tensorboard, and the progress bar."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from omegaconf import OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.config import RunConfig


def check_logger_available(backend: str) -> None:
    """Fail before any work if the chosen logger's package is missing."""
    package = {"wandb": "wandb", "tensorboard": "tensorboard"}.get(backend)
    if package and importlib.util.find_spec(package) is None:
        raise ConfigError(f"logger={backend} needs the {package} package: pip install {package}")


def make_dashboard(run: RunConfig, out: Path):
    """A TorchRL logger for wandb (offline unless logger.wandb_mode says otherwise) or tensorboard."""
    backend = run.logger.backend
    if backend == "csv":
        return None
    from torchrl.record.loggers import get_logger

    if backend == "wandb":
        return get_logger(
            "wandb",
            logger_name=str(out),
            experiment_name=out.name,
            wandb_kwargs={
                "project": run.logger.project,
                "mode": run.logger.wandb_mode,
                "config": OmegaConf.to_container(OmegaConf.structured(run)),
            },
        )
    return get_logger("tensorboard", logger_name=str(out / "tensorboard"), experiment_name=out.name)


def close_dashboard(dashboard, backend: str) -> None:
    if dashboard is not None and backend == "wandb":
        dashboard.experiment.finish()


class ProgressBar:
    """A tqdm bar with reward, rate and power (nothing when ``progress=false``)."""

    def __init__(self, enabled: bool, frames: int):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=frames, unit="frame", dynamic_ncols=True)

    def update(self, row: dict) -> None:
        if self.bar is not None:
            self.bar.set_postfix(
                reward=f"{row['train/reward']:.3f}",
                rate=f"{row['train/total_rate_mbps']:.1f}Mb/s",
                power=f"{row['train/total_power_w']:.1f}W",
            )
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
