"""``train.seeds=1`` (the default) gives today's single run, bit for bit on CPU: tiny runs against
the numbers main's code gave before seeds were batched (d4f991a, stored in tests/data/)."""

import json
from pathlib import Path

import pytest
import torch

from test_train import RESUMED_DESIGNS, compose_run, rows
from uavvlc.train import train

STORED = json.loads((Path(__file__).parent / "data" / "single_runs_d4f991a.json").read_text())
CASES = {"modified": ["algo=modified"], "ddpg": ["algo=ddpg"], "designs": RESUMED_DESIGNS["designs"]}
SAME_MACHINE = (torch.__version__, torch.backends.cpu.get_cpu_capability()) == (
    STORED["torch"],
    STORED["cpu_capability"],
)


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the stored numbers were made
    yield
    torch.set_num_threads(threads)


@pytest.mark.skipif(not SAME_MACHINE, reason=f"stored with torch {STORED['torch']} on {STORED['cpu_capability']}")
@pytest.mark.parametrize("case", list(CASES))
def test_one_seed_gives_the_numbers_of_main(tmp_path, one_thread, case):
    summary = train(compose_run(*CASES[case], "seed=3", "train.seeds=1"), tmp_path)
    expected = STORED["runs"][case]
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert [name for name in header if name not in ("decisions_per_s", "updates_per_s")] == expected["header"]
    assert rows(tmp_path) == expected["rows"]
    assert summary["final_eval"] == expected["final_eval"]
