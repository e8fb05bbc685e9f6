"""Reference policies (SPEC 10) and the evaluation CLI: the heuristic beats random, obeys the
system's rules, is deterministic, flies both motion models; the CLI evaluates like training."""

import json
import sys

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import make_env, start_from
from uavvlc import evaluate as evaluate_cli
from uavvlc.config import ConfigError
from uavvlc.env.allocation import associate
from uavvlc.env.channel import channel_gain
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.evaluation.episodes import evaluate, make_policy
from uavvlc.learn.records.metrics import ENV_METRICS
from uavvlc.matching import greedy_match
from uavvlc.policies import HeuristicPolicy, RandomPolicy
from uavvlc.train import train

EVAL_SEED = 10_000  # held-out scenarios, as training evaluates


def compare(policy_factories, envs=8, frames=2, seed=EVAL_SEED, **scenario):
    """Whole-episode evaluations ([D14]) of short episodes (``frames`` frames) on the same scenarios."""
    env = make_env(envs, seed=seed, frames_per_episode=frames, **scenario)
    return [evaluate(factory(env), env, seed) for factory in policy_factories]


@pytest.mark.parametrize("scenario", [{}, {"num_uavs": 5, "num_users": 15}], ids=["F3_M9", "F5_M15"])
def test_heuristic_beats_random_in_reward_and_outage(scenario):
    random, heuristic = compare([RandomPolicy, HeuristicPolicy], **scenario)
    assert heuristic["reward"] > random["reward"] + 0.1
    # what it is built for: serve every user it can reach, each at least at R_min
    assert heuristic["outage"] < random["outage"]
    assert heuristic["served_users"] > random["served_users"]


def test_heuristic_beats_random_in_total_rate_when_rate_is_the_whole_reward():
    random, heuristic = compare([RandomPolicy, HeuristicPolicy], alpha=1.0)
    assert heuristic["total_rate_mbps"] > 1.5 * random["total_rate_mbps"]


def rollout(env, policy, steps, td=None):
    with torch.no_grad():
        return env.rollout(steps, policy, tensordict=td, auto_reset=td is None, break_when_any_done=False)


@pytest.mark.parametrize("motion", ["constant_acceleration", "constant_velocity"])
@pytest.mark.parametrize("comp", [True, False])
def test_heuristic_actions_shape_range_cap_and_field_of_view(motion, comp):
    env = make_env(6, seed=1, motion=motion, comp=comp, decisions_per_frame=5, num_uavs=4, num_users=14)
    cfg, policy = env.cfg, HeuristicPolicy(env)
    data = rollout(env, policy, 8)
    action = data["agents", "action"]
    assert action.shape == (6, 8, 4, 3 + 2 * 14)
    assert action.abs().max() <= 1.0 and torch.isfinite(action).all()
    # what the heuristic predicts from the state is what the env does
    gain = channel_gain(cfg.channel, data["state", "uav_position"], data["state", "user_position"])
    preference = action[..., 3 : 3 + cfg.num_users]
    predicted = associate(cfg, preference, gain)
    association = data["next", "info", "association"]
    assert torch.equal(predicted, association)
    assert torch.equal(gain, data["next", "info", "channel_gain"])
    # the J_K cap, the field of view, and preferences -1 for users out of view
    assert (association.sum(-1) <= cfg.max_users_per_uav).all()
    assert (gain[association] > 0).all()
    assert (preference[gain == 0] == -1.0).all()
    if not comp:
        assert (association.sum(-2) <= 1).all()
    # every user that some UAV with spare room can see is served
    room = association.sum(-1, keepdim=True) < cfg.max_users_per_uav
    reachable = ((gain > 0) & room).any(-2)
    assert association.any(-2)[reachable].all()


def test_greedy_match_respects_capacity_eligibility_and_is_maximal():
    generator = torch.Generator().manual_seed(0)
    score = torch.rand(64, 4, 11, generator=generator)
    eligible = torch.rand(64, 4, 11, generator=generator) < 0.5
    matched = greedy_match(score, eligible, capacity=2)
    assert (matched.sum(-1) <= 2).all() and (matched.sum(-2) <= 1).all()
    assert not (matched & ~eligible).any()
    unmatched = ~matched.any(-2, keepdim=True)
    room = matched.sum(-1, keepdim=True) < 2
    assert not (eligible & unmatched & room).any()  # no user left that a UAV with room could take


def test_heuristic_meets_a_binding_minimum_rate_on_every_served_user():
    env = make_env(16, seed=3, min_user_rate=2e6, user_mobility="static")
    td = env.reset()
    out = env.step(HeuristicPolicy(env)(td))["next"]
    served = out["info", "association"].any(-2)
    assert served.float().mean() > 0.5
    assert (out["info", "user_rate"][served] >= 2e6).all()
    # the power stays within what the env would have allowed anyway
    assert (out["info", "power"].sum(-1) <= env.cfg.max_uav_power * (1 + 1e-5)).all()


def test_heuristic_is_deterministic_and_leaves_the_global_generator_alone():
    runs = []
    for _ in range(2):
        env = make_env(4, seed=5, num_uavs=5, num_users=15)
        torch.manual_seed(123)
        runs.append(rollout(env, HeuristicPolicy(env), 6))
        runs.append(torch.rand(1))
    assert torch.equal(runs[0]["agents", "action"], runs[2]["agents", "action"])
    assert torch.equal(runs[0]["next", "agents", "reward"], runs[2]["next", "agents", "reward"])
    assert torch.equal(runs[1], runs[3])
    env = make_env(4, seed=5)
    td = env.reset()
    policy = HeuristicPolicy(env)
    assert torch.equal(policy(td.clone())["agents", "action"], policy(td.clone())["agents", "action"])


@pytest.mark.parametrize("motion", ["constant_acceleration", "constant_velocity", "constant_velocity_bounded"])
def test_heuristic_flies_to_its_user_and_brakes_without_overshoot(motion):
    # one static user at the centre; the UAV starts 12 m east, 5 m south and 15 m too high.
    # Two decisions per frame: the acceleration (velocity) is read only at the first of them.
    env = make_env(
        1,
        num_uavs=1,
        num_users=1,
        user_mobility="static",
        motion=motion,
        decisions_per_frame=2,
        slots_per_frame=10,
        slot_duration=0.01,
        frames_per_episode=100,
    )
    start = torch.tensor([[[37.0, 20.0, 20.0]]])
    td = start_from(env, uav_position=start, user_position=torch.tensor([[[25.0, 25.0, 0.0]]]))
    policy = HeuristicPolicy(env)
    track = rollout(env, policy, 140, td)["next", "state", "uav_position"][0, :, 0]
    # straight above, as low as covers the user with the coverage margin around it
    altitude = max(env.cfg.altitude_min, policy.coverage_margin / policy.tan_fov)
    target = torch.tensor([25.0, 25.0, altitude])
    assert (track[-1] - target).norm() < 0.05
    assert track[:, 0].min() > 25.0 - 0.05 and track[:, 1].max() < 25.0 + 0.05  # no overshoot
    assert track[:, 2].min() >= env.cfg.altitude_min
    outage = rollout(env, HeuristicPolicy(env), 1, td)["next", "info", "outage_fraction"]
    assert outage.item() == 0.0


def test_heuristic_moves_uavs_over_uncovered_users():
    env = make_env(
        8, seed=EVAL_SEED, motion="constant_velocity", decisions_per_frame=1, slots_per_frame=10, slot_duration=0.01
    )
    outage = rollout(env, HeuristicPolicy(env), 40)["next", "info", "outage_fraction"][..., 0]
    assert outage[:, -5:].mean() < 0.5 * outage[:, 0].mean()


def test_random_policy_is_uniform_seeded_and_owns_its_generator():
    env = make_env(64)
    torch.manual_seed(0)
    before = torch.get_rng_state()
    first = RandomPolicy(env, seed=3)(env.reset())["agents", "action"]
    assert torch.equal(torch.get_rng_state(), before)
    again = RandomPolicy(env, seed=3)(env.reset())["agents", "action"]
    other = RandomPolicy(env, seed=4)(env.reset())["agents", "action"]
    assert first.shape == (64, 3, 3 + 2 * 9)
    assert torch.equal(first, again) and not torch.equal(first, other)
    assert first.min() >= -1.0 and first.max() <= 1.0 and first.min() < -0.99 and first.max() > 0.99
    assert first.mean().abs() < 0.05


def test_make_policy_parses_the_three_forms_and_names_them_on_error(tmp_path):
    env = make_env(2)
    assert isinstance(make_policy("random", env), RandomPolicy)
    assert isinstance(make_policy("heuristic", env), HeuristicPolicy)
    for bad in ("greedy", "checkpoint:", "Heuristic"):
        with pytest.raises(ConfigError, match="allowed random, heuristic, ceiling, checkpoint:PATH"):
            make_policy(bad, env)
    with pytest.raises(ConfigError, match="no such checkpoint file"):
        make_policy(f"checkpoint:{tmp_path / 'missing.pt'}", env)


# --- the CLI -----------------------------------------------------------------------------------


def compose_evaluate(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="evaluate", overrides=list(overrides))


@pytest.mark.parametrize("policy", ["heuristic", "ceiling", "random"])
def test_cli_evaluates_reference_policies_like_training(tmp_path, policy):
    overrides = [f"policy={policy}", "envs=3", "scenario.frames_per_episode=2", "scenario.decisions_per_frame=5"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*overrides), tmp_path, overrides)
    saved = json.loads((tmp_path / "evaluation.json").read_text())
    assert saved == json.loads(json.dumps(result))
    for name in ENV_METRICS:  # episode and steady-state means with their spread over the scenarios
        assert {name, f"{name}_sd", f"steady_{name}", f"steady_{name}_sd"} <= set(saved["metrics"])
    assert saved["metrics"]["scenarios"] == 3 and saved["frames"] == 2 and saved["decisions_per_scenario"] == 10
    assert saved["policy"] == policy and saved["scenario_source"] == "config"
    env = make_env(3, decisions_per_frame=5, frames_per_episode=2)
    assert saved["metrics"] == evaluate(make_policy(policy, env, seed=EVAL_SEED), env, EVAL_SEED)


def test_cli_main_prints_a_table_and_writes_evaluation_json(tmp_path, monkeypatch, capsys):
    argv = [
        "uavvlc.evaluate",
        "policy=heuristic",
        "envs=2",
        "scenario.frames_per_episode=1",
        f"hydra.run.dir={tmp_path}",
    ]
    monkeypatch.setattr(sys, "argv", argv)
    evaluate_cli.main()
    printed = capsys.readouterr().out
    assert "| reward |" in printed and "| outage |" in printed
    assert json.loads((tmp_path / "evaluation.json").read_text())["envs"] == 2


def test_cli_rejects_an_unknown_policy(tmp_path):
    with pytest.raises(ConfigError, match="allowed random, heuristic, ceiling, checkpoint:PATH"):
        evaluate_cli.run_evaluation(compose_evaluate("policy=greedy"), tmp_path)


def test_cli_evaluates_a_checkpoint_as_training_did_in_the_checkpoints_scenario(tmp_path):
    trained = [
        "train.total_decisions=80",
        "train.num_envs=4",
        "train.init_random_decisions=40",
        "train.updates_per_decision=0.1",
        "train.batch_size=16",
        "train.buffer_size=200",
        "train.actor_hidden=[16]",
        "train.local_critic_hidden=[16]",
        "train.global_critic_hidden=[16]",
        "train.eval_envs=2",
        "train.final_eval_envs=2",
        "scenario.num_uavs=2",
        "scenario.num_users=4",
        "scenario.decisions_per_frame=5",
        "scenario.frames_per_episode=2",
        "scenario.alpha=0.6",
        "progress=false",
    ]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        summary = train(compose(config_name="config", overrides=trained), tmp_path / "run")
    spec = f"policy=checkpoint:{summary['checkpoint']}"
    same = [spec, "envs=2", f"seed={EVAL_SEED}"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*same), tmp_path / "eval", same)
    assert result["scenario_source"] == "checkpoint"
    assert (result["scenario"]["num_uavs"], result["scenario"]["alpha"]) == (2, 0.6)
    assert result["metrics"] == pytest.approx(summary["final_eval"], rel=1e-6)
    # the references of the training summary are the CLI's reference policies
    rand = ["policy=random", "envs=2", "scenario.num_uavs=2", "scenario.num_users=4"]
    rand += ["scenario.decisions_per_frame=5", "scenario.frames_per_episode=2", "scenario.alpha=0.6"]
    for name in ("random", "heuristic"):
        args = [f"policy={name}", *rand[1:]]
        reference = evaluate_cli.run_evaluation(compose_evaluate(*args), tmp_path / name, args)
        assert reference["metrics"] == pytest.approx(summary[f"{name}_policy_eval"], rel=1e-6)
    # overrides apply on top of the checkpoint's scenario; F and M must match its networks
    changed = [*same, "scenario.alpha=1.0"]
    result = evaluate_cli.run_evaluation(compose_evaluate(*changed), tmp_path / "eval2", changed)
    assert (result["scenario"]["num_uavs"], result["scenario"]["alpha"]) == (2, 1.0)
    wrong = [*same, "scenario.num_uavs=3"]
    with pytest.raises(ConfigError, match="trained for num_uavs=2, num_users=4"):
        evaluate_cli.run_evaluation(compose_evaluate(*wrong), tmp_path / "eval3", wrong)
