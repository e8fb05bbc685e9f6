"""``python -m uavvlc.report`` (``uavvlc/report/__init__.py``): a sweep with an incomplete run,
reported from the command line."""

from __future__ import annotations

import json
import subprocess
import sys

from reports import motion_sweep


def test_incomplete_run_and_cli(tmp_path):
    root = motion_sweep(tmp_path / "sweep", [-0.9, -0.91], [-1.0, -1.01])
    summary_path = next(root.glob("0_*")) / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["frames"] = 7  # a run stopped after 7 of 20 frames
    summary_path.write_text(json.dumps(summary))
    subprocess.run(
        [sys.executable, "-m", "uavvlc.report", str(root), "--no-trajectory"], check=True, capture_output=True
    )
    md = (root / "report.md").read_text()
    assert "incomplete (seed 0)" in md and "stopped early: 7 of 20 frames" in md
    assert "| scenario.motion=constant_acceleration | 1 (seed 1) |" in md
    assert "n=1: CI undefined" in md
