"""The structured configs in Hydra's ConfigStore (what ``conf/``'s defaults lists name) and the
``short_dirname`` resolver of ``conf/``: called once by every entry point before Hydra composes."""

from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from uavvlc.config import ScenarioConfig
from uavvlc.learn.algorithms import ALGO_CONFIGS
from uavvlc.learn.config import LoggerConfig, RunConfig, TrainConfig, short_dirname


def register_configs() -> None:
    """``run_schema``, ``scenario_schema``, ``<family>_schema`` per family (``conf/algo/<name>.yaml``
    names its family's in its defaults list), ``train_schema`` and ``logger_schema``."""
    OmegaConf.register_new_resolver("short_dirname", short_dirname, replace=True)
    store = ConfigStore.instance()
    store.store(name="run_schema", node=RunConfig)
    store.store(group="scenario", name="scenario_schema", node=ScenarioConfig)
    for family, config in ALGO_CONFIGS.items():
        store.store(group="algo", name=f"{family}_schema", node=config)
    store.store(group="train", name="train_schema", node=TrainConfig)
    store.store(group="logger", name="logger_schema", node=LoggerConfig)
