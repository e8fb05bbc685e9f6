"""Jump-start (``uavvlc/learn/designs/jump_start.py``, ``design.jump_start``): the guide flies each
training episode's first frames, its share shrinking stage by stage while the combined policy's
episode reward holds; a jump-started run resumes to the numbers of an uninterrupted one."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from runs import TINY, compose_run, rows
from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.demonstrations import Demonstrator
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.designs.jump_start import JumpStart
from uavvlc.learn.records import checkpoint
from uavvlc.policies import ACTION
from uavvlc.train import train

register_configs()


def jump_start_for(*overrides, seeds: int = 1):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        run = to_run_config(compose(config_name="config", overrides=[*TINY, "design.jump_start=true", *overrides]))
    env = make_env(run, 4 * seeds, seed=0 if seeds == 1 else list(range(seeds)))
    algorithm = make_algorithm(run, env, anneal_frames=1, seeds=None if seeds == 1 else list(range(seeds)))
    return JumpStart(algorithm.collection_policy(), env, algorithm.split, run.design, seeds), env, run


def test_the_guides_share_shrinks_in_equal_stages_from_the_whole_episode_to_none():
    jump, _, run = jump_start_for("design.jump_start_stages=5")  # TINY: 5 frames an episode
    assert [jump.guide_frames(stage) for stage in range(6)] == [5, 4, 3, 2, 1, 0]


def test_a_stage_advances_only_while_the_episode_reward_holds():
    jump, _, _ = jump_start_for("design.jump_start_tolerance=0.1", seeds=2)
    jump.episode_done([0.5, 0.2])  # the all-guide episodes: the references
    assert jump.stage == [0, 0]
    jump.episode_done([0.45, 0.0])  # seed 0 within 0.1 of its reference, seed 1 not
    assert jump.stage == [1, 0]
    jump.episode_done([0.39, 0.15])
    assert jump.stage == [1, 1]


@pytest.mark.parametrize("control", ["agents", "heuristic"], ids=["full", "heuristic-allocation"])
def test_the_guide_acts_for_the_first_frames_and_the_learner_after(control):
    jump, env, run = jump_start_for(f"control.allocation={control}", seeds=2)
    jump.stage = [0, 3]  # seed 0: the guide the whole episode; seed 1: its first 2 of 5 frames
    guide = Demonstrator(env, jump.guide.split, run.design)
    frame_steps = run.scenario.decisions_per_frame
    with torch.no_grad():
        data = env.rollout(5 * frame_steps, policy=jump, break_when_any_done=False)  # one episode
    action = data.get(ACTION)
    for step in (0, 2 * frame_steps - 1, 2 * frame_steps, 5 * frame_steps - 1):
        td = data[:, step]
        expected = guide.action(td).to(action.dtype)
        torch.testing.assert_close(action[:4, step], expected[:4])  # seed 0: guided throughout
        if step < 2 * frame_steps:
            torch.testing.assert_close(action[4:, step], expected[4:])
        else:
            assert not torch.allclose(action[4:, step], expected[4:])  # the learner (with noise)


def test_a_jump_started_run_resumes_to_the_numbers_of_an_uninterrupted_one(tmp_path):
    # episodes of 2 frames: the first sets the reference, each after it holds (a tolerance of 10)
    extra = ["design.jump_start=true", "design.jump_start_tolerance=10", "design.jump_start_stages=2"]
    extra.append("scenario.frames_per_episode=2")
    full = train(compose_run(*extra), tmp_path / "full")
    header = (tmp_path / "full" / "metrics.csv").read_text().splitlines()[0].split(",")
    column = [name for name in header if name not in ("decisions_per_s", "updates_per_s")].index("jump_start_frames")
    frames = [int(float(row[column])) for row in rows(tmp_path / "full")]
    assert frames == [2, 2, 2, 2, 1, 1, 0, 0]  # stage 1 after the second episode, 2 after the third
    train(compose_run(*extra), tmp_path / "part", stop_after_frames=3)
    last = tmp_path / "part" / "checkpoints" / "last.pt"
    saved = checkpoint.load(last)["jump_start"]
    assert saved["stage"] == [0] and saved["reference"][0] is not None
    resumed = train(compose_run(f"resume={last}", *extra), tmp_path / "resumed")
    assert rows(tmp_path / "resumed") == rows(tmp_path / "full")
    assert resumed["final_eval"] == full["final_eval"]
