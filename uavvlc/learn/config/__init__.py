"""The learning layer's configuration, in one home: the structured configs (:mod:`.schema`; each
algorithm family's own beside its family, ``uavvlc/learn/algorithms/``), their checks
(:mod:`.checks`) and the rules the families' configs share (:mod:`.rules`). How a composed Hydra
config, or a checkpoint's, becomes a checked :class:`RunConfig` needs the families' configs, so it
sits above the algorithms (``uavvlc.learn.compose``)."""

from uavvlc.learn.config.checks import (
    DEVICES,
    MAX_SEED,
    MAX_UPDATES_PER_DECISION,
    POSITIVE_TRAIN_INTEGERS,
    SEEDS,
    check_device,
    control_split,
    device_problem,
    not_batched,
    validate_run,
)
from uavvlc.learn.config.schema import (
    ALGORITHMS,
    CONF_DIR,
    WAYPOINTS,
    AlgoConfig,
    ControlConfig,
    DesignConfig,
    LoggerConfig,
    OnPolicyConfig,
    RunConfig,
    TrainConfig,
    run_frames,
    short_dirname,
)

__all__ = [
    "ALGORITHMS",
    "CONF_DIR",
    "DEVICES",
    "MAX_SEED",
    "MAX_UPDATES_PER_DECISION",
    "POSITIVE_TRAIN_INTEGERS",
    "SEEDS",
    "WAYPOINTS",
    "AlgoConfig",
    "ControlConfig",
    "DesignConfig",
    "LoggerConfig",
    "OnPolicyConfig",
    "RunConfig",
    "TrainConfig",
    "check_device",
    "control_split",
    "device_problem",
    "not_batched",
    "run_frames",
    "short_dirname",
    "validate_run",
]
