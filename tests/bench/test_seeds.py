"""``python -m uavvlc.bench seeds`` (``uavvlc/bench/seeds.py``): each N timed batched and separately."""

import sys

from uavvlc.bench import seeds as bench_seeds
from uavvlc.bench.__main__ import main


def test_bench_seeds_times_each_n_batched_and_separately(monkeypatch, capsys, tmp_path):
    """The table of ``bench seeds`` with a stand-in for the trainer (each run a bare process)."""
    commands = []
    monkeypatch.setattr(bench_seeds, "TRAIN", [sys.executable, "-c", "pass"])
    original = bench_seeds.run_command
    monkeypatch.setattr(bench_seeds, "run_command", lambda *a: commands.append(a) or original(*a))
    main(["seeds", "--seeds", "1,3", "--out", str(tmp_path)])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and "seeds N" not in line]
    assert [row.split("|")[1].strip() for row in rows] == ["1", "3"]
    assert [c[0][-1] for c in commands] == ["train.seeds=1", "seed=0", "train.seeds=3", "seed=0", "seed=1", "seed=2"]
