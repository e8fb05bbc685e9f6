"""From a composed config or a checkpoint's to a checked RunConfig (``uavvlc/learn/compose/run_config.py``):
a resume continues under its checkpoint's config and refuses overrides that change numbers (a
display setting or the evaluation worker may change), and a config stored with frame periods is
read in decisions."""

import pytest
from omegaconf import OmegaConf

from runs import compose_run, compose_run_16, stopped_run
from uavvlc.config import ConfigError
from uavvlc.learn.compose import resume_config, to_run_config
from uavvlc.train import train


def test_resume_takes_the_checkpoints_config_and_refuses_result_changing_overrides(tmp_path):
    last = stopped_run(tmp_path / "part", "scenario.alpha=0.6", "algo=maddpg")
    # the command line names only the checkpoint (and a display setting): the run is the checkpoint's
    summary = train(
        compose_run_16(f"resume={last}"), tmp_path / "resumed", overrides=[f"resume={last}", "progress=false"]
    )
    saved = (tmp_path / "resumed" / "config.yaml").read_text()
    assert "alpha: 0.6" in saved and "name: maddpg" in saved and summary["frames"] == 8
    for changed, key in (("scenario.alpha=0.2", "scenario.alpha"), ("algo=ddpg", "algo.name"), ("seed=5", "seed")):
        with pytest.raises(ConfigError, match=rf"{key}: checkpoint .*, now"):
            train(
                compose_run_16(f"resume={last}", changed), tmp_path / "refused", overrides=[f"resume={last}", changed]
            )
    assert not (tmp_path / "refused").exists()  # nothing written before the checkpoint matched
    allowed = [f"resume={last}", "train.threads=1", "logger.project=other"]
    train(compose_run_16(*allowed), tmp_path / "allowed", overrides=allowed)


def test_a_resume_may_switch_the_worker():
    def run(*overrides):
        return to_run_config(compose_run(*overrides))

    off = ["train.evaluation_worker=false"]
    assert resume_config(run(), run(*off), off).train.evaluation_worker is False
    assert resume_config(run(*off), run(), None).train.evaluation_worker is True


def test_a_config_stored_with_frame_periods_is_read_in_decisions():
    """A checkpoint's or run folder's config from before the periods were counted in decisions."""
    node = OmegaConf.create(OmegaConf.to_container(OmegaConf.structured(to_run_config(compose_run()))))
    del node.train["eval_every_decisions"], node.train["checkpoint_every_decisions"]
    node.train["eval_every_frames"], node.train["checkpoint_every_frames"] = 25, 3
    run = to_run_config(node)
    per_frame = run.train.num_envs * run.scenario.decisions_per_frame  # 4 x 10 in the tests' tiny runs
    assert per_frame == 40
    assert (run.train.eval_every_decisions, run.train.checkpoint_every_decisions) == (1000, 120)
