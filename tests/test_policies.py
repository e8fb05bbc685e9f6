"""The reference policies (``uavvlc/policies.py``, SPEC 10, [D17]): the heuristic beats random,
obeys the system's rules (the J_K cap, the field of view, a binding minimum rate, any minimum rate
the config accepts), is deterministic, flies both motion models to its user without overshoot;
random is uniform and owns its generator; the ceiling's commands and allocation by hand, it climbs
and holds over the centre with nobody in outage."""

import pytest
import torch

from helpers import EVAL_SEED, make_env, start_from
from uavvlc.config import ConfigError
from uavvlc.env.allocation import associate
from uavvlc.env.channel import channel_gain
from uavvlc.learn.evaluation.episodes import evaluate
from uavvlc.policies import CeilingPolicy, HeuristicPolicy, RandomPolicy, make_policy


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


@pytest.mark.parametrize("rate", [2e9, 1e12, 1e300])
def test_the_heuristic_meets_any_minimum_rate_the_config_accepts(rate):
    from uavvlc.config import ScenarioConfig
    from uavvlc.learn.evaluation.episodes import evaluate
    from uavvlc.policies import CeilingPolicy, HeuristicPolicy

    ScenarioConfig(min_user_rate=rate).validate()  # accepted
    env = make_env(2, min_user_rate=rate, frames_per_episode=2, decisions_per_frame=5)
    assert torch.isfinite(HeuristicPolicy(env).action(env.reset())).all()
    for policy in (HeuristicPolicy(env), CeilingPolicy(env)):
        metrics = evaluate(policy, env, 0)
        assert metrics["outage"] == 1.0  # nobody can get such a rate: everyone in outage, no NaN


def test_ceiling_commands_and_allocation_by_hand():
    env = make_env(2, num_uavs=2, num_users=3, user_mobility="static")
    uav = torch.tensor([[[10.0, 40.0, 30.0], [25.0, 25.0, 100.0]], [[70.0, 25.0, 5.0], [0.0, 0.0, 50.0]]])
    velocity = torch.tensor([[[1.0, -2.0, 0.0], [0.0, 0.0, 0.0]], [[-5.0, 0.0, 3.0], [2.0, 2.0, 0.0]]])
    td = start_from(env, uav_position=uav, uav_velocity=velocity)
    action = CeilingPolicy(env).action(td)
    # horizontal clip(0.2 (c - q) - 0.8 v, -1, 1), c = (25, 25); vertical +1
    expected_motion = torch.tensor(
        [
            [[min(1.0, 0.2 * 15 - 0.8), max(-1.0, 0.2 * -15 + 1.6), 1.0], [0.0, 0.0, 1.0]],
            [[max(-1.0, 0.2 * -45 + 4.0), 0.0, 1.0], [min(1.0, 5 - 1.6), min(1.0, 5 - 1.6), 1.0]],
        ]
    )
    torch.testing.assert_close(action[..., :3], expected_motion)
    assert expected_motion[0, 0, 0] == pytest.approx(1.0) and expected_motion[1, 0, 0] == pytest.approx(-1.0)
    # the allocation is the heuristic's for the same state
    torch.testing.assert_close(action[..., 3:], HeuristicPolicy(env).action(td)[..., 3:])


def test_ceiling_climbs_and_holds_over_the_centre_with_nobody_in_outage():
    env = make_env(2, num_uavs=2, num_users=3, decisions_per_frame=1, frames_per_episode=150)
    td = env.reset()
    policy = CeilingPolicy(env)
    with torch.no_grad():
        for _ in range(env.max_steps):
            td = env.step(policy(td))["next"]
    position = td["state", "uav_position"]
    assert torch.allclose(position[..., 2], torch.full_like(position[..., 2], env.cfg.altitude_max))
    horizontal = (position[..., :2] - torch.tensor([25.0, 25.0])).norm(dim=-1)
    assert horizontal.max() < 2.0  # 15 s of a PD pull (and 12 s of climb at most) from anywhere
    assert td["info", "outage_fraction"].max() == 0.0


def test_make_policy_knows_the_ceiling():
    env = make_env(1)
    assert isinstance(make_policy("ceiling", env), CeilingPolicy)
    with pytest.raises(ConfigError, match="ceiling"):
        make_policy("nope", env)
