"""From a composed Hydra config (or a RunConfig, or a checkpoint's dict) to a checked :class:`RunConfig`:
the ``algo`` node onto its family's config (``uavvlc.learn.algorithms.ALGO_CONFIGS``), the rest onto
the run's schema, every key known and every value checked."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.learn.algorithms import ALGO_CONFIGS
from uavvlc.learn.compose.options import algorithm_family
from uavvlc.learn.config import CONF_DIR, AlgoConfig, LoggerConfig, RunConfig, TrainConfig, validate_run
from uavvlc.learn.records.checkpoint import CheckpointError, one_line


def to_run_config(cfg: DictConfig | RunConfig | dict) -> RunConfig:
    """Merge onto the schema (unknown keys raise), then check every range and name."""
    if isinstance(cfg, RunConfig):
        run = cfg
    else:
        node = logger_choice(frames_to_decisions(OmegaConf.create(OmegaConf.to_container(OmegaConf.create(cfg)))))
        schema = algo_schema(node)
        unknown = unknown_keys(node, _schema(schema))
        if unknown:
            raise ConfigError(
                "unknown config keys (misspelt, or added with '+' where the schema has no such key): "
                + ", ".join(unknown)
            )
        # the algo node onto its family's schema first: a plain dict (a checkpoint's) has no type
        algo = OmegaConf.merge(OmegaConf.structured(schema), node.pop("algo", {}))
        run = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RunConfig), {"algo": algo}, node))
    run.scenario = ScenarioConfig.from_node(run.scenario)
    return validate_run(run)


#: periods once counted in frames (before the schedule was counted in decisions), and their new keys
FRAME_PERIODS = {"eval_every_frames": "eval_every_decisions", "checkpoint_every_frames": "checkpoint_every_decisions"}


def frames_to_decisions(node: DictConfig) -> DictConfig:
    """A config stored before the periods were counted in decisions (a checkpoint's, a run folder's):
    each ``train.*_every_frames`` as its ``*_every_decisions``, ``frames x num_envs x decisions_per_frame``."""
    train = node.get("train") or {}
    if not any(key in train for key in FRAME_PERIODS):
        return node
    num_envs = train.get("num_envs", TrainConfig.num_envs)
    per_frame = (node.get("scenario") or {}).get("decisions_per_frame", ScenarioConfig.decisions_per_frame)
    for old, new in FRAME_PERIODS.items():
        if old in train:
            train[new] = train.pop(old) * num_envs * per_frame
    return node


def logger_choice(node: DictConfig) -> DictConfig:
    """A config stored when a run had one logger (``logger.backend``, a checkpoint's, a run folder's):
    its dashboard switched on (``csv``: none)."""
    logger = node.get("logger") or {}
    if "backend" in logger:
        backend = logger.pop("backend")
        if backend not in ("csv", "wandb", "tensorboard"):
            raise ConfigError(
                f"logger.backend={backend!r}: allowed csv, wandb or tensorboard (today's config: "
                "logger=csv, logger=wandb, logger=tensorboard or several, logger=[csv,wandb,tensorboard])"
            )
        if backend != "csv":
            logger[backend] = True
    return node


def algo_schema(node: DictConfig) -> type[AlgoConfig]:
    """The schema of ``node.algo``: its family's, the family of ``conf/algo/<algo.name>.yaml`` (a
    checkpoint made before the families has no ``algo.family``); a ``family`` that is not its
    name's is refused here, before its keys are read against another family's schema."""
    algo = node.get("algo") or {}
    name, family = algo.get("name"), algo.get("family")
    named = algorithm_family(str(name)) if name is not None and (CONF_DIR / "algo" / f"{name}.yaml").is_file() else None
    if family is None:
        family = named or "ddpg"
    if family not in ALGO_CONFIGS or (named is not None and family != named):
        allowed = repr(named) + f" (the family of conf/algo/{name}.yaml)" if named else f"one of {list(ALGO_CONFIGS)}"
        raise ConfigError(f"invalid run config:\n  algo.family={family!r}: allowed {allowed}")
    return ALGO_CONFIGS[family]


def _schema(algo: type[AlgoConfig]) -> DictConfig:
    """Every key a run config of an ``algo`` family may have (the dataclasses, values aside)."""
    full = RunConfig(scenario=ScenarioConfig(), algo=algo(), train=TrainConfig(), logger=LoggerConfig())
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
RESUME_TRAIN_KEYS = ("threads", "evaluation_worker", "reference_cache", "checkpoint_keep", "checkpoint_replay")
RESUME_ALLOWED = ("resume", "progress", *(f"train.{key}" for key in RESUME_TRAIN_KEYS), "logger.")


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
    checkpoint_run.logger = run.logger
    for key in RESUME_TRAIN_KEYS:
        setattr(checkpoint_run.train, key, getattr(run.train, key))
    return checkpoint_run


def _flat(node, prefix: str = "") -> dict:
    out = {}
    for key, value in node.items():
        if OmegaConf.is_dict(value):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = OmegaConf.to_container(value) if OmegaConf.is_list(value) else value
    return out


def checkpoint_run_config(saved: dict, path) -> RunConfig:
    """The checked :class:`RunConfig` a checkpoint was trained under (a CheckpointError names the file)."""
    from omegaconf.errors import OmegaConfBaseException

    if not isinstance(saved.get("config"), dict):
        raise CheckpointError(f"{path}: not a uavvlc checkpoint (no run config in it)")
    try:
        return to_run_config(saved["config"])
    except (ConfigError, OmegaConfBaseException, TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: its config is not a valid run config: {one_line(err)}") from None
