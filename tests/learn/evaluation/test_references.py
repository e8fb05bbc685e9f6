"""The reference policies a learned one is judged beside (``uavvlc/learn/evaluation/references.py``):
under partial control random is random on the agents' part only, and the heuristic and the
ceiling see the plain env."""

from helpers import make_env
from uavvlc.env.actions import ControlSplit
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.references import reference_evaluations
from uavvlc.policies import CeilingPolicy, HeuristicPolicy, RandomPolicy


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
