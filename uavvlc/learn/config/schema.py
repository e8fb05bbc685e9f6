"""Structured configs of the learning side (SPEC 8), registered in Hydra's ConfigStore.

``algo`` names the algorithm and its family (each family's own keys: its config, beside its class in
``uavvlc/learn/algorithms/``);
``train`` holds the hyperparameters and the budget; ``logger`` where metrics go; ``control`` and
``design`` partial control [D15] and the designs of SPEC 8b. Hydra checks keys and types against
these dataclasses when it composes (``uavvlc.learn.compose`` registers them in its ConfigStore);
:func:`uavvlc.learn.config.checks.validate_run` checks ranges and names before any work starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

from omegaconf import MISSING

from uavvlc.config import ScenarioConfig

CONF_DIR = Path(__file__).resolve().parents[3] / "conf"  # the Hydra config tree, beside the package
# the algorithms are the options of conf/algo/ (each defined there once), the paper's first
ALGORITHMS = tuple(
    sorted((p.stem for p in (CONF_DIR / "algo").glob("*.yaml")), key=lambda name: (name != "modified", name))
)


@dataclass
class AlgoConfig:
    """Which algorithm trains the agents: its name (``conf/algo/<name>.yaml``) and its family, the
    module of ``uavvlc/learn/algorithms/`` that trains it. Each family's own keys are in its config,
    a subclass of this one beside its family's class (``uavvlc/learn/algorithms/<family>.py``),
    which also says what the family can do (the capabilities below, BenchMARL's ``AlgorithmConfig``)."""

    name: str = MISSING  # the algorithm: a file of conf/algo/ (algo=<name>)
    family: str = MISSING  # the module of uavvlc/learn/algorithms/ that trains it: ddpg, sac, ppo, td3 or shac

    def rules(self, run: RunConfig) -> list[tuple[str, bool, str]]:
        """The family's checks of ``run`` as ``(key, ok, allowed)``: its own keys, and the settings
        of other groups it does not do (refused naming the pair)."""
        return []

    @classmethod
    def family_name(cls) -> str | None:
        """The family this config is the schema of (its ``family`` default; None: no family's)."""
        default = next(f.default for f in fields(cls) if f.name == "family")
        return None if default is MISSING else default

    @classmethod
    def associated_class(cls) -> type:
        """The family's ``Algorithm`` (BenchMARL's ``associated_class``)."""
        raise NotImplementedError(f"{cls.__name__} is no family's config")

    def policy_every(self) -> int:
        """The policy is stepped at every this-many-th update (a policy delay; 1: every update)."""
        return 1

    @classmethod
    def on_policy(cls) -> bool:
        """Learns from a rollout of its own policy, then drops it (the on-policy loop)."""
        return False

    @classmethod
    def batches_seeds(cls) -> bool:
        """Trains ``train.seeds`` seeds as one batch (networks stacked over seeds, each seed's numbers
        those of its run alone); else ``train.seeds`` runs them one after another."""
        return False

    @classmethod
    def needs_differentiable_env(cls) -> bool:
        """Learns through the env's physics (its actor in the env's graph, SPEC 8c)."""
        return False


@dataclass
class OnPolicyConfig(AlgoConfig):
    """The keys of the on-policy loop (``uavvlc/learn/run/on_policy.py``): a round of ``epochs``
    passes of minibatches over every ``rollout_frames`` frames collected, then the rollout dropped."""

    rollout_frames: int = 10  # frames collected (train.num_envs scenarios each) per round of updates
    epochs: int = 10  # passes over a rollout
    minibatch_size: int = 200  # decisions per update (a rollout of 800 decisions: 4 updates an epoch)

    @classmethod
    def on_policy(cls) -> bool:
        return True


@dataclass
class TrainConfig:
    """Hyperparameters and budget. The defaults are ``train=quick`` (the README's main job);
    ``train=standard`` (conf/train/standard.yaml) is the budget experiments are judged at here,
    ``train=paper`` SPEC 8's."""

    total_decisions: int = 20_000  # env steps summed over the B scenarios
    num_envs: int = 8  # B scenarios collected side by side; one collector batch is one frame of each
    init_random_decisions: int = 800  # uniform random actions first, to seed the buffer
    updates_per_decision: float = 0.25  # paper: 1
    batch_size: int = 64  # transitions per update (off-policy); per minibatch (PPO)
    buffer_size: int = 50_000  # replay buffer capacity, transitions (off-policy families)
    actor_hidden: list[int] = field(default_factory=lambda: [64, 64])  # hidden widths of each agent's actor MLP
    # hidden widths of the local critics Q_f (and of the SAC, PPO and SHAC critics)
    local_critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    global_critic_hidden: list[int] = field(default_factory=lambda: [128, 64])  # of the global critics Q_G
    # Adam's step size of the actors; this and the next three: the best trial of docs/results/tuning/
    lr_actor: float = 9e-5
    lr_critic: float = 3.4e-4  # Adam's step size of every critic
    gamma: float = 0.99  # discount per decision
    # n-step value targets (beyond SPEC 8's one-step ones; 1: the paper's): every backup reaches
    # n decisions ahead (uavvlc/learn/designs/nstep.py)
    n_step: int = 1
    tau: float = 0.0055  # Polyak factor of the target networks, per update
    exploration_sigma_init: float = 0.32  # std of the Gaussian action noise at the start (action units)
    exploration_sigma_end: float = 0.05  # its value after exploration_anneal_fraction of the run
    exploration_anneal_fraction: float = 0.6  # of total_decisions
    # c of c * mean(x^2) on the actors' pre-tanh outputs x, added to the actor loss (beyond SPEC 8;
    # 0: off). Saturated actions pass almost no gradient (docs/results/tuning/)
    actor_saturation_penalty: float = 0.0
    # decisions of training (summed over the B scenarios, as total_decisions) between periodic
    # evaluations: the same number of evaluations whatever scenario.decisions_per_frame
    eval_every_decisions: int = 2_000
    eval_envs: int = 8  # held-out scenarios of the periodic evaluations (whole episodes, [D14])
    final_eval_envs: int = 32  # held-out scenarios of the final evaluation and the references [D14]
    eval_seed: int = 10_000  # held-out seeds start here, far from the training seeds
    checkpoint_every_decisions: int = 1_600  # decisions (as eval_every_decisions) between periodic checkpoints
    # the periodic checkpoints also kept as checkpoints/frame_<F>.pt, the newest this many (0: last.pt only)
    checkpoint_keep: int = 0
    # false: checkpoints leave the replay buffer out (at budget=standard on E4's 5 UAVs about 450 MB a
    # seed); they evaluate as any, and a resume from one refills an empty buffer (not the uninterrupted numbers)
    checkpoint_replay: bool = True
    device: str = "cpu"  # cpu or cuda (cuda:N); the networks, buffers and envs live there
    # torch threads; 0 leaves torch's default (every core). One: a second thread hardly speeds up
    # this project's small ops, and one leaves a 2-core machine's second core to the evaluation worker
    threads: int = 1
    # the periodic evaluations and the final evaluation's references (heuristic, ceiling, random)
    # computed in a worker process beside training, on cores of its own (uavvlc/learn/evaluation/worker.py):
    # the same numbers; not started where the run's threads and the worker's outnumber the cores
    evaluation_worker: bool = True
    # the final evaluation's references read from (and written to) a cache keyed by all they depend
    # on: the scenario, control, held-out scenarios, device, threads and the code
    # (uavvlc/learn/evaluation/reference_cache.py; $UAVVLC_CACHE_DIR, else ~/.cache/uavvlc)
    reference_cache: bool = True
    # independent runs of seeds seed .. seed + seeds - 1 in one process, their envs stepped as one
    # batch and their networks stacked (Experiment.of_seeds, uavvlc/learn/run/experiment.py); one run folder per seed
    seeds: int = 1


@dataclass
class LoggerConfig:
    """Where a run's rows go: ``metrics.csv`` always, and the dashboards switched on here (``logger=wandb``,
    ``logger=tensorboard``, or several: ``logger=[csv,wandb,tensorboard]``; docs/usage.md, "Dashboards")."""

    wandb: bool = False  # a wandb run, files under the run folder's wandb/ (wandb sync to upload)
    tensorboard: bool = False  # a TensorBoard run under the run folder's tensorboard/
    project: str = "uavvlc"  # the wandb project
    # at each periodic evaluation a GIF of its first scenario's episode (from above and the side) in the
    # run folder's videos/ and in the open dashboards (uavvlc/learn/evaluation/video.py)
    video: bool = False
    wandb_mode: str = "offline"  # offline by default: no network needed

    def dashboards(self) -> list[str]:
        """The dashboards switched on, in a fixed order."""
        return [name for name in ("wandb", "tensorboard") if getattr(self, name)]


@dataclass
class ControlConfig:
    """[D15] Who chooses each part of the UAVs' action: ``agents`` (the learned policy) or ``heuristic``."""

    motion: str = "agents"  # the frame-level u_acc
    allocation: str = "agents"  # the slot-level u_assoc and u_pow


WAYPOINTS = ("none", "uav", "users", "cone")
RESIDUAL_BASES = ("none", "heuristic", "ceiling")
RESIDUAL_MOTIONS = ("command", "target")


@dataclass
class DesignConfig:
    """Learning designs beyond the paper's flat one (SPEC 8b), each an option over every algorithm;
    the defaults are the paper's design (docs/training.md, "Designs")."""

    # the motion action as a hover target flown by the heuristic's controller: "uav" (an offset
    # from the UAV, waypoint_range m per unit on every axis) or "users" (an offset from the UAV's
    # cluster of users, the heuristic's, waypoint_range m per unit, and an altitude in [z_min, z_max])
    # or "cone" (as users, the horizontal offset in units of the cone's ground radius at that altitude)
    waypoint: str = "none"
    waypoint_range: float = 25.0  # m per unit of the waypoint command
    # each user's offset from the UAV and how far outside its cone it is, appended to the observation
    relative_features: bool = False
    # DDPGfD / TD3+BC: this many decisions of the heuristic (summed over the scenarios), in the
    # agents' action space, collected before training: executed with Gaussian noise
    # (demonstration_noise) into the replay, and their clean actions in a replay of their own for a
    # behaviour-cloning term bc_weight * mean ||pi(o) - a_demo||^2 in the actor loss
    demonstrations: int = 0
    demonstration_noise: float = 0.3  # std of the Gaussian noise on the executed demonstrations
    bc_weight: float = 0.0  # the behaviour-cloning term's weight in the actor loss (0: off)
    # TD3+BC's normalised weight (Fujimoto and Gu 2021): the actor's Q term scaled by
    # bc_alpha / mean|Q| (detached), so bc_weight weighs the cloning against a Q term of unit size; null: off
    bc_alpha: float | None = None
    # RLPD (Ball et al. 2023): the demonstrations' transitions in a replay of their own, every batch
    # half from it and half from the learner's replay (TorchRL's ReplayBufferEnsemble, sample_from_all)
    symmetric_sampling: bool = False
    # LayerNorm (no affine part) after every hidden layer of the critics (RLPD: it bounds how far a
    # critic extrapolates beyond the data's actions)
    critic_layer_norm: bool = False
    # residual learning over a base controller (SPEC 8b, revision 5; Silver et al. 2018): "heuristic"
    # or "ceiling"; the agents' action a is a correction, the executed part clip(base + residual_scale a),
    # the base's action appended to the observation (uavvlc/learn/designs/residual.py)
    residual: str = "none"
    residual_scale: float = 0.3  # beta of clip(base + beta a)
    residual_base_margin: float | None = None  # the heuristic base's coverage margin (m); None: its own
    # what the motion correction changes: "command" (the base's acceleration command, as the
    # allocation's) or "target" (the heuristic's hover target, residual_target_range m a unit, flown by its controller)
    residual_motion: str = "command"
    residual_target_range: float = 5.0  # m of the hover target per unit of the correction (residual_motion=target)
    # the safeguards of residual learning (any design, any family that has the term):
    residual_init: float = 0.01  # with a residual: the actors' last layer scaled by this at the start (near 0)
    critic_burn_in: int = 0  # updates of the critics alone, the actors frozen, before the actors learn
    action_penalty: float = 0.0  # lambda of lambda * mean ||a||^2 of the actors' (mean) action, in the actor loss
    # jump-start RL (Uchendu et al. 2022): the heuristic flies each training episode's first frames,
    # the learner the rest; the guide's share shrinks in jump_start_stages steps from the whole
    # episode to none, a step after each episode within jump_start_tolerance of the all-guide one's
    # reward (uavvlc/learn/designs/jump_start.py); evaluations are the learner's alone
    jump_start: bool = False
    jump_start_stages: int = 5  # steps from the guide flying the whole episode to none
    jump_start_tolerance: float = 0.05  # relative drop of the episode's reward that a step may cost


@dataclass
class RunConfig:
    scenario: ScenarioConfig = MISSING
    algo: AlgoConfig = MISSING
    train: TrainConfig = MISSING
    logger: LoggerConfig = MISSING
    control: ControlConfig = field(default_factory=ControlConfig)
    design: DesignConfig = field(default_factory=DesignConfig)
    seed: int = 0  # the run's seed: initial weights, exploration, the training scenarios' streams
    experiment: str | None = None  # the conf/experiment/ sweep this run belongs to
    resume: str | None = None  # a checkpoint file to continue from
    progress: bool = True  # a progress bar with reward, rate and power


def run_frames(run: RunConfig) -> int:
    """The frames a run trains: ``train.total_decisions`` in frames of ``train.num_envs`` scenarios x
    ``scenario.decisions_per_frame`` decisions, at least one (0: those keys are not positive)."""
    per_frame = run.train.num_envs * run.scenario.decisions_per_frame
    return max(1, run.train.total_decisions // per_frame) if per_frame > 0 else 0


def short_dirname(text: str, limit: int = 100) -> str:
    """A folder name from ``hydra.job.override_dirname``, cut (with a hash) to stay under file-name limits."""
    if len(text) <= limit:
        return text
    import hashlib

    return f"{text[: limit - 9]}_{hashlib.sha1(text.encode()).hexdigest()[:8]}"
