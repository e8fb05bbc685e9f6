"""Learning through the physics (SPEC 8c): SHAC (Xu et al. ICLR 2022) and APG (Brax's analytic
policy gradient, whole episodes), ``algo=shac`` and ``algo=apg``.

Per UAV a deterministic tanh actor (the paper's family's) flies and, under full control, allocates;
the analytic-gradient loop (:mod:`uavvlc.learn.run.analytic`) rolls the differentiable env
(``scenario.differentiable``, set for these runs) ``algo.window_frames`` frames with the actor in
the graph and steps the actor on the window's return (:class:`~.shac_loss.ShacLoss`), its gradient
clipped to ``algo.max_grad_norm``; then ``algo.critic_iterations`` passes of
``algo.critic_minibatches`` minibatches regress the value critic ``V_f(o_f)`` on TD(lambda)
targets (``train.gamma``, ``algo.lmbda``) of the window, and the target critic follows
(``algo.target_tau``). APG is the same with a window of the whole episode: its critic is never
read (no state follows an episode's last). The env's surrogate gradients (``scenario.surrogate``)
stand in at the model's steps. Seeds run one after another (``train.seeds``).
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.objectives import ValueEstimators

from uavvlc.env.surrogate import Temperatures
from uavvlc.learn.algorithms.base import Algorithm, UpdateStage
from uavvlc.learn.algorithms.exploration import GaussianExploration
from uavvlc.learn.algorithms.shac_loss import ShacLoss
from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate
from uavvlc.learn.config import AlgoConfig, RunConfig
from uavvlc.learn.config.rules import not_done_by
from uavvlc.learn.networks.ddpg import make_actor
from uavvlc.learn.networks.probabilistic import make_v_critic

#: what the analytic-gradient loop does not do (the off-policy designs, the action transforms)
NOT_DONE = (
    "design.demonstrations",
    "design.bc_weight",
    "design.critic_burn_in",
    "design.action_penalty",
    "design.jump_start",
)
ACTOR_TERMS = ("loss_actor", "loss_saturation")  # the second with train.actor_saturation_penalty


@dataclass
class ShacConfig(AlgoConfig):
    """SHAC / APG: the actor through a window of the differentiable env, a value critic for its tail."""

    family: str = "shac"
    # h: frames per window (10 decisions each); null: the whole episode (scenario.frames_per_episode), APG
    window_frames: int | None = 10
    lmbda: float = 0.95  # TD(lambda) of the critic's targets
    critic_iterations: int = 8  # passes over a window's transitions
    critic_minibatches: int = 4  # minibatches per pass
    target_tau: float = 0.2  # target critic <- (1 - tau) target + tau critic, after each window
    max_grad_norm: float = 1.0  # of the actor's and the critic's gradients
    # TorchRL's Gaussian noise on the windows' actions (train.exploration_sigma_*, annealed), its
    # gradient the action's (SHAC's actor is stochastic; false: the users' motion is all the noise)
    exploration: bool = False
    # the env's surrogate temperatures annealed geometrically from scenario.surrogate's toward this
    # (cosine units) over train.exploration_anneal_fraction of the run, then held; null: not annealed
    temperature_end: float | None = None

    def window(self, frames_per_episode: int) -> int:
        """The frames of one window: ``window_frames``, or the episode's."""
        return frames_per_episode if self.window_frames is None else self.window_frames

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        frames = run.scenario.frames_per_episode
        return [
            (
                "algo.window_frames",
                self.window_frames is None or (self.window_frames >= 1 and frames % self.window_frames == 0),
                f"null (the episode) or a divisor of scenario.frames_per_episode={frames} (windows end where "
                "episodes do)",
            ),
            ("algo.lmbda", 0 <= self.lmbda <= 1, "a number in [0, 1]"),
            ("algo.critic_iterations", self.critic_iterations >= 1, "an integer >= 1"),
            ("algo.critic_minibatches", self.critic_minibatches >= 1, "an integer >= 1"),
            ("algo.target_tau", 0 < self.target_tau <= 1, "a number in (0, 1]"),
            ("algo.max_grad_norm", self.max_grad_norm > 0, "a number > 0"),
            (
                "algo.temperature_end",
                self.temperature_end is None or self.temperature_end > 0,
                "null (not annealed) or a number > 0 (cosine units)",
            ),
            ("train.n_step", run.train.n_step == 1, f"1 with algo={self.name} (the window is its horizon)"),
            ("design.waypoint", run.design.waypoint == "none", f"'none' with algo={self.name} (not in its graph)"),
            ("design.residual", run.design.residual == "none", f"'none' with algo={self.name} (learns from scratch)"),
            *not_done_by(self, run, NOT_DONE),
        ]

    @classmethod
    def associated_class(cls) -> type[Algorithm]:
        return ShacFamily

    @classmethod
    def needs_differentiable_env(cls) -> bool:
        return True


class ShacFamily(GaussianExploration, Algorithm):
    """shac and apg; see the module docstring."""

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_actor(env, run.train.actor_hidden, joint=False, seeds=seeds)

    def make_loss(self, actor, seeds: int, streams) -> ShacLoss:
        critic = make_v_critic(self.env, self.hp.local_critic_hidden, False, self.critic_layer_norm, seeds)
        loss = ShacLoss(actor, critic, gamma=self.hp.gamma, saturation_penalty=self.hp.actor_saturation_penalty)
        return loss.make_value_estimator(ValueEstimators.TDLambda, gamma=self.hp.gamma, lmbda=self.algo.lmbda)

    def update_stages(self) -> list[UpdateStage]:
        """The actor's step on a window (first), the critic's on a minibatch of its transitions."""
        loss, hp, clip = self.loss, self.hp, self.algo.max_grad_norm
        actor = [{"params": list(loss.actor_network.parameters()), "lr": hp.lr_actor}]
        critic = [{"params": list(loss.critic_network.parameters()), "lr": hp.lr_critic}]
        return [
            UpdateStage("actor", loss.actor_loss, ACTOR_TERMS, actor, policy_terms=ACTOR_TERMS, max_grad_norm=clip),
            UpdateStage("critic", loss.critic_loss, ("loss_critic",), critic, max_grad_norm=clip),
        ]

    def target_update(self):
        return SoftTargetUpdate(self.loss, self.algo.target_tau)

    def collection_policy(self):
        if not self.algo.exploration:
            return self.actor  # deterministic: the users' motion is the randomness a window averages over
        return TensorDictSequential(self.actor, self.noise)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.anneal_temperatures(int(state["progress"]["frame"]))

    def frame_done(self, frame: int) -> None:
        super().frame_done(frame)
        self.anneal_temperatures(frame)

    def anneal_temperatures(self, frame: int) -> None:
        """The training env's surrogate temperatures after ``frame`` frames (``algo.temperature_end``)."""
        end = self.algo.temperature_end
        if end is None:
            return
        done = min(1.0, frame / self.anneal_frames)
        start = Temperatures.of(self.run.scenario.surrogate)
        physics = getattr(self.env, "base_env", self.env)  # under partial control, the env it wraps
        physics.temperatures = Temperatures(
            *(None if tau is None else tau * (end / tau) ** done for tau in (start.field_of_view, start.outage)),
            start.outage_hedge,
        )

    def frame_metrics(self) -> dict[str, float]:
        metrics = super().frame_metrics() if self.algo.exploration else {}
        if self.algo.temperature_end is not None:
            temperatures = getattr(self.env, "base_env", self.env).temperatures
            metrics |= {"surrogate_outage_temperature": temperatures.outage or 0.0}
        return metrics

    def process_batch(self, data: TensorDictBase) -> TensorDictBase:
        """A window's transitions ``[B, H]`` with their critic targets (TD(lambda), the target critic)."""
        return self.loss.value_targets(data)
