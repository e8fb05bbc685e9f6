"""Residual learning over a base controller (``uavvlc/learn/designs/residual.py``, ``design.residual``):
a zero residual flies the base exactly; the executed part is the base plus the scaled correction,
clipped; a target residual moves the heuristic's hover target, flown by its controller. (Its
safeguards in the algorithms: ``tests/learn/algorithms/test_base.py``, ``tests/learn/run/test_update.py``.)"""

import pytest
import torch

from runs import run_for
from uavvlc.env import UavVlcEnv
from uavvlc.learn.compose import register_configs
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.designs.residual import BASE_ACTION
from uavvlc.policies import ACTION, CeilingPolicy, HeuristicPolicy

register_configs()


def plain_env(run, batch=3, seed=5) -> UavVlcEnv:
    return UavVlcEnv(run.scenario, batch_size=batch, seed=seed)


def rewards(env, policy, steps=12) -> torch.Tensor:
    with torch.no_grad():
        return env.rollout(steps, policy=policy, break_when_any_done=False).get(("next", "agents", "reward"))


@pytest.mark.parametrize(
    "overrides,base",
    [
        (
            ["design.residual=heuristic", "design.residual_base_margin=5"],
            lambda env: HeuristicPolicy(env, coverage_margin=5.0),
        ),
        (["design.residual=ceiling"], CeilingPolicy),
        (["design.residual=heuristic", "design.residual_motion=target"], HeuristicPolicy),
    ],
    ids=["heuristic-5m", "ceiling", "heuristic-target"],
)
def test_a_zero_residual_flies_the_base_exactly(overrides, base):
    run = run_for(*overrides)
    env, plain = make_env(run, 3, seed=5), plain_env(run)

    def zero(td):
        return td.set(ACTION, torch.zeros(env.full_action_spec[ACTION].shape))

    torch.testing.assert_close(rewards(env, zero), rewards(plain, base(plain)), rtol=0, atol=0)


def test_the_executed_part_is_the_base_plus_the_scaled_correction_clipped():
    run = run_for("design.residual=heuristic", "design.residual_scale=0.5", "control.allocation=heuristic")
    env, plain = make_env(run, 3, seed=5), plain_env(run)
    heuristic = HeuristicPolicy(plain)
    td, td_plain = env.reset(), plain.reset()
    base = td.get(BASE_ACTION)  # the agents' part only: the motion
    assert base.shape[-1] == 3
    torch.testing.assert_close(base, heuristic.action(td_plain)[..., :3])
    obs = td.get(("agents", "observation"))
    torch.testing.assert_close(obs[..., -3:], base)  # observed
    correction = torch.linspace(-1, 1, 9).reshape(3, 1, 3).expand(3, run.scenario.num_uavs, 3).clone()
    nxt = env.step(td.set(ACTION, correction)).get("next")
    executed = heuristic.action(td_plain)
    executed[..., :3] = (base + 0.5 * correction).clamp(-1, 1)
    nxt_plain = plain.step(td_plain.set(ACTION, executed)).get("next")
    for key in (("agents", "reward"), ("state", "uav_position"), ("state", "uav_velocity")):
        torch.testing.assert_close(nxt.get(key), nxt_plain.get(key))


def test_a_target_residual_moves_the_heuristics_hover_target_flown_by_its_controller():
    run = run_for("design.residual=heuristic", "design.residual_motion=target", "design.residual_target_range=4")
    env, plain = make_env(run, 3, seed=5), plain_env(run)
    heuristic = HeuristicPolicy(plain)
    td, td_plain = env.reset(), plain.reset()
    correction = torch.linspace(-0.5, 0.5, 3 * run.scenario.num_uavs * run.scenario.action_dim)
    correction = correction.reshape(3, run.scenario.num_uavs, -1)
    nxt = env.step(td.set(ACTION, correction)).get("next")
    state = td_plain.get("state")
    target = heuristic.cluster_targets(state.get("uav_position"), state.get("user_position"))
    target = target + 4.0 * correction[..., :3]  # inside the disk and the altitude range here
    assert bool((target[..., 2] > run.scenario.altitude_min).all())
    executed = (heuristic.action(td_plain) + 0.3 * correction).clamp(-1, 1)
    executed[..., :3] = heuristic.fly_to(target, state.get("uav_position"), state.get("uav_velocity"))
    nxt_plain = plain.step(td_plain.set(ACTION, executed)).get("next")
    for key in (("agents", "reward"), ("state", "uav_position"), ("state", "uav_velocity")):
        torch.testing.assert_close(nxt.get(key), nxt_plain.get(key))
