"""A run's metrics rows on their way to disk (``uavvlc/learn/run/rows.py``): each episode's means on
its last frame's row, and the resolved config beside them in the run folder."""

import pytest

from runs import compose_run
from uavvlc.train import train


def test_episode_means_and_resolved_config_in_run_folder(tmp_path):
    train(compose_run(), tmp_path)  # 5-frame episodes, 8 frames: one episode row
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    values = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    episode_rows = [v for v in values if v["episode/reward"]]
    assert [v["frame"] for v in episode_rows] == ["5"]
    expected = sum(float(v["train/reward"]) for v in values[:5]) / 5
    assert float(episode_rows[0]["episode/reward"]) == pytest.approx(expected)
    from omegaconf import OmegaConf

    saved = OmegaConf.load(tmp_path / "config.yaml")
    assert saved.algo.name == "modified" and saved.train.total_decisions == 320
