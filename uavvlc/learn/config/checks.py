"""The checks of a run config (ranges and names), before any work starts: :func:`validate_run`
raises one ConfigError naming every bad key and its allowed values."""

from __future__ import annotations

from uavvlc.config import ConfigError, ScenarioConfig, non_finite_problems
from uavvlc.env.actions import CONTROLLERS, ControlSplit
from uavvlc.learn.config.schema import (
    ALGORITHMS,
    RESIDUAL_BASES,
    RESIDUAL_MOTIONS,
    WAYPOINTS,
    ControlConfig,
    DesignConfig,
    LoggerConfig,
    RunConfig,
    TrainConfig,
)

POSITIVE_TRAIN_INTEGERS = (
    "total_decisions",
    "num_envs",
    "batch_size",
    "buffer_size",
    "eval_every_decisions",
    "eval_envs",
    "final_eval_envs",
    "checkpoint_every_decisions",
)
MAX_UPDATES_PER_DECISION = 64  # a frame of 8 scenarios x 10 decisions then owes at most 5,120 updates
MAX_SEED = 2**63  # torch's generators take a signed 64-bit seed
SEEDS = "an integer in [0, 2**63)"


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
        *_algo_rules(run),
        *_train_rules(run.train),
        *_logger_rules(run.logger),
        *_control_rules(run.control),
        *_design_rules(run.design, run.control, run.train),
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
    of them ``train.seeds`` runs its seeds one after another (``uavvlc.learn.seeds.sequence``), and
    the ladder runs them one job each. Whether a family batches is its config's capability
    (``AlgoConfig.batches_seeds``)."""
    settings = ["design.demonstrations"] if run.design.demonstrations else []
    if not run.algo.batches_seeds():
        settings.append(f"algo={run.algo.name!r}")
    return settings + [f"logger={name}" for name in run.logger.dashboards()]


def _seeds_rules(run: RunConfig) -> list[tuple[str, bool, str]]:
    """``train.seeds``: how many; a resume continues one seed."""
    seeds = run.train.seeds
    return [
        ("train.seeds", seeds >= 1, "an integer >= 1"),
        (
            "train.seeds",
            run.seed + seeds <= MAX_SEED,
            f"at most 2**63 - seed={run.seed} (the seeds are seed, seed + 1, ...)",
        ),
        ("train.seeds", seeds == 1 or not run.resume, "1 with resume= (a batched run resumes seed by seed)"),
    ]


def _algo_rules(run: RunConfig) -> list[tuple[str, bool, str]]:
    """The algorithm's name and family, then its family's own rules (``AlgoConfig.rules``)."""
    algo = run.algo
    family = type(algo).family_name()
    allowed = f"{family!r} (the family of conf/algo/{algo.name}.yaml)" if family else "a family's (its config's)"
    rules = [
        ("algo.name", algo.name in ALGORITHMS, f"one of {list(ALGORITHMS)}"),
        ("algo.family", family is not None and algo.family == family, allowed),
    ]
    return rules + (algo.rules(run) if family is not None else [])


def _train_rules(hp: TrainConfig) -> list[tuple[str, bool, str]]:
    rules = [(f"train.{key}", getattr(hp, key) >= 1, "an integer >= 1") for key in POSITIVE_TRAIN_INTEGERS]
    sizes = {key: list(getattr(hp, key)) for key in ("actor_hidden", "local_critic_hidden", "global_critic_hidden")}
    rules += [
        (f"train.{key}", len(value) >= 1 and all(s >= 1 for s in value), "a non-empty list of integers >= 1")
        for key, value in sizes.items()
    ]
    return rules + [
        ("train.init_random_decisions", hp.init_random_decisions >= 0, "an integer >= 0"),
        ("train.checkpoint_keep", hp.checkpoint_keep >= 0, "an integer >= 0 (0: last.pt only)"),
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


def _design_rules(design: DesignConfig, control: ControlConfig, train: TrainConfig) -> list[tuple[str, bool, str]]:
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
        *_demonstration_rules(design, train),
        *_residual_rules(design, control),
    ]


def _demonstration_rules(design: DesignConfig, train: TrainConfig) -> list[tuple[str, bool, str]]:
    alpha = design.bc_alpha
    return [
        ("design.bc_alpha", alpha is None or alpha > 0, "null or a number > 0 (TD3+BC: 2.5)"),
        (
            "design.bc_alpha",
            alpha is None or design.bc_weight > 0,
            "null unless design.bc_weight > 0 (it normalises the Q term against the cloning term)",
        ),
        (
            "design.symmetric_sampling",
            not design.symmetric_sampling or design.demonstrations > 0,
            "false unless design.demonstrations > 0 (half of every batch comes from them)",
        ),
        (
            "design.symmetric_sampling",
            not design.symmetric_sampling or train.batch_size % 2 == 0,
            f"false with an odd train.batch_size ({train.batch_size}: the batch is split in halves)",
        ),
    ]


def _residual_rules(design: DesignConfig, control: ControlConfig) -> list[tuple[str, bool, str]]:
    margin = design.residual_base_margin
    return [
        ("design.residual", design.residual in RESIDUAL_BASES, f"one of {list(RESIDUAL_BASES)}"),
        (
            "design.residual",
            design.residual == "none" or design.waypoint == "none",
            "'none' with a design.waypoint (the residual corrects the base's command, not a waypoint)",
        ),
        ("design.residual_scale", design.residual_scale > 0, "a number > 0"),
        ("design.residual_base_margin", margin is None or margin >= 0, "null or a number >= 0 (m)"),
        (
            "design.residual_base_margin",
            margin is None or design.residual == "heuristic",
            "null unless design.residual='heuristic' (the margin is the heuristic base's)",
        ),
        ("design.residual_motion", design.residual_motion in RESIDUAL_MOTIONS, f"one of {list(RESIDUAL_MOTIONS)}"),
        (
            "design.residual_motion",
            design.residual_motion == "command" or design.residual == "heuristic",
            "'command' unless design.residual='heuristic' (the target is the heuristic's)",
        ),
        (
            "design.residual_motion",
            design.residual_motion == "command" or control.motion == "agents",
            "'command' when control.motion='heuristic' (the agents do not choose the motion)",
        ),
        ("design.residual_target_range", design.residual_target_range > 0, "a number > 0 (m per unit)"),
        ("design.residual_init", design.residual_init > 0, "a number > 0 (1: the networks' own initialization)"),
        ("design.critic_burn_in", design.critic_burn_in >= 0, "an integer >= 0 (0: none)"),
        ("design.action_penalty", design.action_penalty >= 0, "a number >= 0 (0: none)"),
        ("design.jump_start_stages", design.jump_start_stages >= 1, "an integer >= 1"),
        ("design.jump_start_tolerance", design.jump_start_tolerance >= 0, "a number >= 0"),
        (
            "design.jump_start",
            not design.jump_start or design.residual == "none",
            "false with design.residual (the guide's decision is not a correction)",
        ),
    ]


def _logger_rules(logger: LoggerConfig) -> list[tuple[str, bool, str]]:
    return [
        ("logger.wandb_mode", logger.wandb_mode in ("offline", "online", "disabled"), "offline, online or disabled"),
    ]
