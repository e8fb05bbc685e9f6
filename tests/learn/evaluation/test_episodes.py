"""How every policy is judged (``uavvlc/learn/evaluation/episodes.py``, SPEC 9, [D14]): ``make_policy``
parses the policy forms and names them on error; the steady state is the last tenth of an
episode's frames."""

import pytest
import torch

from helpers import make_env
from uavvlc.config import ConfigError
from uavvlc.learn.evaluation.episodes import make_policy
from uavvlc.policies import HeuristicPolicy, RandomPolicy


def test_make_policy_parses_the_three_forms_and_names_them_on_error(tmp_path):
    env = make_env(2)
    assert isinstance(make_policy("random", env), RandomPolicy)
    assert isinstance(make_policy("heuristic", env), HeuristicPolicy)
    for bad in ("greedy", "checkpoint:", "Heuristic"):
        with pytest.raises(ConfigError, match="allowed random, heuristic, ceiling, checkpoint:PATH"):
            make_policy(bad, env)
    with pytest.raises(ConfigError, match="no such checkpoint file"):
        make_policy(f"checkpoint:{tmp_path / 'missing.pt'}", env)


def test_the_steady_state_is_the_last_tenth_of_an_episodes_frames():
    from uavvlc.learn.evaluation.episodes import summarize_episodes

    # 20 frames of 2 decisions, 3 scenarios: the steady state is frames 19 and 20 (steps 36 to 39)
    frames, per_frame, scenarios = 20, 2, 3
    step = torch.arange(frames * per_frame, dtype=torch.float64)
    values = step.unsqueeze(1) + torch.tensor([0.0, 10.0, 20.0], dtype=torch.float64)  # [steps, B]
    out = summarize_episodes({"reward": values}, per_frame, frames)
    assert out["steady_reward"] == pytest.approx(37.5 + 10.0)  # mean of steps 36..39, over the scenarios
    assert out["steady_reward_sd"] == pytest.approx(10.0)
    assert out["reward"] == pytest.approx(19.5 + 10.0) and out["scenarios"] == scenarios
