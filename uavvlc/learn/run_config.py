"""From a composed Hydra config (or a RunConfig) to a checked :class:`RunConfig`."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ScenarioConfig
from uavvlc.learn.config import RunConfig, validate_run


def to_run_config(cfg: DictConfig | RunConfig | dict) -> RunConfig:
    """Merge onto the schema (unknown keys raise), then check every range and name."""
    if isinstance(cfg, RunConfig):
        run = cfg
    else:
        run = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RunConfig), cfg))
    run.scenario = ScenarioConfig.from_node(run.scenario)
    return validate_run(run)
