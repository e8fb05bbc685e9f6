"""The learning layer's configuration, in one home: the structured configs (:mod:`.schema`, the
algorithm families' own in :mod:`.algorithms`), their checks (:mod:`.checks`) and how a composed
Hydra config, or a checkpoint's, becomes a checked :class:`RunConfig` (:mod:`.compose`)."""

from uavvlc.learn.config.algorithms import ALGO_SCHEMAS, CRITICS, DdpgConfig, PpoConfig, SacConfig
from uavvlc.learn.config.checks import (
    DEVICES,
    LOGGERS,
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
from uavvlc.learn.config.compose import algorithm_family, family_algorithms, load_group_option
from uavvlc.learn.config.schema import (
    ALGORITHMS,
    CONF_DIR,
    WAYPOINTS,
    AlgoConfig,
    ControlConfig,
    DesignConfig,
    LoggerConfig,
    RunConfig,
    TrainConfig,
    register_configs,
    run_frames,
    short_dirname,
)

__all__ = [
    "ALGORITHMS",
    "ALGO_SCHEMAS",
    "CONF_DIR",
    "CRITICS",
    "DEVICES",
    "LOGGERS",
    "MAX_SEED",
    "MAX_UPDATES_PER_DECISION",
    "POSITIVE_TRAIN_INTEGERS",
    "SEEDS",
    "WAYPOINTS",
    "AlgoConfig",
    "ControlConfig",
    "DdpgConfig",
    "DesignConfig",
    "LoggerConfig",
    "PpoConfig",
    "RunConfig",
    "SacConfig",
    "TrainConfig",
    "algorithm_family",
    "check_device",
    "control_split",
    "device_problem",
    "family_algorithms",
    "load_group_option",
    "not_batched",
    "register_configs",
    "run_frames",
    "short_dirname",
    "validate_run",
]
