"""Soft actor-critic: ``masac`` (centralised critics ``Q_f(o_1..F, a_1..F)``) and ``isac``
(``Q_f(o_f, a_f)``), as BenchMARL's masac and isac and TorchRL's
``sota-implementations/multiagent/sac.py`` build them.

Per UAV a TanhNormal actor and ``algo.num_qvalue_nets`` critics on the agents' own reward ``r_f``
(TD(0) targets from the target critics, ``train.tau``; n-step windows with ``train.n_step``,
discounted by ``gamma ** steps``), an entropy temperature learned toward ``algo.target_entropy``:
TorchRL's ``SACLoss`` arithmetic (:mod:`.sac_loss`, a drop-in that carries the seeds). One update
is TorchRL's: the three losses summed, one backward, each seed's gradient clipped to
``algo.max_grad_norm``, one Adam step (learning rates ``train.lr_actor``, ``train.lr_critic``,
``algo.lr_alpha``), TorchRL's ``SoftUpdate``. Off-policy (the loop's replay, owed updates and
n-step windows); it collects with the policy's own samples (no added noise) after
``train.init_random_decisions`` uniform ones. Seeds batch, each seed's samples from its stream.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING

from uavvlc.learn.algorithms.base import Algorithm, UpdateStage
from uavvlc.learn.algorithms.sac_loss import SeedSACLoss
from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate
from uavvlc.learn.config import AlgoConfig, RunConfig
from uavvlc.learn.config.rules import not_done_by, replay_rules
from uavvlc.learn.networks.ddpg import ACTION
from uavvlc.learn.networks.probabilistic import make_probabilistic_actor, make_q_ensemble
from uavvlc.learn.networks.seed_sampling import SeedSampledActor


@dataclass
class SacConfig(AlgoConfig):
    """Soft actor-critic (BenchMARL's masac and isac): per UAV a TanhNormal actor and
    ``num_qvalue_nets`` critics ``Q_f`` on ``r_f``, an entropy temperature learned toward
    ``target_entropy`` (None: minus the agents' action dimension, TorchRL's "auto")."""

    family: str = "sac"
    centralised_critic: bool = MISSING  # masac: Q_f(o_1..F, a_1..F); isac: Q_f(o_f, a_f)
    num_qvalue_nets: int = 2  # critics per agent; the target is their minimum
    alpha_init: float = 1.0  # the entropy temperature at the start
    lr_alpha: float = 3.0e-4  # Adam's step size of log(alpha)
    target_entropy: float | None = None  # null: minus the agents' action dimension (TorchRL's auto)
    fixed_alpha: bool = False  # true: alpha held at alpha_init
    max_grad_norm: float = 1.0  # each seed's gradient clipped to this norm every update (TorchRL's sota script)

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            ("algo.num_qvalue_nets", self.num_qvalue_nets >= 1, "an integer >= 1"),
            ("algo.alpha_init", self.alpha_init > 0, "a number > 0"),
            ("algo.lr_alpha", self.lr_alpha > 0, "a number > 0"),
            ("algo.max_grad_norm", self.max_grad_norm > 0, "a number > 0"),
            *not_done_by(self, run, ("design.bc_weight", "train.actor_saturation_penalty")),
            *replay_rules(run),
        ]

    @classmethod
    def associated_class(cls) -> type[Algorithm]:
        return SacFamily

    @classmethod
    def batches_seeds(cls) -> bool:
        return True


class SacFamily(Algorithm):
    """masac and isac; see the module docstring."""

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_probabilistic_actor(env, run.train.actor_hidden, seeds=seeds)

    def make_loss(self, actor, seeds: int, streams) -> SeedSACLoss:
        algo, hp = self.algo, self.hp
        critic = make_q_ensemble(
            self.env,
            hp.local_critic_hidden,
            algo.centralised_critic,
            algo.num_qvalue_nets,
            seeds,
            self.critic_layer_norm,
        )
        auto = -float(self.env.full_action_spec_unbatched[ACTION].shape[-1])  # TorchRL's "auto": minus A
        return SeedSACLoss(
            actor,
            critic,
            target_entropy=auto if algo.target_entropy is None else algo.target_entropy,
            gamma=hp.gamma,
            alpha_init=algo.alpha_init,
            fixed_alpha=algo.fixed_alpha,
            split=self.split,
            n_step=hp.n_step,
            streams=streams,
        )

    def update_stages(self) -> list[UpdateStage]:
        """One step of the three losses summed (the actor's and the temperature's frozen in burn-in)."""
        loss, hp = self.loss, self.hp
        groups = [
            {"params": list(loss.actor_network.parameters()), "lr": hp.lr_actor},
            {"params": list(loss.qvalue_network.parameters()), "lr": hp.lr_critic},
        ]
        if not self.algo.fixed_alpha:
            groups.append({"params": [loss.log_alpha], "lr": self.algo.lr_alpha})
        terms = ("loss_actor", "loss_qvalue", "loss_alpha")
        policy = ("loss_actor", "loss_alpha")
        return [UpdateStage("sac", loss, terms, groups, policy_terms=policy, max_grad_norm=self.algo.max_grad_norm)]

    def target_update(self) -> SoftTargetUpdate:
        # TorchRL's SoftUpdate(tau) lerps by 1 - eps with eps = 1 - tau: the same weight, rounded as it rounds it
        return SoftTargetUpdate(self.loss, tau=1 - (1 - self.hp.tau))

    def collection_policy(self):
        return SeedSampledActor(self.actor, self.device_streams)
