"""Residual learning over a base controller (``design.residual``): the transform, and the
safeguards of residual learning in the algorithms (the actors' last layer scaled at the start,
critic burn-in, an action penalty)."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from test_train import TINY, compose_run
from uavvlc.config import ConfigError
from uavvlc.env import UavVlcEnv
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.designs.residual import BASE_ACTION
from uavvlc.policies import ACTION, CeilingPolicy, HeuristicPolicy
from uavvlc.train import train

register_configs()


def run_for(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return to_run_config(compose(config_name="config", overrides=[*TINY, *overrides]))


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


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["design.residual=ceiling", "design.residual_motion=target"], "design.residual_motion"),
        (
            ["design.residual=heuristic", "design.residual_motion=target", "control.motion=heuristic"],
            "design.residual_motion",
        ),
        (["design.residual=heuristic", "design.residual_motion=waypoint"], "design.residual_motion"),
        (["design.residual=heuristic", "design.waypoint=users"], "design.residual"),
        (["design.residual=ceiling", "design.residual_base_margin=5"], "design.residual_base_margin"),
        (["design.residual=base"], "design.residual"),
        (["design.residual=heuristic", "design.residual_scale=0"], "design.residual_scale"),
        (["algo=mappo", "design.critic_burn_in=10", "algo.rollout_frames=2"], "design.critic_burn_in"),
    ],
)
def test_bad_residual_settings_are_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)


# -- the safeguards in the algorithms -------------------------------------------------------------
def algorithm_for(*overrides):
    from uavvlc.learn.algorithms import make_algorithm

    run = run_for(*overrides)
    env = make_env(run, 4, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env


def deterministic_actions(algorithm, env) -> torch.Tensor:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return algorithm.actor(env.reset()).get(ACTION)


@pytest.mark.parametrize("algo", ["modified", "ddpg", "masac", "mappo"])
def test_a_residual_starts_near_zero_and_the_plain_design_does_not(algo):
    extra = ["algo.rollout_frames=2"] if algo == "mappo" else []
    residual, env = algorithm_for(f"algo={algo}", "design.residual=heuristic", *extra)
    plain, plain_env_ = algorithm_for(f"algo={algo}", *extra)
    assert deterministic_actions(residual, env).abs().max() < 0.05
    assert deterministic_actions(plain, plain_env_).abs().max() > 0.2


def collected(algorithm, env, steps=5):
    from uavvlc.learn.designs.agent_done import AgentDone

    with torch.no_grad():
        data = env.rollout(steps, policy=algorithm.collection_policy(), break_when_any_done=False)
    return AgentDone.from_env(env)(data)


def weights(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def changed(before, module) -> bool:
    return any(not torch.equal(a, b) for a, b in zip(before, module.parameters(), strict=True))


def loop_for(*overrides):
    from uavvlc.learn.run.loops import make_loop

    algorithm, env = algorithm_for(*overrides)
    return make_loop(algorithm, env), algorithm, env


def test_ddpg_trains_its_critics_alone_for_the_burn_in_then_its_actors():
    loop, algorithm, env = loop_for("algo=dec_maddpg", "design.critic_burn_in=3")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    actor, critic, target = (
        weights(loss.nets["actor"]),
        weights(loss.nets["local_critic"]),
        weights(loss.target_nets["local_critic"]),
    )
    loop.update(3)
    assert not changed(actor, loss.nets["actor"])  # frozen
    assert changed(critic, loss.nets["local_critic"]) and changed(target, loss.target_nets["local_critic"])
    loop.update(1)
    assert changed(actor, loss.nets["actor"])


def test_sac_trains_its_critics_alone_for_the_burn_in_then_its_actor_and_temperature():
    loop, algorithm, env = loop_for("algo=isac", "design.critic_burn_in=3", "design.action_penalty=0.5")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    actor, alpha, critic = weights(loss.actor_network), loss.log_alpha.detach().clone(), weights(loss.qvalue_network)
    out, _ = loop.update(3)
    assert not changed(actor, loss.actor_network) and torch.equal(loss.log_alpha.detach(), alpha)  # the penalty too
    assert changed(critic, loss.qvalue_network) and "loss_action" not in out.keys()
    loop.update(1)
    assert changed(actor, loss.actor_network)


@pytest.mark.parametrize("algo", ["dec_maddpg", "isac", "ippo"])
def test_the_loop_adds_lambda_times_the_mean_squared_deterministic_action_to_the_policys_step(algo, monkeypatch):
    """Every family's policy step sums its own terms and ``lambda mean ||a||^2`` of the actor's
    deterministic action (residual learning's safeguard, the loop's, not the family's)."""
    from uavvlc.learn.run.update import StageOptimizer, Updater

    extra = ["algo.rollout_frames=2", "algo.minibatch_size=20"] if algo == "ippo" else []
    delay = ["algo.policy_delay=1"] if algo == "dec_maddpg" else []
    algorithm, env = algorithm_for(f"algo={algo}", "design.action_penalty=0.5", *extra, *delay)
    data = collected(algorithm, env)
    batch = algorithm.process_batch(data).reshape(-1)  # GAE for ippo
    expected = 0.5 * deterministic_actions_on(algorithm, batch).pow(2).sum(-1).mean()
    totals, original = [], StageOptimizer.step
    monkeypatch.setattr(
        StageOptimizer, "step", lambda self, total: totals.append(total.detach()) or original(self, total)
    )
    updater = Updater.of(algorithm, "cpu")
    out = updater.update(batch.clone())
    policy_stage = [stage for stage in updater.stages if stage.policy_terms][-1]
    terms = out[policy_stage.name]
    torch.testing.assert_close(terms["loss_action"], expected)
    own = sum(terms[name] for name in policy_stage.terms)
    torch.testing.assert_close(totals[-1], own + expected)


def deterministic_actions_on(algorithm, batch) -> torch.Tensor:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return algorithm.actor(batch.select(("agents", "observation")).clone()).get(ACTION)


def test_the_reports_trajectories_fly_a_design_run_in_its_own_env(tmp_path):
    """E7's rollout of a checkpoint: the learned policy in the env it was trained in (here a residual
    over the heuristic with a near-zero correction: close to the heuristic's own tracks)."""
    from uavvlc.report.figures import rollout_trajectories

    train(compose_run("design.residual=heuristic", "train.total_decisions=160"), tmp_path)
    traj = rollout_trajectories(tmp_path / "checkpoints" / "final.pt", frames=3)
    assert traj["uav"].shape == traj["heuristic_uav"].shape == (31, 3, 3)  # 3 frames of 10 decisions
    assert abs(traj["uav"] - traj["heuristic_uav"]).max() < 0.5  # m: the correction starts near 0
    assert abs(traj["uav"] - traj["heuristic_uav"]).max() > 0.0
