"""The sweep's scores as rliable reads them, and rliable's aggregate beside the report's Welch intervals.

rliable (Agarwal et al., NeurIPS 2021) takes, per algorithm, a ``[runs, tasks]`` matrix of scores.
Here an algorithm is a variant of an experiment (E3's: the algorithms), a run a seed, a task the
experiment's setting (one per experiment), and the score the [D14] steady-state evaluation reward;
``normalized`` is the same run's closure from random to the heuristic, ``(learned - random) /
(heuristic - random)`` with its own references (0: random, 1: the heuristic), as human-normalized
scores are for Atari. ``python -m uavvlc.report --export SWEEP`` writes ``rliable_scores.json``:

    import json, numpy as np
    data = json.load(open("rliable_scores.json"))
    scores = {name: np.array(m) for name, m in data["experiments"]["algorithms"]["steady_reward"].items()}

The report adds, per experiment of at least two variants with two ok seeds each, the interquartile
mean (IQM) with its 95% stratified-bootstrap interval and the probability that each variant improves
on the first (both rliable's, a fixed random state so that the report is the same each time).
"""

from __future__ import annotations

import json
import logging
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from uavvlc.report.ladder import closure
from uavvlc.report.sweep import Sweep, Variant

BOOTSTRAP_REPS = 2000  # rliable's stratified bootstrap; its default 50,000 takes minutes per table
BOOTSTRAP_SEED = 0
MIN_SEEDS = 2  # an interval needs at least two runs of a variant


def run_scores(variant: Variant) -> dict[str, list]:
    """Each ok run's steady reward and normalized score (None where its references lack a number)."""
    steady, normalized, seeds = [], [], []
    for job in variant.ok_jobs:
        learned = (job.final_eval or {}).get("steady_reward")
        if learned is None or not math.isfinite(learned):
            continue
        refs = job.steady_references or {}
        heuristic, random = (refs.get(name) or {} for name in ("heuristic", "random"))
        top, bottom = heuristic.get("reward"), random.get("reward")
        steady.append(learned)
        normalized.append(closure(learned, bottom, top))  # the ladder's closure from random
        seeds.append(job.seed)
    return {"steady_reward": steady, "normalized": normalized, "seeds": seeds}


def export(sweep: Sweep, path: Path) -> Path:
    """``rliable_scores.json``: per experiment and variant, ``[runs, 1]`` score matrices and the seeds."""
    experiments = {}
    for name, variants in sweep.variants.items():
        scores = {v.label: run_scores(v) for v in variants if v.ok_jobs}
        experiments[name] = {
            "tasks": [name],
            "steady_reward": {label: [[x] for x in s["steady_reward"]] for label, s in scores.items()},
            "normalized": {label: [[x] for x in s["normalized"]] for label, s in scores.items()},
            "seeds": {label: s["seeds"] for label, s in scores.items()},
        }
    about = "rliable layout: per algorithm a [runs, tasks] matrix; see uavvlc/report/aggregate.py"
    path.write_text(json.dumps({"about": about, "experiments": experiments}, indent=2))
    return path


@contextmanager
def logging_as_it_was():
    """rliable's first use gives the root logger a handler on the stderr of the moment (through
    absl): taken off again, so that the caller's logging (Hydra's, a test's captured stream) is as it was."""
    handlers = list(logging.root.handlers)
    try:
        yield
    finally:
        for handler in [h for h in logging.root.handlers if h not in handlers]:
            logging.root.removeHandler(handler)


def estimates(scores: dict, first: str, others: list[str]):
    """rliable's IQM with its interval per variant, and each other variant's probability of improving on ``first``."""
    from rliable import library as rly
    from rliable import metrics

    def iqm(matrix):
        return np.array([metrics.aggregate_iqm(matrix)])

    # rliable's stratified resampling draws from numpy's global generator (its random_state seeds
    # arch's part only): seeded here, and given back as it was, so the report is the same each time
    outside = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        point, interval = rly.get_interval_estimates(
            scores, iqm, reps=BOOTSTRAP_REPS, random_state=np.random.RandomState(BOOTSTRAP_SEED)
        )
        pairs = {f"{label},{first}": (scores[label], scores[first]) for label in others}
        improve, improve_ci = rly.get_interval_estimates(
            pairs,
            metrics.probability_of_improvement,
            reps=BOOTSTRAP_REPS,
            random_state=np.random.RandomState(BOOTSTRAP_SEED),
        )
    finally:
        np.random.set_state(outside)
    return point, interval, improve, improve_ci


def aggregate_lines(variants: list[Variant]) -> list[str]:
    """The IQM and probability-of-improvement table of one experiment (nothing with too few runs)."""
    scores = {v.label: np.array(run_scores(v)["steady_reward"])[:, None] for v in variants if v.ok_jobs}
    scores = {label: m for label, m in scores.items() if len(m) >= MIN_SEEDS}
    if len(scores) < 2:
        return []
    first, *others = scores
    with logging_as_it_was():
        point, interval, improve, improve_ci = estimates(scores, first, others)
    lines = [
        "### rliable's aggregate (steady-state eval, IQM and probability of improvement, 95% stratified bootstrap)",
        "",
        f"| variant | runs | IQM [95% CI] | P(variant > `{first}`) [95% CI] |",
        "|---|---|---|---|",
    ]
    for label, matrix in scores.items():
        low, high = interval[label][:, 0]
        cell = "(the base)"
        if label != first:
            key = f"{label},{first}"
            p_low, p_high = improve_ci[key][:, 0]
            cell = f"{float(improve[key]):.2f} [{p_low:.2f}, {p_high:.2f}]"
        lines.append(f"| {label} | {len(matrix)} | {point[label][0]:.4g} [{low:.4g}, {high:.4g}] | {cell} |")
    return [*lines, ""]
