"""Tiny training runs shared by the tests: what they compose to, their metrics rows, the command
line run in this process, the run folders Hydra starts, and the algorithms and loops built from them.

``TINY`` (32-unit layers) is the runs of most tests; ``TINY_16`` is the same run with 16-unit layers,
the runs of the reliability checks (smaller checkpoints; :func:`wider` is wider than their actor)."""

import sys

import pytest
import torch
from hydra import compose, initialize_config_dir

from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.run.loops import make_loop
from uavvlc.train import train

# a few hundred decisions: 4 scenarios x 10 decisions per frame x 8 frames
TINY = [
    "train.total_decisions=320",
    "train.num_envs=4",
    "train.init_random_decisions=80",
    "train.updates_per_decision=0.1",
    "train.batch_size=32",
    "train.buffer_size=1000",
    "train.actor_hidden=[32]",
    "train.local_critic_hidden=[32]",
    "train.global_critic_hidden=[32]",
    "train.eval_every_decisions=160",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "train.checkpoint_every_decisions=160",
    "scenario.frames_per_episode=5",
    "progress=false",
]


TIMING = ("decisions_per_s", "updates_per_s")


def compose_run(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="config", overrides=[*TINY, *overrides])


def rows(folder):
    lines = (folder / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in TIMING]
    return [[line.split(",")[i] for i in keep] for line in lines[1:]]


def resumes_exactly(folder, *overrides, frames: int = 3) -> tuple[dict, dict]:
    """A tiny run, the same stopped after ``frames`` frames and resumed from its ``last.pt``: the
    resumed run's rows and final evaluation are the uninterrupted one's (asserted); both summaries."""
    full = train(compose_run(*overrides), folder / "full")
    train(compose_run(*overrides), folder / "part", stop_after_frames=frames)
    last = folder / "part" / "checkpoints" / "last.pt"
    resumed = train(compose_run(f"resume={last}", *overrides), folder / "resumed")
    assert rows(folder / "resumed") == rows(folder / "full")
    assert resumed["final_eval"] == full["final_eval"]
    return full, resumed


# TINY with 16-unit layers: the runs of the reliability checks
TINY_16 = [item.replace("=[32]", "=[16]") for item in TINY]


QUICK = [*TINY_16, "train.evaluation_worker=false"]  # no worker process to start: faster


def compose_run_16(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="config", overrides=[*TINY_16, *overrides])


def stopped_run(folder, *overrides):
    """A run stopped after 4 of its 8 frames: its last.pt."""
    train(compose_run_16(*overrides), folder, stop_after_frames=4, overrides=[*TINY_16, *overrides])
    return folder / "checkpoints" / "last.pt"


def run_cli(module, monkeypatch, *argv):
    """``python -m uavvlc.<module> argv`` in this process (Hydra's own main): its exit status or message."""
    import importlib

    monkeypatch.setattr(sys, "argv", [f"uavvlc.{module}", *argv])
    with pytest.raises(SystemExit) as exited:
        importlib.import_module(f"uavvlc.{module}").main()
    return exited.value.code


# round 2 (issue 20): every end leaves a summary or nothing new, every bad input one line
HYDRA_TEXTS = {"config.yaml": "seed: 0\n", "hydra.yaml": "hydra: {}\n", "overrides.yaml": "- algo=maddpg\n"}


def hydra_run_folder(folder):
    """A run folder as Hydra starts it: ``.hydra/*.yaml`` (HYDRA_TEXTS) and the job's log."""
    (folder / ".hydra").mkdir(parents=True)
    for name, text in HYDRA_TEXTS.items():
        (folder / ".hydra" / name).write_text(text)
    (folder / "train.log").write_text("")
    return folder / ".hydra"


def hydra_files(hydra_dir):
    return {name: (hydra_dir / name).read_text() for name in HYDRA_TEXTS}


def wider(config: dict) -> dict:
    """A checkpoint's config whose actor is wider than its weights."""
    return config | {"train": config["train"] | {"actor_hidden": [32]}}


TINY_RUN = [
    "train.total_decisions=160",
    "train.num_envs=2",
    "train.init_random_decisions=40",
    "train.updates_per_decision=0.1",
    "train.batch_size=16",
    "train.buffer_size=400",
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "train.eval_every_decisions=80",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "scenario.frames_per_episode=4",
    "progress=false",
]


DEMOS = ["design.demonstrations=40", "design.demonstration_noise=0"]


def run_for(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return to_run_config(compose(config_name="config", overrides=[*TINY, *overrides]))


# PPO within TINY's 8 frames: a round every 2 frames (4 scenarios x 10 decisions x 2 = 80 decisions)
PPO_TINY = ["algo.rollout_frames=2", "algo.minibatch_size=40", "algo.epochs=2"]


NEW = {"masac": [], "isac": [], "mappo": PPO_TINY, "ippo": PPO_TINY}


def algorithm_for(*overrides, batch: int = 4):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        run = to_run_config(compose(config_name="config", overrides=[*TINY, *overrides]))
    env = make_env(run, batch, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env, run


def loop_for(*overrides):
    """An algorithm and the training loop that trains it (its data and updates)."""
    algorithm, env, run = algorithm_for(*overrides)
    return make_loop(algorithm, env), algorithm, env, run


def collected(algorithm, env, steps: int = 5):
    """``[B, steps]`` transitions collected by the algorithm's collection policy, per-agent dones added."""
    with torch.no_grad():
        data = env.rollout(steps, policy=algorithm.collection_policy(), break_when_any_done=False)
    return AgentDone.from_env(env)(data)


def ends_beside_the_references(summary: dict, folder, loss_column: str) -> None:
    """A run that trained, its final evaluation beside the heuristic's, the ceiling's and random's."""
    assert summary["updates"] > 0 and (folder / "checkpoints" / "final.pt").is_file()
    for name in ("final_eval", "heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval"):
        assert -3.0 < summary[name]["steady_reward"] < 1.0, name
    assert loss_column in (folder / "metrics.csv").read_text().splitlines()[0].split(",")


LOSS_COLUMN = {"sac": "train/loss_qvalue", "ppo": "train/loss_objective"}


def algorithm_env(*overrides):
    from uavvlc.learn.algorithms import make_algorithm

    run = run_for(*overrides)
    env = make_env(run, 4, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env


def loop_algorithm_env(*overrides):
    from uavvlc.learn.run.loops import make_loop

    algorithm, env = algorithm_env(*overrides)
    return make_loop(algorithm, env), algorithm, env
