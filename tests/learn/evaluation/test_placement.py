"""The placement bound (``uavvlc/learn/evaluation/placement.py``, SPEC 8c): a placement's score is
the env's reward of hovering there with the heuristic's allocation, the search finds at least its
starts and, for one user, what a brute force over the altitude straight above it finds, and
``python -m uavvlc.evaluate bound=true`` reports it (refusing a search too small to run)."""

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.env.actions import layout_of
from uavvlc.evaluate import format_table, run_evaluation
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.evaluation.placement import BoundSearch, HoverScore, best_hover, placement_bound
from uavvlc.policies import HeuristicPolicy

SMALL = {"frames_per_episode": 5, "decisions_per_frame": 2}


def one_user_state(uav=(40.0, 10.0, 50.0), user=(25.0, 25.0, 0.0)):
    env = UavVlcEnv({**SMALL, "num_uavs": 1, "num_users": 1, "max_users_per_uav": 1}, batch_size=1, seed=0)
    state = env.reset().get("state").clone()
    state["uav_position"] = torch.tensor([[uav]])
    state["user_position"] = torch.tensor([[user]])
    return env.cfg, state


def test_a_placements_score_is_the_envs_reward_of_hovering_there_with_the_heuristics_allocation():
    cfg, state = one_user_state()
    placement = torch.tensor([[[[27.0, 24.0, 12.0]]]])
    score = HoverScore(cfg, 1, 1)(state, placement)
    env = UavVlcEnv({**cfg.to_dict(), "user_mobility": "static"}, batch_size=1, seed=0)
    start = state.clone()
    start["uav_position"] = placement[0, 0].unsqueeze(0)
    start["user_velocity"] = torch.zeros_like(start["user_velocity"])
    td = env.reset(TensorDict({"state": start}, [1]), set_state=True)
    preference, power = HeuristicPolicy(env).allocation(td["state", "uav_position"], td["state", "user_position"])
    td.set(("agents", "action"), layout_of(cfg).compose(torch.zeros(1, 1, 3), preference, power))
    expected = env.step(td).get(("next", "agents", "reward")).mean()
    assert float(score[0, 0]) == pytest.approx(float(expected), rel=1e-6) and float(expected) > 0.2


def test_the_search_finds_at_least_its_starts_and_a_brute_force_over_the_altitude_above_one_user():
    """From the heuristic's targets and the UAV's own position (far off), as the bound starts it."""
    cfg, state = one_user_state()
    score = HoverScore(cfg, 1, 64)
    starts = [score.heuristic.cluster_targets(state["uav_position"], state["user_position"]), state["uav_position"]]
    found = best_hover(score, state, starts, BoundSearch(64, 8), torch.Generator().manual_seed(0))
    for start in starts:
        assert float(found[0]) >= float(HoverScore(cfg, 1, 1)(state, start.unsqueeze(1))[0, 0])
    altitudes = torch.linspace(cfg.altitude_min, 40.0, 64, dtype=torch.float64)
    above = torch.stack([torch.full_like(altitudes, 25.0), torch.full_like(altitudes, 25.0), altitudes], -1)
    brute = HoverScore(cfg, 1, 64)(state, above.view(1, 64, 1, 3)).max()
    assert float(found[0]) >= float(brute) - 0.01  # the grid's best, within a search's tolerance


def test_the_bound_of_the_heuristic_holds_its_parts_in_order():
    cfg = ScenarioConfig(**SMALL)
    env = UavVlcEnv(cfg, batch_size=3, seed=10000)
    out = placement_bound(HeuristicPolicy(env), env, cfg, 10000, BoundSearch(16, 3))
    assert out["instants"] == 1 and out["scenarios"] == 3
    assert out["best_hover"]["mean"] >= out["hover_at_heuristic_targets"]["mean"]
    diff = out["best_hover"]["mean"] - out["policy_at_instants"]["mean"]
    assert out["best_hover_minus_policy"]["mean"] == pytest.approx(diff)


def compose_evaluate(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=list(overrides))


def test_evaluate_bound_true_reports_the_bound_and_a_too_small_search_is_refused(tmp_path):
    small = [f"scenario.{k}={v}" for k, v in SMALL.items()]
    cfg = compose_evaluate("policy=heuristic", "envs=2", "bound=true", "bound_candidates=8", "bound_rounds=2", *small)
    result = run_evaluation(cfg, tmp_path)
    bound = result["placement_bound"]
    assert bound["candidates"] == 8 and bound["rounds"] == 2 and bound["scenarios"] == 2
    assert "the best hover placement found (8 x 2 search)" in format_table(result)
    with pytest.raises(ConfigError, match="bound_candidates=1: allowed an integer >= 2"):
        run_evaluation(compose_evaluate("bound=true", "bound_candidates=1", *small), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
