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

from uavvlc.config import ConfigError, ScenarioConfig

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"  # the Hydra config tree, beside the package
ALGORITHMS = ("modified", "maddpg", "dec_maddpg", "ddpg")
CRITICS = ("decentralized", "centralized", "joint")
LOGGERS = ("csv", "wandb", "tensorboard")


@dataclass
class AlgoConfig:
    """One of the four algorithms of SPEC 8, as a configuration of the one loss module."""

    name: str = "modified"
    # the per-agent critic: decentralized Q_f(o_f, a_f), centralized Q_f(o, a), or "joint" (ddpg:
    # one agent over the joint observation and action, with one critic on the team reward)
    critic: str = "decentralized"
    twin_global_critic: bool = True  # Q_G1, Q_G2(o, a) on r_G with TD3 targets
    policy_delay: int = 2  # actors and targets change every d critic updates
    target_noise: float = 0.2  # target-policy smoothing of the global critics' targets
    target_noise_clip: float = 0.5


@dataclass
class TrainConfig:
    """Hyperparameters and budget; ``train=paper`` is SPEC 8's."""

    total_decisions: int = 20_000  # env steps summed over the B scenarios
    num_envs: int = 8  # B scenarios collected side by side; one collector batch is one frame of each
    init_random_decisions: int = 800  # uniform random actions first, to seed the buffer
    updates_per_decision: float = 0.25  # paper: 1
    batch_size: int = 64
    buffer_size: int = 50_000
    actor_hidden: list[int] = field(default_factory=lambda: [64, 64])
    local_critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    global_critic_hidden: list[int] = field(default_factory=lambda: [128, 64])
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    gamma: float = 0.99
    tau: float = 0.005
    exploration_sigma_init: float = 0.5
    exploration_sigma_end: float = 0.05
    exploration_anneal_fraction: float = 0.6  # of total_decisions
    eval_every_frames: int = 25  # frames (of N slots) of training between periodic evaluations
    eval_envs: int = 8  # held-out scenarios of the periodic evaluations (whole episodes, [D14])
    final_eval_envs: int = 32  # held-out scenarios of the final evaluation and the references [D14]
    eval_seed: int = 10_000  # held-out seeds start here, far from the training seeds
    checkpoint_every_frames: int = 20
    device: str = "cpu"
    threads: int = 0  # torch threads; 0 leaves torch's default


@dataclass
class LoggerConfig:
    backend: str = "csv"  # csv (always written), wandb, tensorboard
    project: str = "uavvlc"
    wandb_mode: str = "offline"  # offline by default: no network needed


@dataclass
class RunConfig:
    scenario: ScenarioConfig = MISSING
    algo: AlgoConfig = MISSING
    train: TrainConfig = MISSING
    logger: LoggerConfig = MISSING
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


def validate_run(run: RunConfig) -> RunConfig:
    """Raise one ConfigError naming every bad key and its allowed values."""
    problems: list[str] = []

    def need(ok: bool, key: str, value, allowed: str) -> None:
        if not ok:
            problems.append(f"{key}={value!r}: allowed {allowed}")

    algo, train = run.algo, run.train
    need(algo.name in ALGORITHMS, "algo.name", algo.name, f"one of {list(ALGORITHMS)}")
    need(algo.critic in CRITICS, "algo.critic", algo.critic, f"one of {list(CRITICS)}")
    need(algo.policy_delay >= 1, "algo.policy_delay", algo.policy_delay, "an integer >= 1")
    need(algo.target_noise >= 0, "algo.target_noise", algo.target_noise, "a number >= 0")
    need(algo.target_noise_clip >= 0, "algo.target_noise_clip", algo.target_noise_clip, "a number >= 0")
    for key in ("total_decisions", "num_envs", "batch_size", "buffer_size"):
        need(getattr(train, key) >= 1, f"train.{key}", getattr(train, key), "an integer >= 1")
    need(
        train.init_random_decisions >= 0, "train.init_random_decisions", train.init_random_decisions, "an integer >= 0"
    )
    need(
        train.batch_size <= train.buffer_size,
        "train.batch_size",
        train.batch_size,
        f"at most train.buffer_size={train.buffer_size}",
    )
    need(train.updates_per_decision >= 0, "train.updates_per_decision", train.updates_per_decision, "a number >= 0")
    for key in ("lr_actor", "lr_critic"):
        need(getattr(train, key) > 0, f"train.{key}", getattr(train, key), "a number > 0")
    need(0 <= train.gamma <= 1, "train.gamma", train.gamma, "a number in [0, 1]")
    need(0 < train.tau <= 1, "train.tau", train.tau, "a number in (0, 1]")
    for key in ("actor_hidden", "local_critic_hidden", "global_critic_hidden"):
        sizes = list(getattr(train, key))
        need(len(sizes) >= 1 and all(s >= 1 for s in sizes), f"train.{key}", sizes, "a non-empty list of integers >= 1")
    need(
        train.exploration_sigma_init >= train.exploration_sigma_end >= 0,
        "train.exploration_sigma_end",
        train.exploration_sigma_end,
        f"a number in [0, exploration_sigma_init={train.exploration_sigma_init}]",
    )
    need(
        0 < train.exploration_anneal_fraction <= 1,
        "train.exploration_anneal_fraction",
        train.exploration_anneal_fraction,
        "a number in (0, 1]",
    )
    for key in ("eval_every_frames", "eval_envs", "final_eval_envs", "checkpoint_every_frames"):
        need(getattr(train, key) >= 1, f"train.{key}", getattr(train, key), "an integer >= 1")
    need(train.threads >= 0, "train.threads", train.threads, "an integer >= 0 (0: torch's default)")
    need(run.logger.backend in LOGGERS, "logger.backend", run.logger.backend, f"one of {list(LOGGERS)}")
    need(
        run.logger.wandb_mode in ("offline", "online", "disabled"),
        "logger.wandb_mode",
        run.logger.wandb_mode,
        "offline, online or disabled",
    )
    if problems:
        raise ConfigError("invalid run config:\n  " + "\n  ".join(problems))
    return run
