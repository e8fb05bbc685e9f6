"""The loop that trains an algorithm, chosen by its config's capabilities (``AlgoConfig.on_policy``,
``needs_differentiable_env``), never by its name (the kinds: :mod:`uavvlc.learn.run.loop`)."""

from __future__ import annotations

from uavvlc.learn.algorithms import Algorithm
from uavvlc.learn.run.analytic import AnalyticLoop
from uavvlc.learn.run.loop import TrainingLoop
from uavvlc.learn.run.off_policy import OffPolicyLoop
from uavvlc.learn.run.on_policy import OnPolicyLoop


def make_loop(algorithm: Algorithm, env) -> TrainingLoop:
    """The loop that trains ``algorithm``: analytic-gradient, on- or off-policy, by its config's capabilities."""
    config = algorithm.algo
    if config.needs_differentiable_env():
        return AnalyticLoop(algorithm, env)
    return (OnPolicyLoop if config.on_policy() else OffPolicyLoop)(algorithm, env)
