"""Structured configs of the learning side (SPEC 8), registered in Hydra's ConfigStore.

``algo`` says *which* critics exist and what each learns (the four algorithms differ only there);
``train`` holds the hyperparameters and the budget; ``logger`` where metrics go. Hydra checks
keys and types against these dataclasses when it composes; :func:`validate_run` checks ranges
and names before any work starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import MISSING, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig, non_finite_problems
from uavvlc.env.actions import CONTROLLERS, ControlSplit

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"  # the Hydra config tree, beside the package
# the algorithms are the options of conf/algo/ (each defined there once), the paper's first
ALGORITHMS = tuple(
    sorted((p.stem for p in (CONF_DIR / "algo").glob("*.yaml")), key=lambda name: (name != "modified", name))
)
CRITICS = ("decentralized", "centralized", "joint")
POSITIVE_TRAIN_INTEGERS = (
    "total_decisions",
    "num_envs",
    "batch_size",
    "buffer_size",
    "eval_every_frames",
    "eval_envs",
    "final_eval_envs",
    "checkpoint_every_frames",
)
MAX_UPDATES_PER_DECISION = 64  # a frame of 8 scenarios x 10 decisions then owes at most 5,120 updates
LOGGERS = ("csv", "wandb", "tensorboard")
MAX_SEED = 2**63  # torch's generators take a signed 64-bit seed
SEEDS = "an integer in [0, 2**63)"


@dataclass
class AlgoConfig:
    """One of the four algorithms of SPEC 8, as a configuration of the one loss module.

    What tells the algorithms apart is set in their ``conf/algo/<name>.yaml`` (``MISSING`` here);
    the TD3 target smoothing of the global critics is SPEC 8's for every algorithm that has them.
    """

    name: str = MISSING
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


@dataclass
class TrainConfig:
    """Hyperparameters and budget. The defaults are ``train=quick`` (the README's main job);
    ``train=standard`` (conf/train/standard.yaml) is the budget experiments are judged at here,
    ``train=paper`` SPEC 8's."""

    total_decisions: int = 20_000  # env steps summed over the B scenarios
    num_envs: int = 8  # B scenarios collected side by side; one collector batch is one frame of each
    init_random_decisions: int = 800  # uniform random actions first, to seed the buffer
    updates_per_decision: float = 0.25  # paper: 1
    batch_size: int = 64
    buffer_size: int = 50_000
    actor_hidden: list[int] = field(default_factory=lambda: [64, 64])
    local_critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    global_critic_hidden: list[int] = field(default_factory=lambda: [128, 64])
    lr_actor: float = 9e-5  # this and the next three: the best trial of docs/results/tuning/
    lr_critic: float = 3.4e-4
    gamma: float = 0.99
    # n-step value targets (beyond SPEC 8's one-step ones; 1: the paper's): every backup reaches
    # n decisions ahead (uavvlc/learn/nstep.py)
    n_step: int = 1
    tau: float = 0.0055
    exploration_sigma_init: float = 0.32
    exploration_sigma_end: float = 0.05
    exploration_anneal_fraction: float = 0.6  # of total_decisions
    # c of c * mean(x^2) on the actors' pre-tanh outputs x, added to the actor loss (beyond SPEC 8;
    # 0: off). Saturated actions pass almost no gradient (docs/results/tuning/)
    actor_saturation_penalty: float = 0.0
    eval_every_frames: int = 25  # frames (of N slots) of training between periodic evaluations
    eval_envs: int = 8  # held-out scenarios of the periodic evaluations (whole episodes, [D14])
    final_eval_envs: int = 32  # held-out scenarios of the final evaluation and the references [D14]
    eval_seed: int = 10_000  # held-out seeds start here, far from the training seeds
    checkpoint_every_frames: int = 20
    device: str = "cpu"
    # torch threads; 0 leaves torch's default (every core). One: a second thread hardly speeds up
    # this project's small ops, and one leaves a 2-core machine's second core to the evaluation worker
    threads: int = 1
    # the periodic evaluations and the final evaluation's references (heuristic, ceiling, random)
    # computed in a worker process beside training, on cores of its own (uavvlc/learn/evaluation_worker.py):
    # the same numbers; not started where the run's threads and the worker's outnumber the cores
    evaluation_worker: bool = True
    # independent runs of seeds seed .. seed + seeds - 1 in one process, their envs stepped as one
    # batch and their networks stacked (uavvlc/learn/seed_batch.py); one run folder per seed
    seeds: int = 1


@dataclass
class LoggerConfig:
    backend: str = "csv"  # csv (always written), wandb, tensorboard
    project: str = "uavvlc"
    wandb_mode: str = "offline"  # offline by default: no network needed


@dataclass
class ControlConfig:
    """[D15] Who chooses each part of the UAVs' action: ``agents`` (the learned policy) or ``heuristic``."""

    motion: str = "agents"  # the frame-level u_acc
    allocation: str = "agents"  # the slot-level u_assoc and u_pow


WAYPOINTS = ("none", "uav", "users", "cone")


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
    demonstration_noise: float = 0.3
    bc_weight: float = 0.0


@dataclass
class RunConfig:
    scenario: ScenarioConfig = MISSING
    algo: AlgoConfig = MISSING
    train: TrainConfig = MISSING
    logger: LoggerConfig = MISSING
    control: ControlConfig = field(default_factory=ControlConfig)
    design: DesignConfig = field(default_factory=DesignConfig)
    seed: int = 0
    experiment: str | None = None  # the conf/experiment/ sweep this run belongs to
    resume: str | None = None  # a checkpoint file to continue from
    progress: bool = True


def load_group_option(group: str, name: str, schema: type):
    """``conf/<group>/<name>.yaml`` merged onto its dataclass ``schema``, as Hydra composes it.

    For code outside Hydra (the benchmark, tests) that needs the same values; the option's own
    ``defaults`` list (its schema, overrides of other groups) is left out.
    """
    path = CONF_DIR / group / f"{name}.yaml"
    if not path.is_file():
        options = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        raise ConfigError(f"{group}={name!r}: allowed one of {options}")
    node = OmegaConf.load(path)
    node.pop("defaults", None)
    if path.read_text().startswith("# @package _global_"):  # the option sets other groups' keys too
        node = node[group]
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))


def short_dirname(text: str, limit: int = 100) -> str:
    """A folder name from ``hydra.job.override_dirname``, cut (with a hash) to stay under file-name limits."""
    if len(text) <= limit:
        return text
    import hashlib

    return f"{text[: limit - 9]}_{hashlib.sha1(text.encode()).hexdigest()[:8]}"


def register_configs() -> None:
    """The structured configs in Hydra's ConfigStore and the ``short_dirname`` resolver of ``conf/``."""
    from hydra.core.config_store import ConfigStore

    OmegaConf.register_new_resolver("short_dirname", short_dirname, replace=True)

    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunConfig)
    cs.store(group="scenario", name="scenario_schema", node=ScenarioConfig)
    cs.store(group="algo", name="algo_schema", node=AlgoConfig)
    cs.store(group="train", name="train_schema", node=TrainConfig)
    cs.store(group="logger", name="logger_schema", node=LoggerConfig)


def control_split(control: ControlConfig, scenario: ScenarioConfig) -> ControlSplit:
    """The action's split between the agents and the heuristic [D15] (a ConfigError names a bad value)."""
    try:
        return ControlSplit(scenario.num_users, control.motion, control.allocation)
    except ValueError as err:
        raise ConfigError(f"invalid control config: {err}") from None


def validate_run(run: RunConfig) -> RunConfig:
    """Raise one ConfigError naming every bad key and its allowed values."""
    problems = non_finite_problems(run.algo, "algo.") + non_finite_problems(run.train, "train.")
    problems += non_finite_problems(run.design, "design.")
    rules = (
        ("seed", 0 <= run.seed < MAX_SEED, SEEDS),
        *_algo_rules(run.algo),
        *_train_rules(run.train),
        *_logger_rules(run.logger),
        *_control_rules(run.control),
        *_design_rules(run.design, run.control),
        *_seeds_rules(run),
    )
    for key, ok, allowed in rules:
        if not ok and not any(p.startswith(f"{key}=") for p in problems):
            value = run
            for name in key.split("."):
                value = getattr(value, name)
            problems.append(f"{key}={list(value) if isinstance(value, list | tuple) else value!r}: allowed {allowed}")
    if problems:
        raise ConfigError("invalid run config:\n  " + "\n  ".join(problems))
    return run


def not_batched(run: RunConfig) -> list[str]:
    """The settings of ``run`` that a batched run (``train.seeds > 1``) does not do (yet): with any
    of them its seeds run one job each (the ladder and the experiments fall back to a seed list)."""
    settings = ["design.demonstrations"] if run.design.demonstrations else []
    return settings + ([f"logger.backend={run.logger.backend!r}"] if run.logger.backend != "csv" else [])


def _seeds_rules(run: RunConfig) -> list[tuple[str, bool, str]]:
    """``train.seeds``: how many, and what a batched run does not do (yet)."""
    seeds = run.train.seeds
    unbatched = not_batched(run)
    return [
        ("train.seeds", seeds >= 1, "an integer >= 1"),
        (
            "train.seeds",
            run.seed + seeds <= MAX_SEED,
            f"at most 2**63 - seed={run.seed} (the seeds are seed, seed + 1, ...)",
        ),
        ("train.seeds", seeds == 1 or not unbatched, f"1 with {', '.join(unbatched)} (not batched)"),
        ("train.seeds", seeds == 1 or not run.resume, "1 with resume= (a batched run resumes seed by seed)"),
    ]


def _algo_rules(algo: AlgoConfig) -> list[tuple[str, bool, str]]:
    return [
        ("algo.name", algo.name in ALGORITHMS, f"one of {list(ALGORITHMS)}"),
        ("algo.critic", algo.critic in CRITICS, f"one of {list(CRITICS)}"),
        ("algo.policy_delay", algo.policy_delay >= 1, "an integer >= 1"),
        ("algo.target_noise", algo.target_noise >= 0, "a number >= 0"),
        ("algo.target_noise_clip", algo.target_noise_clip >= 0, "a number >= 0"),
    ]


def _train_rules(hp: TrainConfig) -> list[tuple[str, bool, str]]:
    rules = [(f"train.{key}", getattr(hp, key) >= 1, "an integer >= 1") for key in POSITIVE_TRAIN_INTEGERS]
    sizes = {key: list(getattr(hp, key)) for key in ("actor_hidden", "local_critic_hidden", "global_critic_hidden")}
    rules += [
        (f"train.{key}", len(value) >= 1 and all(s >= 1 for s in value), "a non-empty list of integers >= 1")
        for key, value in sizes.items()
    ]
    return rules + [
        ("train.init_random_decisions", hp.init_random_decisions >= 0, "an integer >= 0"),
        ("train.eval_seed", 0 <= hp.eval_seed < MAX_SEED, SEEDS),
        ("train.device", device_problem(hp.device, check_available=False) is None, DEVICES),
        ("train.batch_size", hp.batch_size <= hp.buffer_size, f"at most train.buffer_size={hp.buffer_size}"),
        (
            "train.updates_per_decision",
            0 <= hp.updates_per_decision <= MAX_UPDATES_PER_DECISION,
            f"a number in [0, {MAX_UPDATES_PER_DECISION}] (the work per frame must be bounded)",
        ),
        ("train.lr_actor", hp.lr_actor > 0, "a number > 0"),
        ("train.lr_critic", hp.lr_critic > 0, "a number > 0"),
        ("train.gamma", 0 <= hp.gamma <= 1, "a number in [0, 1]"),
        ("train.n_step", hp.n_step >= 1, "an integer >= 1 (1: one-step targets)"),
        ("train.tau", 0 < hp.tau <= 1, "a number in (0, 1]"),
        (
            "train.exploration_sigma_end",
            hp.exploration_sigma_init >= hp.exploration_sigma_end >= 0,
            f"a number in [0, exploration_sigma_init={hp.exploration_sigma_init}]",
        ),
        ("train.exploration_anneal_fraction", 0 < hp.exploration_anneal_fraction <= 1, "a number in (0, 1]"),
        ("train.actor_saturation_penalty", hp.actor_saturation_penalty >= 0, "a number >= 0 (0: off)"),
        ("train.threads", hp.threads >= 0, "an integer >= 0 (0: torch's default)"),
    ]


DEVICES = "cpu, cuda or cuda:N"


def device_problem(device: str, check_available: bool = True) -> str | None:
    """Why torch cannot run on ``device`` (None: it can). ``check_available``: also whether this
    machine has it (not for a checkpoint's config: a GPU run is evaluated on a CPU too)."""
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        parsed = None
    if parsed is None or parsed.type not in ("cpu", "cuda"):
        return f"allowed {DEVICES}"
    if parsed.type == "cpu" or not check_available:
        return None
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        return "allowed cpu: torch.cuda.is_available() is False on this machine"
    if parsed.index is not None and parsed.index >= count:
        return f"allowed cpu, cuda or cuda:0 to cuda:{count - 1} ({count} CUDA device(s) here)"
    return None


def check_device(key: str, device: str) -> None:
    """A ConfigError naming ``key`` unless this machine can run torch on ``device``."""
    problem = device_problem(device)
    if problem:
        raise ConfigError(f"{key}={device!r}: {problem}")


def _control_rules(control: ControlConfig) -> list[tuple[str, bool, str]]:
    both = control.motion == control.allocation == "heuristic"
    return [
        ("control.motion", control.motion in CONTROLLERS, f"one of {list(CONTROLLERS)}"),
        ("control.allocation", control.allocation in CONTROLLERS, f"one of {list(CONTROLLERS)}"),
        ("control.allocation", not both, "'agents' when control.motion='heuristic' (the agents must choose a part)"),
    ]


def _design_rules(design: DesignConfig, control: ControlConfig) -> list[tuple[str, bool, str]]:
    return [
        ("design.waypoint", design.waypoint in WAYPOINTS, f"one of {list(WAYPOINTS)}"),
        (
            "design.waypoint",
            design.waypoint == "none" or control.motion == "agents",
            "'none' when control.motion='heuristic' (the waypoint is the agents' motion)",
        ),
        ("design.waypoint_range", design.waypoint_range > 0, "a number > 0 (m)"),
        ("design.demonstrations", design.demonstrations >= 0, "an integer >= 0 (0: none)"),
        ("design.demonstration_noise", design.demonstration_noise >= 0, "a number >= 0"),
        ("design.bc_weight", design.bc_weight >= 0, "a number >= 0 (0: no behaviour cloning)"),
        (
            "design.bc_weight",
            design.bc_weight == 0 or design.demonstrations > 0,
            "0 unless design.demonstrations > 0 (the term clones the demonstrations)",
        ),
    ]


def _logger_rules(logger: LoggerConfig) -> list[tuple[str, bool, str]]:
    return [
        ("logger.backend", logger.backend in LOGGERS, f"one of {list(LOGGERS)}"),
        ("logger.wandb_mode", logger.wandb_mode in ("offline", "online", "disabled"), "offline, online or disabled"),
    ]
