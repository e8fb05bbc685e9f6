"""PPO with GAE: ``mappo`` (centralised critics ``V_f(o_1..F)``) and ``ippo`` (``V_f(o_f)``), as
BenchMARL's mappo and ippo and TorchRL's ``sota-implementations/multiagent/mappo_ippo.py`` build them.

Per UAV a TanhNormal actor and a state-value critic on the agents' own reward ``r_f``: TorchRL's
``ClipPPOLoss`` arithmetic (:mod:`.ppo_loss`, a drop-in that carries the seeds). On-policy (the
loop's rounds): it collects with its own samples from the first frame, and once a rollout is in
computes GAE (``train.gamma``, ``algo.lmbda``; an episode's truncation bootstraps from the critic)
on it (:meth:`PpoFamily.process_batch`), then ``algo.epochs`` passes of shuffled minibatches of
``algo.minibatch_size`` decisions: TorchRL's losses summed, one backward, each seed's gradient
clipped to ``algo.max_grad_norm``, one Adam step with ``train.lr_actor`` and ``train.lr_critic``.
Seeds batch, each seed's samples and minibatches from its stream.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import MISSING
from tensordict import TensorDictBase
from torchrl.objectives import ValueEstimators

from uavvlc.learn.algorithms.base import Algorithm, UpdateStage
from uavvlc.learn.algorithms.ppo_loss import SeedClipPPOLoss
from uavvlc.learn.config import OnPolicyConfig, RunConfig
from uavvlc.learn.config.rules import not_done_by, on_policy_rules
from uavvlc.learn.networks.probabilistic import make_probabilistic_actor, make_v_critic
from uavvlc.learn.networks.seed_sampling import SeedSampledActor


@dataclass
class PpoConfig(OnPolicyConfig):
    """PPO with GAE (BenchMARL's mappo and ippo): per UAV a TanhNormal actor and a state-value critic
    ``V_f`` on ``r_f``; the on-policy loop's rounds (``rollout_frames``, ``epochs``, ``minibatch_size``)."""

    family: str = "ppo"
    centralised_critic: bool = MISSING  # mappo: V_f(o_1..F); ippo: V_f(o_f)
    clip_epsilon: float = 0.2  # the clip of the probability ratio
    lmbda: float = 0.9  # GAE's lambda
    entropy_coef: float = 1.0e-4  # weight of the entropy bonus
    critic_coef: float = 1.0  # weight of the value loss
    normalize_advantage: bool = False  # advantages standardized per minibatch
    max_grad_norm: float = 1.0  # each seed's gradient clipped to this norm every minibatch

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            *on_policy_rules(self, run),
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
            *not_done_by(self, run, ("design.bc_weight", "train.actor_saturation_penalty")),
        ]

    @classmethod
    def associated_class(cls) -> type[Algorithm]:
        return PpoFamily

    @classmethod
    def batches_seeds(cls) -> bool:
        return True


class PpoFamily(Algorithm):
    """mappo and ippo; see the module docstring."""

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_probabilistic_actor(env, run.train.actor_hidden, seeds=seeds)

    def make_loss(self, actor, seeds: int, streams) -> SeedClipPPOLoss:
        algo = self.algo
        critic = make_v_critic(
            self.env, self.hp.local_critic_hidden, algo.centralised_critic, self.critic_layer_norm, seeds
        )
        loss = SeedClipPPOLoss(
            actor,
            critic,
            clip_epsilon=algo.clip_epsilon,
            entropy_coeff=algo.entropy_coef,
            critic_coeff=algo.critic_coef,
            normalize_advantage=algo.normalize_advantage,
            seeds=seeds,
            streams=streams,
        )
        return loss.make_value_estimator(ValueEstimators.GAE, gamma=self.hp.gamma, lmbda=algo.lmbda)

    def update_stages(self) -> list[UpdateStage]:
        loss, hp = self.loss, self.hp
        groups = [
            {"params": list(loss.actor_network.parameters()), "lr": hp.lr_actor},
            {"params": list(loss.critic_network.parameters()), "lr": hp.lr_critic},
        ]
        terms = ("loss_objective", "loss_critic", "loss_entropy")
        policy = ("loss_objective", "loss_entropy")
        return [UpdateStage("ppo", loss, terms, groups, policy_terms=policy, max_grad_norm=self.algo.max_grad_norm)]

    def collection_policy(self):
        return SeedSampledActor(self.actor, self.device_streams)

    def process_batch(self, data: TensorDictBase) -> TensorDictBase:
        """GAE over the round's rollout ``[B, T]`` (the advantage and the value target, per agent)."""
        with torch.no_grad():
            self.loss.value_estimator(data)
        return data
