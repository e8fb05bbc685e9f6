"""``train.seeds``, a batched run (``uavvlc/learn/seeds/folders.py``): end to end, one single run's
folder per seed, read by the report, resumable per seed; each seed starts where its single run
starts, its rows follow that run's (the paper's family, SAC and PPO), and one seed is the single
run itself."""

import json

import pytest
import torch
import yaml
from omegaconf import OmegaConf

from runs import compose_run, rows
from uavvlc.learn.records import checkpoint
from uavvlc.report.sweep import read_sweep
from uavvlc.train import train

SEEDS = (3, 4)


@pytest.fixture(scope="module")
def batched(tmp_path_factory):
    """A batched run of seeds 3 and 4, and the single runs of those seeds."""
    root = tmp_path_factory.mktemp("seeds")
    summary = train(compose_run("seed=3", "train.seeds=2"), root / "batch")
    for seed in SEEDS:
        train(compose_run(f"seed={seed}"), root / f"single{seed}")
    return root, summary


def test_every_seed_has_a_single_runs_folder(batched):
    root, summary = batched
    assert json.loads((root / "batch" / "batch.json").read_text()) == {"seeds": [3, 4], "runs": ["seed3", "seed4"]}
    assert [run["frames"] for run in summary["runs"]] == [8, 8]
    for seed in SEEDS:
        folder = root / "batch" / f"seed{seed}"
        config = OmegaConf.load(folder / "config.yaml")
        assert config.seed == seed and config.train.seeds == 1
        single = root / f"single{seed}"
        assert (folder / "metrics.csv").read_text().splitlines()[0] == (
            single / "metrics.csv"
        ).read_text().splitlines()[0]
        saved = json.loads((folder / "summary.json").read_text())
        assert saved.keys() == json.loads((single / "summary.json").read_text()).keys()
        assert saved["checkpoint"] == str(folder / "checkpoints" / "final.pt")
        state = checkpoint.load(folder / "checkpoints" / "final.pt")
        expected = checkpoint.load(single / "checkpoints" / "final.pt")
        assert state.keys() == expected.keys() and state["config"] == expected["config"]
        for key, value in expected["loss"].items():
            assert state["loss"][key].shape == value.shape, key
    mean = sum(run["final_eval"]["steady_reward"] for run in summary["runs"]) / 2
    assert summary["final_eval"]["steady_reward"] == pytest.approx(mean)


def test_seeds_follow_their_single_runs(batched):
    """The same random streams: the random first frames agree with the single runs' to float
    rounding (the env's batched reductions round apart), and the references exactly."""
    root, _ = batched
    for seed in SEEDS:
        ours, theirs = rows(root / "batch" / f"seed{seed}"), rows(root / f"single{seed}")
        assert len(ours) == len(theirs) == 8
        assert [r[:3] for r in ours] == [r[:3] for r in theirs]  # frame, decisions, updates
        for mine, single in zip(ours[:2], theirs[:2], strict=True):  # before the first update
            assert [float(x) for x in mine if x] == pytest.approx([float(x) for x in single if x], rel=1e-4, abs=1e-5)
        got = json.loads((root / "batch" / f"seed{seed}" / "summary.json").read_text())
        expected = json.loads((root / f"single{seed}" / "summary.json").read_text())
        for name in ("heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval"):
            assert got[name] == expected[name], name


def test_the_report_reads_a_batched_run_as_a_seed_sweep(batched):
    root, _ = batched
    sweep = read_sweep(root / "batch")
    assert sorted(job.seed for job in sweep.jobs) == [3, 4]
    assert all(job.ok for job in sweep.jobs)
    overrides = (
        yaml.safe_load((root / "batch" / "seed4" / ".hydra" / "overrides.yaml").read_text())
        if (root / "batch" / "seed4" / ".hydra" / "overrides.yaml").exists()
        else None
    )
    assert overrides is None or "seed=4" in overrides


def test_a_seeds_checkpoint_resumes_as_a_single_run(tmp_path):
    train(compose_run("seed=3", "train.seeds=2"), tmp_path / "batch", stop_after_frames=4)
    folder = tmp_path / "batch" / "seed4"
    last = folder / "checkpoints" / "last.pt"
    assert checkpoint.load(last)["progress"]["frame"] == 4
    resumed = train(compose_run(f"resume={last}", "seed=4"), folder)  # (a programmatic call compares every key)
    assert resumed["frames"] == 8 and len(rows(folder)) == 8


def test_one_seed_is_the_single_run(tmp_path):
    train(compose_run("seed=3", "train.seeds=1"), tmp_path / "one")
    train(compose_run("seed=3"), tmp_path / "plain")
    assert rows(tmp_path / "one") == rows(tmp_path / "plain")
    assert not (tmp_path / "one" / "batch.json").exists()
    loaded = [checkpoint.load(tmp_path / d / "checkpoints" / "final.pt")["loss"] for d in ("one", "plain")]
    assert all(torch.equal(loaded[0][key], loaded[1][key]) for key in loaded[0])


def test_a_batch_starts_each_seed_where_its_single_run_starts(tmp_path):
    """Seed k's initial weights, and its stream, are those its single run has after setting up."""
    from uavvlc.learn.compose import to_run_config
    from uavvlc.learn.networks.seed_state import seed_loss_state
    from uavvlc.learn.run.experiment import Experiment
    from uavvlc.learn.seeds.folders import seed_runs

    runs = seed_runs(to_run_config(compose_run("seed=3", "train.seeds=2")))
    batch = Experiment.of_seeds(runs, [tmp_path / "batch" / f"seed{run.seed}" for run in runs])
    for k, run in enumerate(runs):
        single = Experiment(run, tmp_path / f"single{run.seed}")
        assert torch.equal(batch.algorithm.streams.generators[k].get_state(), torch.get_rng_state())
        state = seed_loss_state(batch.algorithm.loss.state_dict(), batch.algorithm.loss_template, 2, k)
        for key, value in single.algorithm.loss.state_dict().items():
            assert torch.equal(state[key], value), key


@pytest.mark.parametrize(
    "algo",
    [["algo=masac"], ["algo=mappo", "algo.rollout_frames=2", "algo.minibatch_size=40", "algo.epochs=2"]],
    ids=["masac", "mappo"],
)
def test_sac_and_ppo_batch_their_seeds_each_as_its_single_run(tmp_path, algo):
    """The SAC and PPO families batch their seeds (one process, networks stacked): every seed's
    rows follow its single run's (the same counts; the numbers to the float rounding of the env's
    batched reductions, which a few updates carry on)."""
    short = ["train.total_decisions=160", "train.eval_every_decisions=80"]  # 4 frames
    summary = train(compose_run(*algo, "seed=3", "train.seeds=2", *short), tmp_path / "batch")
    assert not (tmp_path / "batch" / "seed3" / "error.txt").exists() and summary["seeds"] == [3, 4]
    for seed in SEEDS:
        single = train(compose_run(*algo, f"seed={seed}", *short), tmp_path / f"single{seed}")
        ours, theirs = rows(tmp_path / "batch" / f"seed{seed}"), rows(tmp_path / f"single{seed}")
        assert [r[:3] for r in ours] == [r[:3] for r in theirs]  # frame, decisions, updates
        for mine, own in zip(ours, theirs, strict=True):
            assert [float(x) for x in mine if x] == pytest.approx([float(x) for x in own if x], rel=1e-3, abs=1e-4)
        got = summary["runs"][SEEDS.index(seed)]["final_eval"]
        assert got == pytest.approx(single["final_eval"], rel=1e-3, abs=1e-4)
