"""A run's config from what a user or a file gives: a composed Hydra config, a checkpoint's dict, a
group option of ``conf/``. It reads the algorithm families' configs (``uavvlc.learn.algorithms``), so
it sits above them; the schemas and their checks are ``uavvlc.learn.config``'s."""

from uavvlc.learn.compose.options import algorithm_family, family_algorithms, load_group_option
from uavvlc.learn.compose.run_config import (
    RESUME_ALLOWED,
    algo_schema,
    checkpoint_run_config,
    resume_config,
    to_run_config,
)
from uavvlc.learn.compose.store import register_configs

__all__ = [
    "RESUME_ALLOWED",
    "algo_schema",
    "algorithm_family",
    "checkpoint_run_config",
    "family_algorithms",
    "load_group_option",
    "register_configs",
    "resume_config",
    "to_run_config",
]
