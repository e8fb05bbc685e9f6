"""The paper's five algorithms (and the designs, partial control and the extensions over them) give
the numbers main's code gave before the algorithm seam (a580c9f, stored in tests/data/), bit for bit
on CPU: tiny runs, one thread, ``train.seeds=1``. A refactor of the loop, the loss or the layout that
changes any number fails here."""

import json
from pathlib import Path

import pytest
import torch

from runs import compose_run, rows
from uavvlc.train import train

STORED = json.loads((Path(__file__).parent / "data" / "single_runs_a580c9f.json").read_text())
SAME_MACHINE = (torch.__version__, torch.backends.cpu.get_cpu_capability()) == (
    STORED["torch"],
    STORED["cpu_capability"],
)
# the default suite runs the paper's five and the designs; the rest with -m slow
DEFAULT = ("modified", "modified_team", "maddpg", "dec_maddpg", "ddpg", "designs")


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the stored numbers were made
    yield
    torch.set_num_threads(threads)


CASES = [pytest.param(name, marks=() if name in DEFAULT else pytest.mark.slow, id=name) for name in STORED["cases"]]


@pytest.mark.skipif(not SAME_MACHINE, reason=f"stored with torch {STORED['torch']} on {STORED['cpu_capability']}")
@pytest.mark.parametrize("case", CASES)
def test_a_single_run_gives_the_stored_numbers(tmp_path, one_thread, case):
    summary = train(compose_run(*STORED["cases"][case], "seed=3", "train.seeds=1"), tmp_path)
    expected = STORED["runs"][case]
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert [name for name in header if name not in ("decisions_per_s", "updates_per_s")] == expected["header"]
    assert rows(tmp_path) == expected["rows"]
    assert summary["final_eval"] == expected["final_eval"]
    # and the run ends as every run does: its counts, its summary on disk, its final checkpoint
    assert (summary["frames"], summary["decisions"]) == (8, 320)
    assert summary["updates"] == 28  # 0.1 per decision from the frame that completes the 80 random ones: 7 x 4
    assert json.loads((tmp_path / "summary.json").read_text())["final_eval"] == summary["final_eval"]
    assert (tmp_path / "checkpoints" / "final.pt").is_file()
