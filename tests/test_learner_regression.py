"""Regression checks of the learner on the ladder's first rungs [D16] (slow: one train=quick run each).

The design is the best measured on L1 (docs/results/learning/, row C: REACH, waypoint motion
anchored at the users, relative per-user features), seed 0, one thread (the same numbers as the
ladder's job). The bar: the [D14] steady reward closes at least half of the random-to-ceiling gap.
Seed 0 reaches -0.04 on L1 and -0.18 on L2 against bars of -0.58 and -0.64 (all three L1 seeds
pass, seed 1 on L2 does not: -1.31). It is not the issue's bar (90% of the ceiling-to-heuristic
gap, which no design reaches yet); it is the level below which the learner is broken.
Planting a sign error in the actor loss (``loss = +sum(terms)`` in
``MultiAgentDDPGLoss.actor_loss``) makes both checks fail (docs/results/learning/, section 5).
"""

import pytest
from hydra import compose, initialize_config_dir

from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import CONF_DIR

register_configs()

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
