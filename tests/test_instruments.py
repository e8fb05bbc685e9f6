"""The instruments of learning: the ceiling [D17], partial control [D15], the ladder [D16]."""

import json
import math

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import make_env, start_from
from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option, register_configs
from uavvlc.learn.config import CONF_DIR, ControlConfig, TrainConfig, control_split
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.references import reference_evaluations
from uavvlc.policies import CeilingPolicy, HeuristicPolicy, RandomPolicy, make_policy
from uavvlc.report import ladder as ladder_report

register_configs()

# SPEC [D16], each rung as overrides of the default scenario
SPEC_RUNGS = {
    "L1": dict(num_uavs=1, num_users=1, user_mobility="static", max_users_per_uav=1),
    "L2": dict(num_uavs=1, num_users=3, user_mobility="static", max_users_per_uav=3),
    "L3": dict(num_uavs=1, num_users=3, max_users_per_uav=3),
    "L4": dict(num_uavs=3, num_users=3, user_mobility="static", max_users_per_uav=1),
    "L5": dict(num_uavs=3, num_users=9, user_mobility="static"),
    "L6": dict(),
}


# -- the ceiling [D17] ---------------------------------------------------------------------------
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


# -- the ladder's presets [D16] ------------------------------------------------------------------
@pytest.mark.parametrize("rung", list(SPEC_RUNGS))
def test_each_rung_preset_is_the_specs(rung):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=[f"scenario={rung}"])
    assert ScenarioConfig.from_node(cfg.scenario) == ScenarioConfig(**SPEC_RUNGS[rung])


# -- partial control [D15] -----------------------------------------------------------------------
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


def test_random_reference_is_random_on_the_agents_part_only_and_references_see_the_plain_env():
    split = ControlSplit(3, "agents", "heuristic")
    env = with_control(make_env(2, num_uavs=2, num_users=3, frames_per_episode=1), split)
    assert RandomPolicy(env).shape[-1] == 3
    refs = reference_evaluations(env, split, seed=7)
    plain = env.base_env
    from uavvlc.learn.evaluation.episodes import evaluate

    assert refs["heuristic"] == evaluate(HeuristicPolicy(plain), plain, 7)
    assert refs["ceiling"] == evaluate(CeilingPolicy(plain), plain, 7)
    assert refs["random"] == evaluate(RandomPolicy(env, seed=7), env, 7)


def test_control_config_is_checked_with_the_keys_named():
    scenario = ScenarioConfig()
    assert control_split(ControlConfig(), scenario).full
    with pytest.raises(ConfigError, match="control.motion='flying'"):
        control_split(ControlConfig(motion="flying"), scenario)
    with pytest.raises(ConfigError, match="must choose a part"):
        control_split(ControlConfig(motion="heuristic", allocation="heuristic"), scenario)


def partial_batch(algo: str, motion: str, allocation: str):
    torch.manual_seed(0)
    split = ControlSplit(3, motion, allocation)
    env = with_control(make_env(4, num_uavs=2, num_users=3, decisions_per_frame=2, frames_per_episode=2), split)
    hp = TrainConfig(actor_hidden=[16], local_critic_hidden=[16], global_critic_hidden=[16])
    loss = build_loss(env, load_group_option("algo", algo, DdpgConfig), hp, split)
    data = AgentDone.from_env(env)(env.rollout(6, break_when_any_done=False)).reshape(-1)
    return loss, data.select(*loss.in_keys), split


@pytest.mark.parametrize("algo", ["modified", "maddpg", "ddpg"])
@pytest.mark.parametrize(("motion", "allocation"), [("agents", "heuristic"), ("heuristic", "agents")])
def test_partial_control_critics_read_the_executed_action(algo, motion, allocation):
    loss, batch, split = partial_batch(algo, motion, allocation)
    assert batch["agents", "action"].shape[-1] == split.agent_dim
    assert HEURISTIC_ACTION in loss.in_keys and ("next", HEURISTIC_ACTION) in loss.in_keys
    torch.manual_seed(1)
    base = loss.critic_loss(batch)["loss_local_critic"]
    agents_part = slice(0, 3) if motion == "agents" else slice(3, None)
    heuristic_part = slice(3, None) if motion == "agents" else slice(0, 3)
    # the heuristic's entries under the agents' part are not executed: changing them changes nothing
    unused = batch.clone()
    unused[HEURISTIC_ACTION][..., agents_part] += 0.5
    unused["next", *HEURISTIC_ACTION][..., agents_part] += 0.5
    torch.manual_seed(1)
    torch.testing.assert_close(loss.critic_loss(unused)["loss_local_critic"], base)
    # the heuristic's part, now and next, is what the critics see and bootstrap from
    for nested in ((), ("next",)):
        used = batch.clone()
        used[(*nested, *HEURISTIC_ACTION)][..., heuristic_part] *= -1.0
        torch.manual_seed(1)
        assert not torch.allclose(loss.critic_loss(used)["loss_local_critic"], base)


def test_partial_control_actor_gradient_reaches_its_part_through_the_executed_action():
    loss, batch, split = partial_batch("dec_maddpg", "agents", "heuristic")
    obs = batch["agents", "observation"]
    value = loss.actor_objective(batch)["local"].sum()
    params = list(loss.online_networks()["actor"].parameters())
    grads = torch.autograd.grad(value, params)
    assert all(torch.isfinite(g).all() for g in grads) and any(g.abs().sum() > 0 for g in grads)
    # by hand: the critic at (o_f, [pi_f(o_f), heuristic allocation]) for the decentralized critic
    policy = loss.policy(obs)  # [F, n, 3]
    heuristic = batch[HEURISTIC_ACTION].transpose(0, 1)
    executed = torch.cat([policy, heuristic[..., 3:]], -1)
    torch.testing.assert_close(loss.actor_objective(batch)["local"], loss.local_value(obs, executed, detach=True))


# -- the ladder's table --------------------------------------------------------------------------
def test_closure_formula_on_made_up_numbers():
    assert ladder_report.closure(0.5, 0.0, 1.0) == 0.5
    assert ladder_report.closure(-0.005, -0.005, 0.106) == 0.0
    assert ladder_report.closure(0.106, -0.005, 0.106) == pytest.approx(1.0)
    assert ladder_report.closure(-1.0, -0.005, 0.106) == pytest.approx((-1.0 + 0.005) / 0.111)
    assert ladder_report.closure(0.3, 0.2, 0.2) is None and ladder_report.closure(None, 0.0, 1.0) is None


def fake_job(folder, rung, seed, learned, ceiling, random):
    folder.mkdir(parents=True)
    (folder / ".hydra").mkdir()
    (folder / ".hydra" / "overrides.yaml").write_text(f"- scenario={rung}\n- seed={seed}\n- +experiment=ladder\n")
    (folder / "config.yaml").write_text(f"seed: {seed}\nexperiment: ladder\n")

    def block(steady, episode):
        return {"steady_reward": steady, "reward": episode}

    summary = {
        "frames": 10,
        "checkpoint": str(folder / "checkpoints" / "final.pt"),
        "final_eval": block(*learned),
        "ceiling_policy_eval": block(*ceiling),
        "random_policy_eval": block(*random),
        "heuristic_policy_eval": block(9.0, 9.0),  # the run's own (margin 10 m) heuristic: not the bar
    }
    (folder / "summary.json").write_text(json.dumps(summary))


def test_ladder_table_rows_closures_best_margin_and_verdict(tmp_path):
    fake_job(tmp_path / "0_a", "L1", 0, learned=(0.35, 0.0), ceiling=(0.0, -0.1), random=(-1.0, -1.1))
    fake_job(tmp_path / "1_b", "L1", 1, learned=(0.39, 0.05), ceiling=(0.0, -0.1), random=(-1.0, -1.1))
    scan = {0.0: {"steady_reward": 0.4, "reward": 0.1}, 10.0: {"steady_reward": 0.3, "reward": 0.2}}
    rows = ladder_report.write_tables(tmp_path, {"L1": scan}, "python -m uavvlc.ladder rungs=L1", 0.9)
    assert [(r.rung, r.seed, r.margin) for r in rows] == [("L1", 0, 0.0), ("L1", 1, 0.0)]
    assert rows[0].values["steady_heuristic"] == 0.4  # the best margin's, not the run's own heuristic
    assert rows[0].values["steady_closure_ceiling"] == pytest.approx(0.35 / 0.4)
    assert rows[1].values["steady_closure_random"] == pytest.approx(1.39 / 1.4)
    assert rows[0].values["episode_closure_ceiling"] == pytest.approx(0.1 / 0.2)
    assert not ladder_report.sound(rows, 0.9) and ladder_report.sound(rows, 0.85)
    text = (tmp_path / "ladder.md").read_text()
    assert "python -m uavvlc.ladder rungs=L1" in text and "not sound" in text and "0.4 (0)" in text
    csv_rows = (tmp_path / "ladder.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + 2 + 2  # header, two seeds, the rung's mean and half-width
    mean = dict(zip(csv_rows[0].split(","), csv_rows[3].split(","), strict=True))
    assert mean["seed"] == "mean" and float(mean["steady_learned"]) == pytest.approx(0.37)
    half = dict(zip(csv_rows[0].split(","), csv_rows[4].split(","), strict=True))
    assert float(half["steady_learned"]) == pytest.approx(12.706 * 0.02 * math.sqrt(2) / math.sqrt(2), rel=1e-3)


# -- the references in the evaluate command and in a run's summary -------------------------------
def test_evaluate_cli_random_under_partial_control_and_refusals(tmp_path):
    from uavvlc import evaluate as evaluate_cli
    from uavvlc.learn.evaluation.episodes import evaluate

    def composed(*overrides):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            return compose(config_name="evaluate", overrides=list(overrides))

    base = ["envs=2", "scenario.num_uavs=2", "scenario.num_users=3", "scenario.frames_per_episode=2"]
    overrides = ["policy=random", "control.allocation=heuristic", *base]
    result = evaluate_cli.run_evaluation(composed(*overrides), tmp_path, overrides)
    assert result["control"] == {"motion": "agents", "allocation": "heuristic"}
    env = with_control(
        make_env(2, num_uavs=2, num_users=3, frames_per_episode=2), ControlSplit(3, "agents", "heuristic")
    )
    assert result["metrics"] == evaluate(RandomPolicy(env, seed=10_000), env, 10_000)
    overrides = ["policy=heuristic", "control.motion=heuristic", *base]
    with pytest.raises(ConfigError, match="applies to policy=random"):
        evaluate_cli.run_evaluation(composed(*overrides), tmp_path, overrides)


TINY_RUN = [
    "train.total_decisions=160",
    "train.num_envs=2",
    "train.init_random_decisions=40",
    "train.updates_per_decision=0.1",
    "train.batch_size=16",
    "train.buffer_size=400",
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "train.eval_every_decisions=80",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "scenario.frames_per_episode=4",
    "progress=false",
]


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


def test_ladder_command_trains_the_rungs_and_writes_its_tables(tmp_path, monkeypatch):
    from uavvlc import ladder

    monkeypatch.chdir(tmp_path)
    sweep = tmp_path / "sweep"
    argv = [
        "rungs=L1",
        "seeds=2",
        "heuristic_margins=[0.0,10.0]",
        f"cache_dir={tmp_path / 'cache'}",
        "hydra/launcher=basic",
        f"hydra.sweep.dir={sweep}",
        *TINY_RUN,
    ]
    assert ladder.main(argv) == 0
    rows = (sweep / "ladder.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 + 2 and rows[1].startswith("L1,0,ok") and rows[2].startswith("L1,1,ok")
    scan = json.loads(next((tmp_path / "cache").glob("margin_scan_*.json")).read_text())["scan"]
    best = max(scan.values(), key=lambda block: block["steady_reward"])
    header = rows[0].split(",")
    assert float(dict(zip(header, rows[1].split(","), strict=True))["steady_heuristic"]) == best["steady_reward"]
    assert "python -m uavvlc.ladder rungs=L1 seeds=2" in (sweep / "ladder.md").read_text()
    # the tables again from the folder, the scan from the cache
    assert ladder.main([f"report={sweep}", f"cache_dir={tmp_path / 'cache'}"]) == 0


def test_ladder_reads_its_own_keys_and_passes_the_rest_to_training():
    from uavvlc import ladder

    for spelling in ("rungs=L1,L3", "rungs=[L1,L3]"):
        cfg, overrides = ladder.parse([spelling, "seeds=4", "train=quick", "algo.policy_delay=1"])
        assert cfg["rungs"] == ["L1", "L3"] and cfg["seeds"] == 4
        assert overrides == ["train=quick", "algo.policy_delay=1"]
    assert ladder.parse([])[0]["rungs"] == ["L1", "L2", "L3", "L4", "L5", "L6"]


def test_ladder_refuses_bad_arguments_before_any_work(tmp_path):
    from uavvlc import ladder

    for argv, match in (
        (["rungs=L9"], "rungs="),
        (["rungs=L1,L7"], "rungs="),
        (["seeds=0"], "seeds=0"),
        (["seed=3"], "the ladder sets"),
        (["train.gamma=7"], "train.gamma"),
        (["algo=nope"], "algo"),
    ):
        with pytest.raises(SystemExit, match=match):
            ladder.main([*argv, f"cache_dir={tmp_path}"])
    assert not list(tmp_path.iterdir())


def test_ladder_batches_seeds_unless_the_design_is_not_batched():
    from uavvlc import ladder

    cfg = {"first_seed": 4, "seeds": 3}
    plain = ladder.compose_runs(["L1"], [])
    assert ladder.seed_overrides(cfg, plain) == ["seed=4", "train.seeds=3"]
    demos = ladder.compose_runs(["L1", "L2"], ["design.demonstrations=100", "design.bc_weight=1.0"])
    assert ladder.seed_overrides(cfg, demos) == ["seed=4,5,6"]
