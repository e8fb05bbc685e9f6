"""TD3 on TorchRL's ``TD3Loss``: ``matd3`` (centralised critics ``Q_f(o_1..F, a_1..F)``) and
``itd3`` (``Q_f(o_f, a_f)``), the family docs/algorithms.md adds as its example of the seam.

Per UAV a deterministic tanh actor and ``algo.num_qvalue_nets`` critics on the agents' own reward
``r_f``: TorchRL's clipped double-Q TD(0) targets with target-policy smoothing, the actor ascending
the first critic every ``algo.policy_delay``-th update, TorchRL's ``SoftUpdate`` (``train.tau``) of
the target actor and critics after it. It explores with TorchRL's Gaussian noise annealed as the
paper's family's (``train.exploration_sigma_*``), off-policy on the loop's replay. ``TD3Loss`` draws
its smoothing noise from torch's global generator, so its seeds do not batch: ``train.seeds`` runs
them one after another.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING
from tensordict import TensorDict
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from uavvlc.learn.algorithms.base import Algorithm, UpdateStage
from uavvlc.learn.algorithms.exploration import GaussianExploration
from uavvlc.learn.config import AlgoConfig, RunConfig
from uavvlc.learn.config.rules import not_done_by, replay_rules
from uavvlc.learn.networks.ddpg import ACTION, STATE_ACTION_VALUE, make_actor, make_q_value

REWARD, DONE, TERMINATED = ("agents", "reward"), ("agents", "done"), ("agents", "terminated")


@dataclass
class Td3Config(AlgoConfig):
    """TD3 (Fujimoto et al. 2018) per UAV on TorchRL's ``TD3Loss``."""

    family: str = "td3"
    centralised_critic: bool = MISSING  # matd3: Q_f(o_1..F, a_1..F); itd3: Q_f(o_f, a_f)
    num_qvalue_nets: int = 2  # critics per agent; the target is their minimum
    policy_delay: int = 2  # the actor and the targets change every d critic updates
    policy_noise: float = 0.2  # target-policy smoothing
    noise_clip: float = 0.5  # the smoothing noise's clip

    def policy_every(self) -> int:
        return self.policy_delay

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            ("algo.num_qvalue_nets", self.num_qvalue_nets >= 1, "an integer >= 1"),
            ("algo.policy_delay", self.policy_delay >= 1, "an integer >= 1"),
            ("algo.policy_noise", self.policy_noise >= 0, "a number >= 0"),
            ("algo.noise_clip", self.noise_clip >= 0, "a number >= 0"),
            (
                "train.n_step",
                run.train.n_step == 1,
                f"1 with algo={self.name} (TorchRL's TD3Loss bootstraps one step: its replay keeps no window lengths)",
            ),
            *[
                (
                    f"control.{part}",
                    getattr(run.control, part) == "agents",
                    f"'agents' with algo={self.name} (TorchRL's TD3Loss feeds its target critics the actor's inputs "
                    "only, not the heuristic's part of the executed action)",
                )
                for part in ("motion", "allocation")
            ],
            *not_done_by(self, run, ("design.bc_weight", "train.actor_saturation_penalty")),
            *replay_rules(run),
        ]

    @classmethod
    def associated_class(cls) -> type[Algorithm]:
        return Td3Family


class Td3Family(GaussianExploration, Algorithm):
    """matd3 and itd3; see the module docstring."""

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_actor(env, run.train.actor_hidden, joint=False, seeds=seeds)

    def make_loss(self, actor, seeds: int, streams) -> TD3Loss:
        algo, hp = self.algo, self.hp
        critic = make_q_value(
            self.env, hp.local_critic_hidden, algo.centralised_critic, self.split, self.critic_layer_norm
        )
        space = self.env.full_action_spec_unbatched[ACTION].space  # the agents' bounds [F, A]
        loss = TD3Loss(
            actor_network=actor,
            qvalue_network=critic,
            bounds=(space.low, space.high),
            num_qvalue_nets=algo.num_qvalue_nets,
            policy_noise=algo.policy_noise,
            noise_clip=algo.noise_clip,
            loss_function="l2",
        )
        loss.set_keys(
            action=ACTION, state_action_value=STATE_ACTION_VALUE, reward=REWARD, done=DONE, terminated=TERMINATED
        )
        loss.make_value_estimator(ValueEstimators.TD0, gamma=hp.gamma)
        return loss

    def update_stages(self) -> list[UpdateStage]:
        """The critics every update, then the actor every ``policy_delay``-th (TorchRL's TD3 script)."""
        loss, hp = self.loss, self.hp
        critic = [{"params": list(loss.qvalue_network_params.values(True, True)), "lr": hp.lr_critic}]
        actor = [{"params": list(loss.actor_network_params.values(True, True)), "lr": hp.lr_actor}]
        return [
            UpdateStage("critic", self.value_terms, ("loss_qvalue",), critic),
            UpdateStage(
                "actor",
                self.actor_terms,
                ("loss_actor",),
                actor,
                policy_terms=("loss_actor",),
                every=self.algo.policy_delay,
            ),
        ]

    def value_terms(self, batch) -> TensorDict:
        loss, metadata = self.loss.value_loss(batch)
        return TensorDict({"loss_qvalue": loss, "pred_value": metadata["pred_value"]}, batch_size=[])

    def actor_terms(self, batch) -> TensorDict:
        loss, _ = self.loss.actor_loss(batch)
        return TensorDict({"loss_actor": loss}, batch_size=[])

    def target_update(self) -> SoftUpdate:
        return SoftUpdate(self.loss, tau=self.hp.tau)
