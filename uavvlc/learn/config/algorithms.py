"""The algorithm families' own keys (``algo.*``), each a subclass of :class:`AlgoConfig`.

A family is one module of ``uavvlc/learn/algorithms/``; an algorithm is one
``conf/algo/<name>.yaml`` naming its family's schema in its defaults list and setting the keys
that tell it apart. The hyperparameters every family shares (learning rates, discount, batch and
budget) are ``train.*`` (:class:`~uavvlc.learn.config.schema.TrainConfig`); which of them a family
reads is in docs/algorithms.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from omegaconf import MISSING

from uavvlc.learn.config.schema import AlgoConfig, RunConfig, run_frames

CRITICS = ("decentralized", "centralized", "joint")


@dataclass
class DdpgConfig(AlgoConfig):
    """The paper's family (SPEC 8): modified, modified_team, maddpg, dec_maddpg, ddpg, one loss module.

    What tells them apart is set in their ``conf/algo/<name>.yaml`` (``MISSING`` here); the TD3
    target smoothing of the global critics is SPEC 8's for every algorithm that has them.
    """

    family: str = "ddpg"
    # the per-agent critic: decentralized Q_f(o_f, a_f), centralized Q_f(o, a), or "joint" (ddpg:
    # one agent over the joint observation and action, with one critic on the team reward)
    critic: str = MISSING
    twin_global_critic: bool = MISSING  # Q_G1, Q_G2(o, a) on r_G with TD3 targets
    policy_delay: int = MISSING  # actors and targets change every d critic updates
    # an extension beyond SPEC 8 (false in every algorithm of the paper): a twin of each per-agent
    # critic with TD3 targets, a test of its overestimation (docs/results/tuning/)
    twin_local_critic: bool = False
    target_noise: float = 0.2  # target-policy smoothing of the twin critics' targets
    target_noise_clip: float = 0.5

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            ("algo.critic", self.critic in CRITICS, f"one of {list(CRITICS)}"),
            ("algo.policy_delay", self.policy_delay >= 1, "an integer >= 1"),
            ("algo.target_noise", self.target_noise >= 0, "a number >= 0"),
            ("algo.target_noise_clip", self.target_noise_clip >= 0, "a number >= 0"),
            *replay_rules(run),
        ]


@dataclass
class SacConfig(AlgoConfig):
    """Soft actor-critic on TorchRL's ``SACLoss`` (BenchMARL's masac and isac): per UAV a TanhNormal
    actor and ``num_qvalue_nets`` critics ``Q_f`` on ``r_f``, an entropy temperature learned toward
    ``target_entropy`` (None: minus the agents' action dimension, TorchRL's "auto")."""

    family: str = "sac"
    centralised_critic: bool = MISSING  # masac: Q_f(o_1..F, a_1..F); isac: Q_f(o_f, a_f)
    num_qvalue_nets: int = 2
    alpha_init: float = 1.0
    lr_alpha: float = 3.0e-4
    target_entropy: float | None = None
    fixed_alpha: bool = False
    max_grad_norm: float = 1.0  # every update's gradient clipped to this norm (TorchRL's sota script)

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            ("algo.num_qvalue_nets", self.num_qvalue_nets >= 1, "an integer >= 1"),
            ("algo.alpha_init", self.alpha_init > 0, "a number > 0"),
            ("algo.lr_alpha", self.lr_alpha > 0, "a number > 0"),
            ("algo.max_grad_norm", self.max_grad_norm > 0, "a number > 0"),
            *not_done_by(self, run, ("design.bc_weight", "train.actor_saturation_penalty")),
            *replay_rules(run),
        ]


@dataclass
class PpoConfig(AlgoConfig):
    """PPO on TorchRL's ``ClipPPOLoss`` with GAE (BenchMARL's mappo and ippo): per UAV a TanhNormal
    actor and a state-value critic ``V_f`` on ``r_f``; on-policy, ``epochs`` passes of minibatches
    over every ``rollout_frames`` frames collected, then the rollout is dropped."""

    family: str = "ppo"
    centralised_critic: bool = MISSING  # mappo: V_f(o_1..F); ippo: V_f(o_f)
    rollout_frames: int = 10  # frames collected (train.num_envs scenarios each) per round of updates
    epochs: int = 10  # passes over a rollout
    minibatch_size: int = 200  # decisions per update (a rollout of 800 decisions: 4 updates an epoch)
    clip_epsilon: float = 0.2
    lmbda: float = 0.9  # GAE's lambda
    entropy_coef: float = 1.0e-4
    critic_coef: float = 1.0
    normalize_advantage: bool = False
    max_grad_norm: float = 1.0

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        on_policy = (
            "design.demonstrations",
            "design.bc_weight",
            "train.actor_saturation_penalty",
            "design.critic_burn_in",
            "design.jump_start",
        )
        frames = run_frames(run)
        return [
            (
                "algo.rollout_frames",
                1 <= self.rollout_frames <= frames,
                f"an integer in [1, {frames}] (the run's frames)",
            ),
            ("algo.epochs", self.epochs >= 1, "an integer >= 1"),
            ("algo.minibatch_size", self.minibatch_size >= 1, "an integer >= 1"),
            ("algo.clip_epsilon", self.clip_epsilon > 0, "a number > 0"),
            ("algo.lmbda", 0 <= self.lmbda <= 1, "a number in [0, 1]"),
            ("algo.entropy_coef", self.entropy_coef >= 0, "a number >= 0"),
            ("algo.critic_coef", self.critic_coef > 0, "a number > 0"),
            ("algo.max_grad_norm", self.max_grad_norm > 0, "a number > 0"),
            (
                "train.n_step",
                run.train.n_step == 1,
                f"1 with algo={self.name} (GAE's algo.lmbda sets how far its targets reach)",
            ),
            *not_done_by(self, run, on_policy),
        ]


#: every family's schema, by ``algo.family``
ALGO_SCHEMAS: dict[str, type[AlgoConfig]] = {"ddpg": DdpgConfig, "sac": SacConfig, "ppo": PpoConfig}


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
    decisions, demonstrations = frames * per_frame, run.design.demonstrations
    first = max(
        1, math.ceil(hp.init_random_decisions / per_frame), math.ceil((hp.batch_size - demonstrations) / per_frame)
    )
    updates = int(max(0, frames - first + 1) * hp.updates_per_decision * per_frame)
    collected = (
        f"the {decisions} decisions the run collects (train.total_decisions={hp.total_decisions}: {frames} frame(s) "
        f"of train.num_envs={hp.num_envs} x scenario.decisions_per_frame={run.scenario.decisions_per_frame})"
    )
    demos = f" + design.demonstrations={demonstrations}" if demonstrations else ""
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
            not trainable or updates < 1 or run.design.critic_burn_in < updates,
            f"fewer than the run's {updates} updates (the actors learn only after the burn-in)",
        ),
    ]
