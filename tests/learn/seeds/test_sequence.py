"""Several seeds of a run that is not batched (``uavvlc/learn/seeds/sequence.py``): its seeds' single
runs one after another, in the seed folders a batched run writes."""

from runs import compose_run, rows
from uavvlc.train import train


def test_seeds_of_an_algorithm_not_batched_run_one_after_another_as_single_runs(tmp_path):
    """``train.seeds=2`` of matd3 (TorchRL's TD3Loss draws from torch's one generator: it does not
    batch): two seed folders (as a batched run writes), seed 1's numbers its single run's."""
    short = ["train.total_decisions=160", "train.eval_every_decisions=80"]  # 4 frames
    summary = train(compose_run("algo=matd3", "seed=0", "train.seeds=2", *short), tmp_path / "seq")
    assert summary["seeds"] == [0, 1] and len(summary["runs"]) == 2
    assert (tmp_path / "seq" / "batch.json").is_file()
    single = train(compose_run("algo=matd3", "seed=1", *short), tmp_path / "single")
    assert rows(tmp_path / "seq" / "seed1") == rows(tmp_path / "single")
    assert summary["runs"][1]["final_eval"] == single["final_eval"]
