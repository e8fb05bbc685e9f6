"""Where a run's metrics go besides ``metrics.csv``: its dashboards (wandb, TensorBoard, through
TorchRL's loggers), and the progress bar.

The dashboards are open for the whole of :meth:`~uavvlc.learn.run.experiment.Experiment.fit`, so
that every row that reaches ``metrics.csv`` reaches each of them (the rows held for their periodic
evaluation are written after training's loop, in the final evaluation or at a stop), and the run's
end reaches them as their summary: the final evaluation, the references and how the run ended
(wandb's run summary; TensorBoard's ``summary/*`` scalars, its HPARAMS tab and a text). A resumed
run opens new dashboards and logs the checkpoint's rows into them first: each dashboard run holds
every row of its run folder's ``metrics.csv``.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

from omegaconf import OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.config import RunConfig

#: the package each dashboard needs (a dependency of the project: see pyproject.toml)
PACKAGES = {"wandb": "wandb", "tensorboard": "tensorboard"}


def check_logger_available(dashboards: list[str]) -> None:
    """Fail before any work if a chosen dashboard's package is missing."""
    for name in dashboards:
        package = PACKAGES[name]
        if importlib.util.find_spec(package) is None:
            raise ConfigError(f"logger={name} needs the {package} package: pip install {package}")


def flat_numbers(node: dict, prefix: str = "") -> dict[str, float]:
    """The finite numbers of a nested dict, keys joined by ``/`` (a summary, a config)."""
    out: dict[str, float] = {}
    for key, value in node.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out |= flat_numbers(value, f"{name}/")
        elif isinstance(value, bool):
            out[name] = float(value)
        elif isinstance(value, int | float) and math.isfinite(value):
            out[name] = value
    return out


class WandbDashboard:
    """A wandb run (offline unless ``logger.wandb_mode`` says otherwise), files under the run folder."""

    def __init__(self, run: RunConfig, out: Path, name: str):
        from torchrl.record.loggers.wandb import WandbLogger

        config = OmegaConf.to_container(OmegaConf.structured(run))
        self.logger = WandbLogger(
            exp_name=name, save_dir=str(out), project=run.logger.project, mode=run.logger.wandb_mode, config=config
        )

    def row(self, metrics: dict, step: int) -> None:
        self.logger.log_metrics(metrics, step=step)

    def summary(self, numbers: dict[str, float], text: str, step: int) -> None:
        self.logger.experiment.summary.update(numbers)

    def video(self, path: Path, step: int) -> None:
        import wandb

        self.logger.experiment.log({"eval/video": wandb.Video(str(path), format="gif"), "eval/video_frame": step})

    def close(self, failed: bool) -> None:
        self.logger.experiment.finish(exit_code=1 if failed else 0)


class TensorboardDashboard:
    """A TensorBoard run in ``<run folder>/tensorboard/<name>`` (``tensorboard --logdir outputs``)."""

    def __init__(self, run: RunConfig, out: Path, name: str):
        from torchrl.record.loggers.tensorboard import TensorboardLogger

        self.config = flat_numbers(OmegaConf.to_container(OmegaConf.structured(run)))
        self.logger = TensorboardLogger(exp_name=name, log_dir=str(out / "tensorboard"))

    def row(self, metrics: dict, step: int) -> None:
        self.logger.log_metrics(metrics, step=step)

    def summary(self, numbers: dict[str, float], text: str, step: int) -> None:
        writer = self.logger.experiment
        for key, value in numbers.items():
            writer.add_scalar(f"summary/{key}", value, global_step=step)
        writer.add_hparams(self.config, {f"hparam/{k}": v for k, v in numbers.items()}, run_name=".")
        writer.add_text("summary", text, global_step=step)

    def video(self, path: Path, step: int) -> None:
        """The GIF as an image summary (TensorBoard's image tab animates it): what torch's
        ``add_video`` writes, without the moviepy it needs to encode one."""
        from PIL import Image
        from tensorboard.compat.proto.summary_pb2 import Summary

        with Image.open(path) as gif:
            width, height = gif.size
        image = Summary.Image(height=height, width=width, colorspace=3, encoded_image_string=path.read_bytes())
        self.logger.experiment.file_writer.add_summary(
            Summary(value=[Summary.Value(tag="eval/video", image=image)]), step
        )

    def close(self, failed: bool) -> None:
        self.logger.experiment.close()


#: the dashboards ``logger=`` may open, beside the csv that is always written
DASHBOARDS = {"wandb": WandbDashboard, "tensorboard": TensorboardDashboard}


class Dashboards:
    """The run's open dashboards (none with ``logger=csv``): each row, then the run's summary."""

    def __init__(self, run: RunConfig, out: Path, resumed_at: int | None = None):
        # a seed's folder (seedK) is named with its batch's folder
        name = f"{out.parent.name}-{out.name}" if out.name.startswith("seed") else out.name
        name = name if resumed_at is None else f"{name}-resumed-at-frame-{resumed_at}"
        self.open = [DASHBOARDS[kind](run, out, name) for kind in run.logger.dashboards()]
        self.last_step = 0

    def row(self, row: dict) -> None:
        """One metrics row (its ``frame`` the step), to every dashboard."""
        step = int(row["frame"])
        metrics = {k: v for k, v in row.items() if k != "frame" and isinstance(v, int | float)}
        for dashboard in self.open:
            dashboard.row(metrics, step)
        self.last_step = max(self.last_step, step)

    def summary(self, summary: dict) -> None:
        """The run's end (a ``summary.json``): its numbers, and the whole of it as a text."""
        numbers = flat_numbers(summary)
        text = "```\n" + json.dumps(summary, indent=2) + "\n```"
        for dashboard in self.open:
            dashboard.summary(numbers, text, self.last_step)

    def video(self, path: Path, step: int) -> None:
        """An evaluation video (a GIF file) at ``step``, to every dashboard."""
        for dashboard in self.open:
            dashboard.video(path, step)

    def close(self, failed: bool = False) -> None:
        for dashboard in self.open:
            dashboard.close(failed)
        self.open = []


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
