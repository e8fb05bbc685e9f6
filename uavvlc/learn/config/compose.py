"""From a composed Hydra config (or a RunConfig, or a checkpoint's dict) to a checked :class:`RunConfig`."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.learn.config.algorithms import ALGO_SCHEMAS
from uavvlc.learn.config.checks import validate_run
from uavvlc.learn.config.schema import ALGORITHMS, CONF_DIR, AlgoConfig, LoggerConfig, RunConfig, TrainConfig


def to_run_config(cfg: DictConfig | RunConfig | dict) -> RunConfig:
    """Merge onto the schema (unknown keys raise), then check every range and name."""
    if isinstance(cfg, RunConfig):
        run = cfg
    else:
        node = frames_to_decisions(OmegaConf.create(OmegaConf.to_container(OmegaConf.create(cfg))))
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


def algo_schema(node: DictConfig) -> type[AlgoConfig]:
    """The schema of ``node.algo``: its family's, the family of ``conf/algo/<algo.name>.yaml`` (a
    checkpoint made before the families has no ``algo.family``); a ``family`` that is not its
    name's is refused here, before its keys are read against another family's schema."""
    algo = node.get("algo") or {}
    name, family = algo.get("name"), algo.get("family")
    named = algorithm_family(str(name)) if name is not None and (CONF_DIR / "algo" / f"{name}.yaml").is_file() else None
    if family is None:
        family = named or "ddpg"
    if family not in ALGO_SCHEMAS or (named is not None and family != named):
        allowed = repr(named) + f" (the family of conf/algo/{name}.yaml)" if named else f"one of {list(ALGO_SCHEMAS)}"
        raise ConfigError(f"invalid run config:\n  algo.family={family!r}: allowed {allowed}")
    return ALGO_SCHEMAS[family]


def algorithm_family(name: str) -> str:
    """The family of the algorithm ``conf/algo/<name>.yaml``: the schema its defaults list names
    (``<family>_schema``); "ddpg" for a name that is not there (validate_run names it)."""
    path = CONF_DIR / "algo" / f"{name}.yaml"
    defaults = OmegaConf.load(path).get("defaults", []) if path.is_file() else []
    named = [str(entry).split("/")[-1].split("@")[0] for entry in defaults if "_schema" in str(entry)]
    return named[0].removesuffix("_schema") if named else "ddpg"


def family_algorithms(family: str) -> tuple[str, ...]:
    """The algorithms of ``conf/algo/`` in ``family`` (the paper's first)."""
    return tuple(name for name in ALGORITHMS if algorithm_family(name) == family)


def _schema(algo: type[AlgoConfig]) -> DictConfig:
    """Every key a run config of an ``algo`` family may have (the dataclasses, values aside)."""
    full = RunConfig(scenario=ScenarioConfig(), algo=algo(), train=TrainConfig(), logger=LoggerConfig())
    return OmegaConf.structured(full)


def load_group_option(group: str, name: str, schema: type | None = None):
    """``conf/<group>/<name>.yaml`` merged onto its dataclass ``schema``, as Hydra composes it.

    For code outside Hydra (the benchmark, tests) that needs the same values; the option's own
    ``defaults`` list (its schema, overrides of other groups) is left out.
    """
    path = CONF_DIR / group / f"{name}.yaml"
    if not path.is_file():
        options = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        raise ConfigError(f"{group}={name!r}: allowed one of {options}")
    if schema is None:  # an algorithm: its family's schema
        schema = ALGO_SCHEMAS[algorithm_family(name)]
    node = OmegaConf.load(path)
    node.pop("defaults", None)
    if path.read_text().startswith("# @package _global_"):  # the option sets other groups' keys too
        node = node[group]
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))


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
