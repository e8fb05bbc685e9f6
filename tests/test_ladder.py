"""The learning ladder [D16] (``uavvlc/ladder.py`` and ``conf/scenario/L*.yaml``): each rung's preset
is the SPEC's; the command trains the rungs and writes its tables, reads its own keys and passes
the rest to training, batches seeds unless the design is not batched, and refuses bad arguments
naming them before any work.

The regression checks of the learner on the ladder's first rungs (slow: one ``train=quick`` run
each): the design is the best measured on L1 (docs/results/learning/, row C: REACH, waypoint motion
anchored at the users, relative per-user features), seed 0, one thread (the same numbers as the
ladder's job). The bar: the [D14] steady reward closes at least half of the random-to-ceiling gap.
Seed 0 reaches -0.04 on L1 and -0.18 on L2 against bars of -0.58 and -0.64 (all three L1 seeds
pass, seed 1 on L2 does not: -1.31). It is not the issue's bar (90% of the ceiling-to-heuristic
gap, which no design reaches yet); it is the level below which the learner is broken.
Planting a sign error in the actor loss (``loss = +sum(terms)`` in
``MultiAgentDDPGLoss.actor_loss``) makes both checks fail (docs/results/learning/, section 5)."""

import json

import pytest
from hydra import compose, initialize_config_dir

from runs import TINY_RUN
from uavvlc.config import ScenarioConfig
from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import CONF_DIR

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


@pytest.mark.parametrize("rung", list(SPEC_RUNGS))
def test_each_rung_preset_is_the_specs(rung):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=[f"scenario={rung}"])
    assert ScenarioConfig.from_node(cfg.scenario) == ScenarioConfig(**SPEC_RUNGS[rung])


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


@pytest.mark.parametrize(
    "argv,message",
    [
        (["rungs="], "rungs=None: allowed a non-empty list of ['L1', "),
        (["rungs=L9"], "rungs=['L9']: allowed a non-empty list of ['L1', "),
        (["heuristic_margins=foo"], "heuristic_margins='foo': allowed a non-empty list of numbers >= 0 (m)"),
        (["heuristic_margins=[0,-1]"], "heuristic_margins=[0, -1]: allowed a non-empty list of numbers >= 0 (m)"),
        (["cache_dir="], "cache_dir=None: allowed a folder's path"),
    ],
)
def test_the_ladders_bad_arguments_are_named(argv, message, tmp_path):
    from uavvlc import ladder

    with pytest.raises(SystemExit) as exited:
        ladder.main([*argv, f"hydra.sweep.dir={tmp_path / 'sweep'}"])
    assert exited.value.code.startswith("invalid ladder arguments:\n  " + message), exited.value.code
    assert not (tmp_path / "sweep").exists()


BEST_DESIGN = [
    "train=quick",
    "train.n_step=10",
    "train.gamma=0.999",
    "train.tau=0.05",
    "design.waypoint=users",
    "design.relative_features=true",
    "train.threads=1",
    "progress=false",
    "seed=0",
]


HALF = 0.5


@pytest.mark.slow
@pytest.mark.parametrize("rung", ["L1", "L2"])
def test_the_learner_gets_past_half_of_the_random_to_ceiling_gap(tmp_path, rung):
    from uavvlc.train import train

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name="config", overrides=[f"scenario={rung}", *BEST_DESIGN])
    summary = train(cfg, tmp_path)
    learned = summary["final_eval"]["steady_reward"]
    ceiling = summary["ceiling_policy_eval"]["steady_reward"]
    random = summary["random_policy_eval"]["steady_reward"]
    assert learned >= random + HALF * (ceiling - random), (learned, ceiling, random)
