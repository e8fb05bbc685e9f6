"""The paper's family (SPEC 8): ``modified``, ``modified_team``, ``maddpg``, ``dec_maddpg``, ``ddpg``.

One loss module for the five (:class:`~uavvlc.learn.algorithms.ddpg_loss.MultiAgentDDPGLoss`, what
tells them apart is which critics exist: ``conf/algo/<name>.yaml``), two optimizer steps per update
(the critics every update, the actors every ``policy_delay``-th, the soft targets after them),
TorchRL's Gaussian exploration annealed over the run, and the SPEC 8b demonstrations' behaviour-
cloning term. Seeds batch: each seed's initial weights those of its single run, each seed's random
draws (exploration, TD3's target smoothing) from its own stream.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from uavvlc.learn.algorithms.base import Algorithm, UpdateStage
from uavvlc.learn.algorithms.ddpg_loss import MultiAgentDDPGLoss
from uavvlc.learn.algorithms.exploration import GaussianExploration
from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate
from uavvlc.learn.config import AlgoConfig, RunConfig
from uavvlc.learn.config.rules import replay_rules
from uavvlc.learn.networks.ddpg import make_actor, make_global_critic, make_local_critic
from uavvlc.learn.networks.stacked import seed_means
from uavvlc.learn.records import checkpoint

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
    target_noise_clip: float = 0.5  # the smoothing noise's clip

    def policy_every(self) -> int:
        return self.policy_delay

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        return [
            ("algo.critic", self.critic in CRITICS, f"one of {list(CRITICS)}"),
            ("algo.policy_delay", self.policy_delay >= 1, "an integer >= 1"),
            ("algo.target_noise", self.target_noise >= 0, "a number >= 0"),
            ("algo.target_noise_clip", self.target_noise_clip >= 0, "a number >= 0"),
            *replay_rules(run),
        ]

    @classmethod
    def associated_class(cls) -> type[Algorithm]:
        return DdpgFamily

    @classmethod
    def batches_seeds(cls) -> bool:
        return True


def build_loss(
    env,
    algo: DdpgConfig,
    hp,
    split=None,
    *,
    actor=None,
    bc_weight: float = 0.0,
    seeds: int = 1,
    noise_generator=None,
    critic_layer_norm: bool = False,
    bc_alpha: float | None = None,
) -> MultiAgentDDPGLoss:
    """The algorithm's critics over ``actor`` (None: an actor built here), wrapped in the one loss module.

    ``env``: the env the actors act in (under partial control [D15] a
    :class:`~uavvlc.learn.designs.env.ControlledEnv`, whose action spec is the agents' part, and
    ``split`` says which part that is). ``seeds``: that many runs' networks stacked;
    ``noise_generator``: the seeds' streams for the target smoothing (None: torch's global).
    ``critic_layer_norm``: LayerNorm in every critic (RLPD); ``bc_alpha``: TD3+BC's normalised
    weight of the Q term."""
    if actor is None:
        actor = make_actor(env, hp.actor_hidden, joint=algo.critic == "joint", seeds=seeds)
    norm = {"seeds": seeds, "layer_norm": critic_layer_norm}
    local_critic = make_local_critic(env, hp.local_critic_hidden, algo.critic, **norm)
    global_critic = make_global_critic(env, hp.global_critic_hidden, **norm) if algo.twin_global_critic else None
    twin = make_local_critic(env, hp.local_critic_hidden, algo.critic, **norm) if algo.twin_local_critic else None
    return MultiAgentDDPGLoss(
        actor,
        local_critic,
        global_critic,
        algo,
        gamma=hp.gamma,
        local_critic_twin=twin,
        saturation_penalty=hp.actor_saturation_penalty,
        split=split,
        bc_weight=bc_weight,
        bc_alpha=bc_alpha,
        n_step=hp.n_step,
        noise_generator=noise_generator,
    )


def ddpg_stages(loss: MultiAgentDDPGLoss, algo: DdpgConfig, hp, demonstrations=None) -> list[UpdateStage]:
    """The critics' step (every update, ``train.lr_critic``), then the actors' (every
    ``policy_delay``-th, after the critics', ``train.lr_actor``; with ``demonstrations``, a replay of
    them, each actor update draws a batch of ``train.batch_size`` for the behaviour-cloning term)."""

    def actor_loss(batch: TensorDictBase) -> TensorDictBase:
        demos = None if demonstrations is None else demonstrations.sample(hp.batch_size)
        return loss.actor_loss(batch, demos)

    critics = ("loss_local_critic", *(["loss_global_critic"] if loss.has_global else []))
    return [
        UpdateStage("critic", loss.critic_loss, critics, [{"params": loss.critic_parameters(), "lr": hp.lr_critic}]),
        UpdateStage(
            "actor",
            actor_loss,
            ("loss_actor",),
            [{"params": loss.actor_parameters(), "lr": hp.lr_actor}],
            policy_terms=("loss_actor",),
            every=algo.policy_delay,
        ),
    ]


class DdpgFamily(GaussianExploration, Algorithm):
    """The paper's five algorithms; see the module docstring."""

    def __init__(self, run, env, anneal_frames: int, seeds: list[int] | None = None):
        super().__init__(run, env, anneal_frames, seeds)
        design = run.design
        # the behaviour-cloning term's replay of clean demonstrations (demonstrations: a single run's)
        self.demonstrations = None
        if design.demonstrations and design.bc_weight:
            self.demonstrations = TensorDictReplayBuffer(
                storage=LazyTensorStorage(max(1, design.demonstrations), device=env.device)
            )

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_actor(env, run.train.actor_hidden, joint=run.algo.critic == "joint", seeds=seeds)

    def make_loss(self, actor, seeds: int, streams) -> MultiAgentDDPGLoss:
        design = self.run.design
        return build_loss(
            self.env,
            self.algo,
            self.hp,
            self.split,
            actor=actor,
            bc_weight=design.bc_weight if seeds == 1 else 0.0,
            seeds=seeds,
            noise_generator=streams,
            critic_layer_norm=self.critic_layer_norm,
            bc_alpha=design.bc_alpha,
        )

    def update_stages(self) -> list[UpdateStage]:
        return ddpg_stages(self.loss, self.algo, self.hp, self.demonstrations)

    def target_update(self) -> SoftTargetUpdate:
        return SoftTargetUpdate(self.loss, tau=self.hp.tau)

    def demonstrations_collected(self, data: TensorDictBase) -> None:
        """The demonstrations' clean actions (and observations) for the behaviour-cloning term."""
        if self.demonstrations is not None:
            keys = self.loss.tensor_keys
            self.demonstrations.extend(data.select(keys.observation, keys.demonstration_action).reshape(-1))

    def summarize(self, terms: TensorDictBase) -> list[dict[str, float]]:
        """Per seed (every entry seed-major on dim 0). A single run's ddpg holds its joint critic's
        value expanded to every agent (:attr:`MultiAgentDDPGLoss.expanded_outputs`), the stacked one
        copied: each seed's block is expanded again from its first row, so that its mean sums in a
        single run's order; one seed's entries are the whole tensors' means, as they always were."""
        if self.seeds == 1:
            return [{key: value.float().mean().item() for key, value in terms.items()}]
        means = {}
        for key, value in terms.items():
            value = value.float()
            if key in self.loss.expanded_outputs:
                blocks = [block[:1].expand_as(block) for block in value.chunk(self.seeds)]
                means[key] = [block.mean().item() for block in blocks]
            else:
                means[key] = seed_means(value, self.seeds).tolist()
        return [{key: values[k] for key, values in means.items()} for k in range(self.seeds)]

    # -- checkpoints -----------------------------------------------------------------------------
    def required_keys(self) -> list[str]:
        return [*super().required_keys(), *(["demonstrations"] if self.demonstrations is not None else [])]

    def state_dict(self) -> dict:
        demonstrations = self.demonstrations
        kept = None if demonstrations is None else checkpoint.buffer_state(demonstrations)
        return {**super().state_dict(), "demonstrations": kept}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        if self.demonstrations is not None:
            checkpoint.load_buffer_state(self.demonstrations, state["demonstrations"])
