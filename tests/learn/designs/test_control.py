"""Partial control [D15] (``uavvlc/learn/designs/control.py``): the agents choose the motion or the
allocation, the heuristic executes the rest for the same state; every algorithm trains and
evaluates under it, its checkpoint's actor choosing the agents' part."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import make_env
from runs import TINY_RUN
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.designs.env import with_control
from uavvlc.policies import HeuristicPolicy

register_configs()


@pytest.mark.parametrize(
    ("motion", "allocation", "agent_dim"), [("agents", "heuristic", 3), ("heuristic", "agents", 8)]
)
def test_partial_control_executes_the_heuristics_part_for_the_same_state(motion, allocation, agent_dim):
    cfg = dict(num_uavs=2, num_users=4, decisions_per_frame=2, frames_per_episode=2)
    split = ControlSplit(4, motion, allocation)
    controlled = with_control(make_env(3, seed=5, **cfg), split)
    plain = make_env(3, seed=5, **cfg)
    assert controlled.full_action_spec[controlled.action_key].shape == (3, 2, agent_dim)
    td, ref = controlled.reset(), plain.reset()
    heuristic = HeuristicPolicy(plain)
    for _ in range(3):  # across a frame start: the motion is read there
        agents = torch.rand(3, 2, agent_dim) * 2 - 1
        planned = heuristic.action(ref)
        torch.testing.assert_close(td[HEURISTIC_ACTION], planned)
        executed = (
            torch.cat([agents, planned[..., 3:]], -1)
            if motion == "agents"
            else torch.cat([planned[..., :3], agents], -1)
        )
        td = controlled.step(td.set(("agents", "action"), agents))["next"]
        ref = plain.step(ref.set(("agents", "action"), executed))["next"]
        for key in ("uav_position", "uav_velocity", "user_position"):
            torch.testing.assert_close(td["state", key], ref["state", key])
        torch.testing.assert_close(td["agents", "reward"], ref["agents", "reward"])
        assert torch.equal(td["info", "association"], ref["info", "association"])


CONTROL_RUNS = [
    (algo, control)
    for algo in ("modified", "modified_team", "maddpg", "dec_maddpg", "ddpg")
    for control in ("control.motion=heuristic", "control.allocation=heuristic")
]


QUICK_CONTROL_RUNS = {("modified", "control.motion=heuristic"), ("ddpg", "control.allocation=heuristic")}


@pytest.mark.parametrize(
    ("algo", "control"),
    [pytest.param(*run, marks=() if run in QUICK_CONTROL_RUNS else pytest.mark.slow) for run in CONTROL_RUNS],
)
def test_partial_control_trains_and_evaluates_for_every_algorithm(tmp_path, algo, control):
    from uavvlc.learn.evaluation.episodes import evaluate
    from uavvlc.train import train

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=[*TINY_RUN, f"algo={algo}", control, "scenario.num_users=4"])
    summary = train(cfg, tmp_path)
    assert {"final_eval", "heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval"} <= set(summary)
    # the checkpoint's actor chooses the agents' part, evaluated under the same control
    from uavvlc.learn.designs.env import make_env as run_env
    from uavvlc.learn.evaluation.trained import load_policy

    actor, run = load_policy(tmp_path / "checkpoints" / "final.pt")
    env = run_env(run, 2, seed=run.train.eval_seed)
    assert env.full_action_spec[env.action_key].shape[-1] == (3 if control.startswith("control.allocation") else 8)
    assert evaluate(actor, env, run.train.eval_seed) == summary["final_eval"]
