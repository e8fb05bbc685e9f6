"""The frame's time scale (``scenario.decisions_per_frame``): the run's schedule counted in decisions,
so one decision a frame costs no more evaluations than ten."""

import pytest
from omegaconf import OmegaConf

from test_train import compose_run
from uavvlc.learn.compose import to_run_config
from uavvlc.train import train


def evaluation_frames(folder) -> list[int]:
    lines = (folder / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    frame, reward = header.index("frame"), header.index("eval/reward")
    return [int(row.split(",")[frame]) for row in lines[1:] if row.split(",")[reward]]


@pytest.mark.parametrize("per_frame", [10, 1])
def test_periodic_evaluations_come_every_eval_every_decisions_whatever_the_time_scale(tmp_path, per_frame):
    # 320 decisions of 4 scenarios: 8 frames at 10 decisions a frame, 80 at one; an evaluation at
    # 120 and 240 decisions in either, and the last frame's
    overrides = [f"scenario.decisions_per_frame={per_frame}", "train.total_decisions=320"]
    overrides += ["train.eval_every_decisions=120", "train.updates_per_decision=0.01"]
    train(compose_run(*overrides), tmp_path)
    frames_per_batch = 320 // (4 * per_frame)
    expected = [
        f for f in range(1, frames_per_batch + 1) if (f * 4 * per_frame) // 120 > ((f - 1) * 4 * per_frame) // 120
    ]
    assert evaluation_frames(tmp_path) == sorted({*expected, frames_per_batch})
    assert len(expected) == 2  # 120 and 240 decisions: as many evaluations at either time scale


def test_a_config_stored_with_frame_periods_is_read_in_decisions():
    """A checkpoint's or run folder's config from before the periods were counted in decisions."""
    node = OmegaConf.create(OmegaConf.to_container(OmegaConf.structured(to_run_config(compose_run()))))
    del node.train["eval_every_decisions"], node.train["checkpoint_every_decisions"]
    node.train["eval_every_frames"], node.train["checkpoint_every_frames"] = 25, 3
    run = to_run_config(node)
    per_frame = run.train.num_envs * run.scenario.decisions_per_frame  # 4 x 10 in the tests' tiny runs
    assert per_frame == 40
    assert (run.train.eval_every_decisions, run.train.checkpoint_every_decisions) == (1000, 120)
