"""The structured configs in Hydra's ConfigStore (what ``conf/``'s defaults lists name) and the
``short_dirname`` resolver of ``conf/``: called once by every entry point before Hydra composes."""

from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from uavvlc.config import ScenarioConfig
from uavvlc.learn.algorithms import ALGO_CONFIGS
from uavvlc.learn.config import RunConfig, TrainConfig, short_dirname


def register_configs() -> None:
    """``run_schema``, ``scenario_schema``, ``<family>_schema`` per family (``conf/algo/<name>.yaml``
    names its family's in its defaults list, ``- /<family>_schema@_here_``) and ``train_schema``: at
    the store's root, not in the groups, so that a group's choices (``--help``, an unknown name's
    error) list only the options of ``conf/``. The logger's schema is the run's (``RunConfig.logger``):
    its options switch dashboards on and are merged, ``logger=[csv,wandb,tensorboard]``."""
    OmegaConf.register_new_resolver("short_dirname", short_dirname, replace=True)
    store = ConfigStore.instance()
    store.store(name="run_schema", node=RunConfig)
    store.store(name="scenario_schema", node=ScenarioConfig)
    for family, config in ALGO_CONFIGS.items():
        store.store(name=f"{family}_schema", node=config)
    store.store(name="train_schema", node=TrainConfig)
