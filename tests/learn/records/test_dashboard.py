"""Where a run's metrics go besides ``metrics.csv`` (``uavvlc/learn/records/dashboard.py``): wandb, offline."""

from runs import compose_run
from uavvlc.train import train


def test_wandb_logger_works_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_SILENT", "true")
    train(compose_run("logger=wandb", "train.total_decisions=80", "train.init_random_decisions=40"), tmp_path)
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and any(runs[0].glob("*.wandb"))
