"""The reference policies a learned one is judged beside ([D14], [D16], [D17]), evaluated as it is.

- :func:`reference_evaluations`: the heuristic, the ceiling and random on the held-out scenarios
  of a run (the heuristic and the ceiling on the plain env: they decide the whole action; random on
  the agents' part of the plain action only under partial control [D15]).
- :func:`heuristic_margin_scan`: the heuristic over its coverage margins on one scenario, the scan
  that picks a ladder rung's bar [D16].
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from uavvlc.env import UavVlcEnv
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.episodes import evaluate
from uavvlc.policies import REFERENCE_POLICIES, HeuristicPolicy, RandomPolicy


def reference_evaluations(
    env, split, seed: int, should_stop: Callable[[], bool] | None = None
) -> dict[str, dict[str, float]]:
    """``{heuristic, ceiling, random}`` evaluations on ``env``'s scenarios from ``seed``.

    ``env`` is the env the learned policy acts in (a plain ``UavVlcEnv`` or one under transforms:
    then ``env.base_env`` is the plain one). The heuristic and the ceiling decide the whole action on
    the plain env; random draws the agents' part of the plain action under the partial control
    ``split`` [D15] (raw commands, whatever design the agents' action has). ``should_stop``: as
    :func:`uavvlc.learn.evaluation.episodes.evaluate`'s.
    """
    return {name: reference_evaluation(name, env, split, seed, should_stop) for name in REFERENCE_POLICIES}


def reference_evaluation(
    name: str, env, split, seed: int, should_stop: Callable[[], bool] | None = None
) -> dict[str, float]:
    """The evaluation of the reference ``name`` (of ``REFERENCE_POLICIES``), as :func:`reference_evaluations`'s."""
    plain = getattr(env, "base_env", env)
    policy_class = REFERENCE_POLICIES[name]
    if policy_class is RandomPolicy:
        random_env = with_control(plain, split)
        return evaluate(RandomPolicy(random_env, seed=seed), random_env, seed, should_stop)
    return evaluate(policy_class(plain), plain, seed, should_stop)


def heuristic_margin_scan(
    scenario, margins: Sequence[float], seed: int, envs: int, device: str = "cpu"
) -> dict[float, dict[str, float]]:
    """The heuristic's evaluation at each coverage margin (m) on ``envs`` held-out scenarios from ``seed``."""
    env = UavVlcEnv(scenario, batch_size=envs, device=device, seed=seed)
    return {float(m): evaluate(HeuristicPolicy(env, coverage_margin=float(m)), env, seed) for m in margins}
