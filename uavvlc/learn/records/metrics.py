"""Per-frame metrics of SPEC 9 from collected or evaluated data, and the run's CSV table."""

from __future__ import annotations

import contextlib
import csv
from pathlib import Path

import torch
from tensordict import TensorDictBase

from uavvlc.learn.records.run_folder import RecordWriteError

# env diagnostics logged per frame: name -> (key under "next", scale)
ENV_METRICS = {
    "reward": (("agents", "reward"), 1.0),
    "global_reward": ("global_reward", 1.0),
    "total_rate_mbps": (("info", "total_rate"), 1e-6),
    "total_power_w": (("info", "total_power"), 1.0),
    "outage": (("info", "outage_fraction"), 1.0),
    "served_users": (("info", "served_users"), 1.0),
    "comp_users": (("info", "comp_users"), 1.0),
    "boundary_hits": (("info", "boundary_hits"), 1.0),
}


def per_scenario_steps(steps: list[TensorDictBase]) -> dict[str, torch.Tensor]:
    """Each metric ``[steps, B]`` (float64; per-agent rewards averaged over the agents) from the
    steps' ``"next"`` tensordicts ``[B]``."""
    out = {}
    for name, (key, scale) in ENV_METRICS.items():
        values = torch.stack([step.get(key) for step in steps])  # [steps, B, ...]
        out[name] = values.reshape(*values.shape[:2], -1).double().mean(-1) * scale
    return out


def env_metrics(data: TensorDictBase, prefix: str = "") -> dict[str, float]:
    """Means over scenarios and steps of the env's per-step outputs (``data``: ``[B, T]``)."""
    nxt = data.get("next")
    return {f"{prefix}{name}": nxt.get(key).float().mean().item() * scale for name, (key, scale) in ENV_METRICS.items()}


class CsvTable:
    """One row per logged frame; columns grow as new metrics appear (the file is rewritten then)."""

    def __init__(self, path: Path, rows: list[dict] | None = None):
        self.path = Path(path)
        self.rows: list[dict] = list(rows or [])
        self.columns: list[str] = []
        for row in self.rows:
            self._extend_columns(row)

    def _extend_columns(self, row: dict) -> bool:
        new = [key for key in row if key not in self.columns]
        self.columns.extend(new)
        return bool(new)

    def append(self, row: dict) -> None:
        """Add ``row``, to the file too; a write the file system refuses raises ``RecordWriteError``
        and leaves the file with whole rows only (the row is cut off again)."""
        self.rows.append(row)
        if self._extend_columns(row) or not self.path.exists():
            self.rewrite()
            return
        try:
            with self.path.open("a", newline="") as handle:
                end = handle.tell()
                try:
                    csv.DictWriter(handle, fieldnames=self.columns).writerow(row)
                    handle.flush()
                except OSError:
                    handle.truncate(end)
                    raise
        except OSError as err:
            raise RecordWriteError.of(self.path, err) from None

    def rewrite(self) -> None:
        """The whole table, through a temporary file and a rename."""
        tmp = self.path.with_suffix(".csv.tmp")
        try:
            with tmp.open("w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=self.columns)
                writer.writeheader()
                writer.writerows(self.rows)
            tmp.replace(self.path)
        except OSError as err:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            raise RecordWriteError.of(self.path, err) from None
