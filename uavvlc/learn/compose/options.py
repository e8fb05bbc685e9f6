"""The options of ``conf/``'s groups as code outside Hydra reads them: an algorithm's family (from
its YAML's defaults list), the algorithms of a family, and a group option merged onto its schema."""

from __future__ import annotations

from omegaconf import OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.algorithms import ALGO_CONFIGS
from uavvlc.learn.config import ALGORITHMS, CONF_DIR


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
        schema = ALGO_CONFIGS[algorithm_family(name)]
    node = OmegaConf.load(path)
    node.pop("defaults", None)
    if path.read_text().startswith("# @package _global_"):  # the option sets other groups' keys too
        node = node[group]
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))
