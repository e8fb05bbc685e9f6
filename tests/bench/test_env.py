"""``python -m uavvlc.bench env`` (``uavvlc/bench/env.py``): the scalar reference is timed at every
slots-per-decision choice."""

from helpers import REFERENCE
from uavvlc.bench import env as bench_env


def test_every_slots_per_decision_choice_runs_with_the_reference():
    reference = bench_env.load_reference(REFERENCE)
    for slots in bench_env.SLOTS_PER_DECISION:
        cfg = bench_env.ScenarioConfig(num_uavs=1, num_users=2, decisions_per_frame=100 // slots)
        assert bench_env.time_reference(reference, cfg, 0.0) > 0
