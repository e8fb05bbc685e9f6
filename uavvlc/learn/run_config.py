"""From a composed Hydra config (or a RunConfig) to a checked :class:`RunConfig`."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.learn.config import AlgoConfig, LoggerConfig, RunConfig, TrainConfig, validate_run


def to_run_config(cfg: DictConfig | RunConfig | dict) -> RunConfig:
    """Merge onto the schema (unknown keys raise), then check every range and name."""
    if isinstance(cfg, RunConfig):
        run = cfg
    else:
        unknown = unknown_keys(OmegaConf.create(OmegaConf.to_container(OmegaConf.create(cfg))), _schema())
        if unknown:
            raise ConfigError(
                "unknown config keys (misspelt, or added with '+' where the schema has no such key): "
                + ", ".join(unknown)
            )
        run = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RunConfig), cfg))
    run.scenario = ScenarioConfig.from_node(run.scenario)
    return validate_run(run)


def _schema() -> DictConfig:
    """Every key a run config may have (the dataclasses, values aside)."""
    full = RunConfig(scenario=ScenarioConfig(), algo=AlgoConfig(), train=TrainConfig(), logger=LoggerConfig())
    return OmegaConf.structured(full)


def unknown_keys(node: DictConfig, schema: DictConfig, prefix: str = "") -> list[str]:
    """Dotted keys of ``node`` that ``schema`` does not have (``hydra`` aside)."""
    out = []
    for key in node.keys():
        dotted = f"{prefix}{key}"
        if not prefix and key == "hydra":
            continue
        if key not in schema.keys():  # a MISSING value is "not in" a DictConfig, its key is in keys()
            out.append(dotted)
        elif OmegaConf.is_dict(node[key]) and OmegaConf.is_dict(schema[key]):
            out += unknown_keys(node[key], schema[key], f"{dotted}.")
    return out


# what a resume may change on the command line: how the run is shown and run, never its numbers
RESUME_ALLOWED = ("resume", "progress", "train.threads", "train.evaluation_worker", "logger.")


def resume_config(saved_config: dict | RunConfig, run: RunConfig, overrides: list[str] | None) -> RunConfig:
    """The config a resumed run continues under: the checkpoint's, with the allowed overrides of ``run``.

    ``overrides``: the command line's (Hydra's task overrides); their keys must not change a
    value of the checkpoint's config unless they are in :data:`RESUME_ALLOWED`. Without them (a
    programmatic call) every value of ``run`` is compared. The error names every key that differs.
    """
    checkpoint_run = to_run_config(saved_config)
    given, stored = _flat(OmegaConf.structured(run)), _flat(OmegaConf.structured(checkpoint_run))
    if overrides is None:
        keys = set(given) | set(stored)
    else:
        keys = {item.split("=", 1)[0].lstrip("+~") for item in overrides}
        keys = {k for k in given if any(k == key or k.startswith(key + ".") for key in keys)}
    changed = sorted(k for k in keys if not k.startswith(RESUME_ALLOWED) and given.get(k) != stored.get(k))
    if changed:
        lines = [f"{k}: checkpoint {stored.get(k)!r}, now {given.get(k)!r}" for k in changed]
        raise ConfigError(
            "resume: a resumed run continues under its checkpoint's config; only "
            f"{', '.join(RESUME_ALLOWED)}* may change. These differ:\n  " + "\n  ".join(lines)
        )
    for key in ("progress", "resume"):
        setattr(checkpoint_run, key, getattr(run, key))
    checkpoint_run.train.threads, checkpoint_run.logger = run.train.threads, run.logger
    checkpoint_run.train.evaluation_worker = run.train.evaluation_worker
    return checkpoint_run


def _flat(node, prefix: str = "") -> dict:
    out = {}
    for key, value in node.items():
        if OmegaConf.is_dict(value):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = OmegaConf.to_container(value) if OmegaConf.is_list(value) else value
    return out
