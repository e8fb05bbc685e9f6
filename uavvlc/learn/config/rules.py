"""Rules the algorithm families' configs share (``AlgoConfig.rules``): settings of other groups a
family has no term for, what an off-policy run needs to do an update, and the on-policy loop's keys."""

from __future__ import annotations

import math

from uavvlc.learn.config.schema import AlgoConfig, OnPolicyConfig, RunConfig, run_frames


def not_done_by(algo: AlgoConfig, run: RunConfig, keys: tuple[str, ...]) -> list[tuple[str, bool, str]]:
    """Rules refusing each of ``keys`` (``group.name``) set away from 0 under ``algo``: settings of
    the paper's family (a behaviour-cloning term, demonstrations, a penalty on the actor's
    pre-tanh outputs) that ``algo``'s loss does not have."""
    rules = []
    for key in keys:
        group, name = key.split(".")
        value = getattr(getattr(run, group), name)
        rules.append(
            (key, not value, f"0 or false (off) with algo={algo.name} (the {algo.family} family has no such term)")
        )
    return rules


def replay_rules(run: RunConfig) -> list[tuple[str, bool, str]]:
    """An off-policy run must do an update: its updates wait until ``train.init_random_decisions``
    are in and the replay holds a batch (``train.batch_size``; the demonstrations count), then a
    frame owes ``train.updates_per_decision`` of its decisions; with ``design.critic_burn_in`` the
    actors learn only after that many. Refused here when the run's decisions cannot get there
    (the n-step windows, ``train.n_step - 1`` decisions late, can still leave it untrained: its
    summary then says so)."""
    hp, frames = run.train, run_frames(run)
    per_frame = hp.num_envs * run.scenario.decisions_per_frame
    if frames < 1 or not math.isfinite(hp.updates_per_decision):  # refused by those keys' own rules
        return []
    # the demonstrations fill the learner's replay, but not under symmetric sampling: there they have
    # a replay of their own, and an update waits for a batch of the learner's own transitions
    decisions = frames * per_frame
    demonstrations = 0 if run.design.symmetric_sampling else run.design.demonstrations
    first = max(
        1, math.ceil(hp.init_random_decisions / per_frame), math.ceil((hp.batch_size - demonstrations) / per_frame)
    )
    updates = int(max(0, frames - first + 1) * hp.updates_per_decision * per_frame)
    collected = (
        f"the {decisions} decisions the run collects (train.total_decisions={hp.total_decisions}: {frames} frame(s) "
        f"of train.num_envs={hp.num_envs} x scenario.decisions_per_frame={run.scenario.decisions_per_frame})"
    )
    demos = f" + design.demonstrations={demonstrations}" if demonstrations else ""
    demos += " (under design.symmetric_sampling the demonstrations are a replay of their own)" * (
        run.design.symmetric_sampling and run.design.demonstrations > 0
    )
    trainable = first <= frames
    return [
        (
            "train.init_random_decisions",
            hp.init_random_decisions <= decisions,
            f"at most {collected}: no update comes before them",
        ),
        (
            "train.batch_size",
            hp.batch_size <= decisions + demonstrations,
            f"at most {collected}{demos}: an update draws a batch from the replay",
        ),
        (
            "train.updates_per_decision",
            not trainable or updates >= 1,
            f"a number giving at least one update (the run owes {updates} in {frames - first + 1} frame(s) of updates)",
        ),
        (
            "design.critic_burn_in",
            not trainable or updates < 1 or first_policy_update(run) <= updates,
            f"small enough that the policy is stepped at least once in the run's {updates} updates (it is "
            f"stepped at update {first_policy_update(run)}: the first after the burn-in that its policy "
            f"delay of {run.algo.policy_every()} allows)",
        ),
    ]


def first_policy_update(run: RunConfig) -> int:
    """The update (counted from 1) that first steps the policy: the first after ``design.critic_burn_in``
    whose number is a multiple of the policy delay."""
    every = max(1, run.algo.policy_every())  # a delay below 1 is refused by its own rule
    return every * math.ceil((run.design.critic_burn_in + 1) / every)


def on_policy_rules(algo: OnPolicyConfig, run: RunConfig) -> list[tuple[str, bool, str]]:
    """The on-policy loop's keys, and the designs an on-policy loop does not do."""
    frames = run_frames(run)
    off_policy_only = ("design.demonstrations", "design.critic_burn_in", "design.jump_start")
    return [
        ("algo.rollout_frames", 1 <= algo.rollout_frames <= frames, f"an integer in [1, {frames}] (the run's frames)"),
        ("algo.epochs", algo.epochs >= 1, "an integer >= 1"),
        ("algo.minibatch_size", algo.minibatch_size >= 1, "an integer >= 1"),
        *not_done_by(algo, run, off_policy_only),
    ]
