"""Reading a Hydra sweep folder: the experiments of SPEC 10, job folders (overrides, config,
metrics.csv, summary.json), their status, and their grouping into variants.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from uavvlc.learn.compose.run_config import RESUME_TRAIN_KEYS
from uavvlc.learn.records.summary import NOT_STARTED
from uavvlc.learn.seeds.folders import batch_runs
from uavvlc.report.experiments import EXPERIMENTS, Experiment, typed
from uavvlc.report.overrides import canon, expand_sweep_value, parse_override
from uavvlc.report.stats import Estimate, mean_ci

TABLE_METRICS = ("reward", "total_rate_mbps", "total_power_w", "outage")


ALL_METRICS = (
    "reward",
    "global_reward",
    "total_rate_mbps",
    "total_power_w",
    "outage",
    "served_users",
    "comp_users",
    "boundary_hits",
)


METRIC_LABEL = {
    "reward": "reward",
    "global_reward": "global reward",
    "total_rate_mbps": "total rate (Mb/s)",
    "total_power_w": "power (W)",
    "outage": "outage",
    "served_users": "served users",
    "comp_users": "CoMP users",
    "boundary_hits": "boundary hits",
}


# the reference policies of every run's summary: the heuristic, the ceiling [D17] and random
REFERENCES = {"heuristic": "heuristic_policy_eval", "ceiling": "ceiling_policy_eval", "random": "random_policy_eval"}
# where a run's numbers come from, primary first: the [D14] evaluation's steady state (the mean
# over the episode's last 10% of frames), its episode mean, and training's final window
SOURCES = {
    "steady_eval": "steady-state eval",
    "final_eval": "episode-mean eval",
    "final_window": "training final window",
}


GENERIC = "generic"


# override keys that do not make a variant: the replicate, the experiment itself, the budget
# preset, Hydra's own settings (hydra.*, hydra/launcher=...), and settings without effect on results
# what does not make another variant: the seeds, and how a run is shown and run, never its numbers
# (the keys a resume may change, uavvlc.learn.compose.run_config.RESUME_TRAIN_KEYS)
IGNORED_OVERRIDES = (
    "seed",
    "experiment",
    "budget",
    "progress",
    "resume",
    "train.seeds",
    *(f"train.{key}" for key in RESUME_TRAIN_KEYS),
)


IGNORED_PREFIXES = ("hydra", "budget.", "logger")


def _ignored(key: str) -> bool:
    return key in IGNORED_OVERRIDES or key.startswith(IGNORED_PREFIXES)


# --------------------------------------------------------------------------------------------
# reading a sweep
# --------------------------------------------------------------------------------------------
@dataclass
class Job:
    path: Path
    status: str  # ok | incomplete | untrained | failed | malformed | not started
    note: str = ""
    overrides: list[str] | None = None
    overrides_from: str = ""
    config: dict | None = None
    experiment: str | None = None
    seed: int | None = None
    key: tuple | None = None  # the variant: sorted (override key, canonical value) pairs
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    summary: dict | None = None
    final_window: dict[str, float] = field(default_factory=dict)
    final_eval: dict[str, float] = field(default_factory=dict)  # every key of summary.json's final_eval
    steady_eval: dict[str, float] = field(default_factory=dict)  # metric -> its steady_ value
    references: dict[str, dict | None] = field(default_factory=dict)
    steady_references: dict[str, dict | None] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _read_yaml(path: Path):
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return None


def lookup(cfg: dict | None, dotted: str):
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


class MalformedFile(ValueError):
    """A job's file the report cannot read exactly: the job is marked malformed, none of its numbers used."""


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv as float columns (empty cells: NaN, a column that appeared after that row).

    Read exactly or not at all: an empty file, a last row without its line end (a write cut
    short: its last cell may be a shorter number), a row with another number of cells than the
    header, or a cell that is not a number raise :class:`MalformedFile`, naming the line.
    """
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise MalformedFile(f"{path.name}: unreadable ({err})") from None
    if not text.strip():
        raise MalformedFile(f"{path.name}: empty")
    if not text.endswith("\n"):
        raise MalformedFile(f"{path.name}: its last line has no line end (cut while being written)")
    try:
        rows = list(csv.reader(io.StringIO(text, newline=""), strict=True))
    except csv.Error as err:
        raise MalformedFile(f"{path.name}: not CSV ({err})") from None
    header = rows[0]
    if len(set(header)) != len(header) or "" in header:
        raise MalformedFile(f"{path.name}: its header has empty or repeated column names")
    columns: list[list[float]] = [[] for _ in header]
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise MalformedFile(f"{path.name} line {line}: {len(row)} cells, the header has {len(header)}")
        for name, cell, column in zip(header, row, columns, strict=True):
            column.append(_metric_cell(cell, f"{path.name} line {line}, column {name}"))
    return {name: np.asarray(values, dtype=float) for name, values in zip(header, columns, strict=True)}


def _metric_cell(cell: str, where: str) -> float:
    if cell == "":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise MalformedFile(f"{where}: {cell!r} is not a number") from None


def final_window_means(curves: dict[str, np.ndarray]) -> dict[str, float]:
    """Per train/ metric: the mean over the last max(1, T // 10) rows (T rows)."""
    out = {}
    for metric in ALL_METRICS:
        column = curves.get(f"train/{metric}")
        if column is None or len(column) == 0:
            continue
        window = column[-max(1, len(column) // 10) :]
        window = window[np.isfinite(window)]
        if len(window):
            out[metric] = float(window.mean())
    return out


def _clean_eval(block) -> dict[str, float]:
    if not isinstance(block, dict):
        return {}
    out = {}
    for key, value in block.items():
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            out[key] = float(value)
    return out


def steady_part(block: dict[str, float]) -> dict[str, float]:
    """``{metric: value}`` of an evaluation's steady-state entries (``steady_{metric}``)."""
    return {metric: block[f"steady_{metric}"] for metric in ALL_METRICS if f"steady_{metric}" in block}


def _folder_overrides(name: str) -> list[str] | None:
    """Overrides from a Hydra job folder name ``N_k=v,k=v`` (the default sweep subdir)."""
    match = re.fullmatch(r"\d+_(.+)", name)
    if not match:
        return None
    parts = re.split(r",(?=[+~]*[\w./@-]+=)", match.group(1))
    return parts if all("=" in p for p in parts) else None


def _expected_frames(cfg: dict | None) -> int | None:
    total = lookup(cfg, "train.total_decisions")
    envs = lookup(cfg, "train.num_envs")
    per_frame = lookup(cfg, "scenario.decisions_per_frame")
    if not all(isinstance(v, int) and v > 0 for v in (total, envs, per_frame)):
        return None
    return max(1, total // (envs * per_frame))


def load_job(path: Path) -> Job:
    """One job folder: who it is (overrides, config, seed, variant key) and what it reached."""
    job = Job(path=path, status="failed")
    malformed = _read_identity(job, path)
    if not any(p.is_file() for p in path.rglob("*")):
        job.status, job.note = "not started", "empty folder"
        return job
    if malformed:  # its variant or config may be wrong: none of its numbers is used
        job.status, job.note = "malformed", "; ".join(malformed)
        return job
    _read_results(job, path)
    return job


def _read_yaml_file(job: Path, name: str, kind: type, problems: list[str]):
    """``job/name`` parsed as YAML if it is a ``kind``; None if absent; else None and a problem named."""
    path = job / name
    if not path.exists():
        return None
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        problems.append(f"{name}: unreadable YAML ({type(err).__name__})")
        return None
    if not isinstance(data, kind):
        problems.append(f"{name}: a YAML {type(data).__name__}, not a {kind.__name__}")
        return None
    return data


def _read_identity(job: Job, path: Path) -> list[str]:
    """The job's overrides, config, experiment, seed and variant key; returns its files that could
    not be read (overrides from the folder name then)."""
    problems: list[str] = []
    overrides = _read_yaml_file(path, ".hydra/overrides.yaml", list, problems)
    if overrides is not None:
        job.overrides, job.overrides_from = [str(o) for o in overrides], ".hydra/overrides.yaml"
    else:
        from_name = _folder_overrides(path.name)
        if from_name is not None:
            job.overrides, job.overrides_from = from_name, "folder name"
    for candidate in ("config.yaml", ".hydra/config.yaml"):
        job.config = _read_yaml_file(path, candidate, dict, problems)
        if job.config is not None:
            break
    parsed = [parse_override(o) for o in job.overrides or []]
    experiment = lookup(job.config, "experiment") or next((v for k, v in parsed if k == "experiment"), None)
    job.experiment = str(experiment) if experiment else None
    seed = lookup(job.config, "seed")
    if seed is None:
        seed = next((v for k, v in parsed if k == "seed"), None)
    try:
        job.seed = int(float(seed)) if seed is not None else None
    except (TypeError, ValueError):
        job.seed = None
    if job.overrides is not None:
        job.key = tuple(sorted((k, canon(v)) for k, v in parsed if not _ignored(k)))
    return problems


# what the report reads in summary.json (the references are optional: older runs lack some)
SUMMARY_KEYS = {"frames": (int,), "checkpoint": (str, type(None)), "final_eval": (dict, type(None))}
# the keys it reads where a summary has them, and their types (a JSON "false" string is not false)
OPTIONAL_KEYS = {
    "trained": (bool,),
    "updates": (int,),
    "policy_updates": (int,),
    "decisions": (int,),
    "stopped_by": (str, type(None)),
    "error": (str, type(None)),
    "first_frames_reward": (int, float, type(None)),
    "last_frames_reward": (int, float, type(None)),
}
EVAL_BLOCKS = ("final_eval", *REFERENCES.values())


def read_summary(path: Path) -> dict:
    """summary.json, checked: a JSON object with the keys the report reads, each evaluation's values numbers."""
    try:
        summary = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise MalformedFile(f"summary.json: unreadable ({err})") from None
    if not isinstance(summary, dict):
        raise MalformedFile(f"summary.json holds a JSON {type(summary).__name__}, not an object")
    missing = [key for key in SUMMARY_KEYS if key not in summary]
    if missing:
        raise MalformedFile(f"summary.json: no {', '.join(missing)}")
    for key, kinds in SUMMARY_KEYS.items():
        if isinstance(summary[key], bool) or not isinstance(summary[key], kinds):
            raise MalformedFile(f"summary.json: {key} is {summary[key]!r}")
    for key, kinds in OPTIONAL_KEYS.items():
        value = summary.get(key)
        if key in summary and (not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool))):
            raise MalformedFile(f"summary.json: {key} is {value!r}, not {' or '.join(k.__name__ for k in kinds)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise MalformedFile(f"summary.json: {key} is {value!r}, not a finite number")
    for block in (b for b in EVAL_BLOCKS if summary.get(b) is not None):
        values = summary[block]
        bad = [k for k, v in values.items() if not _is_value(k, v)] if isinstance(values, dict) else [block]
        if bad:
            raise MalformedFile(
                f"summary.json: {block} holds values that are not finite numbers ({', '.join(bad[:3])})"
            )
    return summary


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_value(key: str, value) -> bool:
    """An evaluation's value: a finite number (a spread over one scenario, ``*_sd``, may be NaN)."""
    if not _is_number(value):
        return False
    return math.isfinite(value) or (key.endswith("_sd") and math.isnan(value))


def _read_results(job: Job, path: Path) -> None:
    if not (path / "summary.json").exists():
        job.note = _failure_note(path)
        if (path / NOT_STARTED).exists():
            job.status = "not started"
        return
    try:
        summary = read_summary(path / "summary.json")
        curves = read_metrics(path / "metrics.csv") if (path / "metrics.csv").exists() else {}
        job.status, job.note = _status_of(summary, curves, job.config)
    except MalformedFile as err:
        job.status, job.note = "malformed", str(err)
        return
    job.summary, job.curves = summary, curves
    if not job.ok:
        return
    job.final_window = final_window_means(job.curves)
    if "reward" not in job.final_window and isinstance(job.summary.get("last_frames_reward"), int | float):
        job.final_window["reward"] = float(job.summary["last_frames_reward"])  # the same window
    job.final_eval = _clean_eval(job.summary.get("final_eval"))
    job.steady_eval = steady_part(job.final_eval)
    job.references = {name: _clean_eval(job.summary.get(key)) or None for name, key in REFERENCES.items()}
    job.steady_references = {
        name: (steady_part(block) or None) if block else None for name, block in job.references.items()
    }


def _failure_note(path: Path) -> str:
    not_started = path / NOT_STARTED
    if not_started.exists():
        return f"{NOT_STARTED}: {not_started.read_text(errors='replace').strip()}"
    error = path / "error.txt"
    if not error.exists():
        return "no summary.json (failed, killed, or still running)"
    lines = [line.strip() for line in error.read_text(errors="replace").splitlines() if line.strip()]
    return f"error.txt: {lines[-1] if lines else '(empty)'}"


def _status_of(summary: dict, curves: dict, config: dict | None) -> tuple[str, str]:
    """A read summary's status and note; MalformedFile where an ok run's files disagree or lack a number."""
    frames, expected = summary["frames"], _expected_frames(config)
    if summary.get("error"):
        return "failed", f"summary.json: {summary['error']}"
    if str(summary["checkpoint"]).endswith("last.pt") or (expected is not None and frames < expected):
        return "incomplete", f"stopped early: {frames} of {expected or '?'} frames"
    if summary["final_eval"] is None:
        if summary.get("stopped_by"):  # training done, final.pt whole: only its evaluation is missing
            stop = summary["stopped_by"]
            return "incomplete", f"stopped by {stop} during the final evaluation ({summary['checkpoint']} is whole)"
        raise MalformedFile("summary.json: final_eval is null in a run that was not stopped")
    if summary.get("trained") is False or summary.get("updates") == 0:  # its evaluation is not a learner's
        return "untrained", "no update of its policy: its final evaluation is of the policy as initialized"
    # the primary metric, which every table, claim and the ladder read (a run's other metrics may
    # be absent: each table then counts the runs that have it)
    needed = [key for key in ("reward", "steady_reward") if key not in summary["final_eval"]]
    if needed:
        raise MalformedFile(f"summary.json: final_eval has no {', '.join(needed)}")
    rows = len(next(iter(curves.values()))) if curves else None
    if rows is not None and rows != frames:
        raise MalformedFile(f"metrics.csv: {rows} rows, summary.json says {frames} frames")
    return "ok", ""


def _natural(path: Path):
    """Hydra's job folders in job order: 2_... before 10_..."""
    match = re.match(r"(\d+)", path.name)
    return (0, int(match.group(1)), path.name) if match else (1, 0, path.name)


_JOB_MARKERS = {"summary.json", "metrics.csv", "config.yaml", "error.txt", ".hydra", "checkpoints"}


def find_job_folders(sweep: Path) -> list[Path]:
    """Job folders under ``sweep`` (or ``sweep`` itself when it is one run's folder); empty ones too.
    A batched run's folder (``train.seeds``: ``batch.json``) stands for its seeds' run folders."""
    batch = batch_runs(sweep)
    if batch is not None:
        return batch
    if any((sweep / m).exists() for m in ("summary.json", "metrics.csv", ".hydra")):
        return [sweep]
    jobs: list[Path] = []
    seen = {os.path.realpath(sweep)}  # every folder once, by its real path (a symlink to one, or a loop: skipped)

    def first_time(folder: Path) -> bool:
        real = os.path.realpath(folder)
        if real in seen or os.path.realpath(sweep).startswith(real + os.sep):  # seen, or an ancestor
            return False
        seen.add(real)
        return True

    def walk(folder: Path, depth: int) -> None:
        # the folders themselves before links to them: a job is listed under its own name
        for child in sorted(folder.iterdir(), key=lambda p: (p.is_symlink(), _natural(p))):
            if not child.is_dir() or child.name.startswith(".") or not first_time(child):
                continue
            names = {p.name for p in child.iterdir()}
            batch = batch_runs(child)
            if batch is not None:
                jobs.extend(seed for seed in batch if first_time(seed))
            elif names & _JOB_MARKERS or not names:
                jobs.append(child)
            elif depth < 3:
                walk(child, depth + 1)

    walk(sweep, 0)
    return jobs


@dataclass
class SweepPlan:
    """What multirun.yaml says the sweep was meant to run."""

    experiment: str | None
    variants: list[tuple] | None  # None: not expandable
    seeds: list[int] | None


def read_plan(sweep: Path) -> SweepPlan | None:
    data = _read_yaml(sweep / "multirun.yaml")
    if not isinstance(data, dict):
        return None
    hydra_cfg = data.get("hydra") or {}
    dims: dict[str, list[str] | None] = {}
    params = lookup(hydra_cfg, "sweeper.params") or {}
    for key, value in params.items() if isinstance(params, dict) else []:
        dims[parse_override(f"{key}=")[0]] = expand_sweep_value(value)
    for text in lookup(hydra_cfg, "overrides.task") or []:  # the command line wins over sweeper.params
        key, value = parse_override(text)
        dims[key] = expand_sweep_value(value)
    experiment = data.get("experiment") or (dims.get("experiment") or [None])[0]
    seeds = planned_seeds(dims, data)
    kept = {k: v for k, v in dims.items() if not _ignored(k)}
    variants = None
    if all(v is not None for v in kept.values()):
        names = sorted(kept)
        variants = [tuple(zip(names, combo, strict=True)) for combo in itertools.product(*(kept[n] for n in names))]
    return SweepPlan(str(experiment) if experiment else None, variants, seeds)


def planned_seeds(dims: dict, data: dict) -> list[int] | None:
    """The seeds a sweep meant to run: its ``seed`` values, each with its ``train.seeds`` batch
    (``seed .. seed + N - 1``; the value swept or the config's), None when not expandable."""
    if any(key in dims and dims[key] is None for key in ("seed", "train.seeds")):
        return None  # swept by a value the report cannot expand
    try:
        firsts = [int(float(s)) for s in dims.get("seed") or [lookup(data, "seed") or 0]]
        batches = dims.get("train.seeds") or [lookup(data, "train.seeds") or 1]
        sizes = {int(float(n)) for n in batches}
    except (TypeError, ValueError):
        return None
    if len(sizes) != 1 or (not dims.get("seed") and sizes == {1}):
        return None
    (size,) = sizes
    return sorted({first + k for first in firsts for k in range(size)})


@dataclass
class Variant:
    key: tuple
    experiment: str
    jobs: list[Job] = field(default_factory=list)
    origin: str = ""  # why a variant without jobs is listed
    factor_values: dict = field(default_factory=dict)
    common: tuple = ()  # overrides every variant of the experiment shares (said once, not per row)

    @property
    def label(self) -> str:
        shown = [(k, v) for k, v in self.key if (k, v) not in self.common]
        text = ", ".join(f"{k}={v}" for k, v in shown) if shown else "(the common overrides only)"
        return f"{text} ({self.origin})" if self.origin else text

    @property
    def ok_jobs(self) -> list[Job]:
        return [j for j in self.jobs if j.ok]

    @property
    def repeated_seeds(self) -> dict[int, list[Job]]:
        """Seeds that two or more of its ok jobs ran (each counts in its intervals: a rerun or a copy?)."""
        by_seed: dict[int, list[Job]] = {}
        for job in self.ok_jobs:
            if job.seed is not None:
                by_seed.setdefault(job.seed, []).append(job)
        return {seed: jobs for seed, jobs in by_seed.items() if len(jobs) > 1}

    def estimate(self, source: str, metric: str) -> Estimate:
        return mean_ci(getattr(j, source).get(metric) for j in self.ok_jobs)

    def values(self, source: str, metric: str) -> list[float]:
        return [getattr(j, source)[metric] for j in self.ok_jobs if metric in getattr(j, source)]


def _factor_from_key(key: tuple, exp: Experiment, factor: str):
    names = {factor} | ({"algo", "algo.name"} if factor == "algo.name" else set())
    for k, v in key:
        if k in names:
            return typed(v)
    return None


@dataclass
class Sweep:
    root: Path
    jobs: list[Job]
    plan: SweepPlan | None
    variants: dict[str, list[Variant]]  # experiment name (or GENERIC:<name>) -> variants
    unidentified: list[Job]


def read_sweep(root: Path) -> Sweep:
    root = Path(root)
    jobs = [load_job(p) for p in find_job_folders(root)]
    plan = read_plan(root)
    sweep_experiment = plan.experiment if plan else None
    if sweep_experiment is None:
        named = {j.experiment for j in jobs if j.experiment}
        sweep_experiment = named.pop() if len(named) == 1 else None
    unnamed = root.resolve().name or "unnamed"  # no experiment named: the sweep's (or the run's) folder
    groups: dict[tuple[str, tuple], Variant] = {}
    unidentified = []
    for job in jobs:
        if job.key is None:
            unidentified.append(job)
            continue
        experiment = job.experiment or sweep_experiment or unnamed
        variant = groups.setdefault((experiment, job.key), Variant(job.key, experiment))
        variant.jobs.append(job)
    if plan and plan.variants is not None:
        experiment = sweep_experiment or unnamed
        for key in plan.variants:
            if (experiment, key) not in groups and not any(k == key for _, k in groups):
                groups[(experiment, key)] = Variant(key, experiment, origin="in multirun.yaml, no job folder")
    by_experiment: dict[str, list[Variant]] = {}
    for variant in groups.values():
        by_experiment.setdefault(variant.experiment, []).append(variant)
    for name, variants in by_experiment.items():
        exp = EXPERIMENTS.get(name)
        factor_keys = exp.override_keys if exp else ()
        common = set.intersection(*(set(v.key) for v in variants)) if len(variants) > 1 else set()
        common = tuple(sorted((k, v) for k, v in common if k not in factor_keys))
        for variant in variants:
            variant.common = common
        if exp is None:
            variants.sort(key=lambda v: v.label)
            continue
        for variant in variants:
            cfg = next((j.config for j in variant.jobs if j.config), None)
            for factor in exp.factors:
                value = lookup(cfg, factor) if cfg else None
                variant.factor_values[factor] = (
                    value if value is not None else _factor_from_key(variant.key, exp, factor)
                )
        for factor, listed in exp.spec_values.items():  # SPEC 10's values missing from the sweep
            present = {canon(v.factor_values.get(factor)) for v in variants}
            for value in listed:
                if canon(value) not in present and len(exp.factors) == 1:
                    item = (exp.override_keys[0] if factor == "algo.name" else factor, canon(value))
                    key = tuple(sorted((*common, item)))
                    origin = "listed in the experiment, not in this sweep"
                    variants.append(Variant(key, name, origin=origin, common=common))
                    variants[-1].factor_values[factor] = value
        variants.sort(key=lambda v: _sort_key(exp, v))
    return Sweep(root, jobs, plan, by_experiment, unidentified)


def _sort_key(exp: Experiment, variant: Variant):
    parts = []
    for factor in exp.factors:
        value = variant.factor_values.get(factor)
        listed = [canon(v) for v in exp.spec_values.get(factor, [])]
        if canon(value) in listed:
            parts.append((0, listed.index(canon(value)), ""))
        elif isinstance(value, int | float) and not isinstance(value, bool):
            parts.append((1, float(value), ""))
        else:
            parts.append((2, 0.0, str(value)))
    return (*parts, variant.label)


def _scenario_with_defaults(scenario):
    """The scenario with every key: a run made before a key existed ran at its default (new keys
    default to the old behaviour), so it is the same setting as a newer run's at that default."""
    from uavvlc.config import ConfigError, ScenarioConfig

    try:
        return ScenarioConfig.from_node(scenario).to_dict()
    except (ConfigError, TypeError, ValueError):  # a key since removed, or not a scenario: as written
        return scenario


def reference_groups(variants: list[Variant]) -> dict[str, list[Job]]:
    """Ok jobs grouped by the setting their references ran in (scenario, held-out seeds, and the
    partial control [D15] the random reference draws under)."""
    groups: dict[str, list[Job]] = {}
    for variant in variants:
        for job in variant.ok_jobs:
            cfg = job.config or {}
            setting = {
                "scenario": _scenario_with_defaults(cfg.get("scenario")),
                "eval": [lookup(cfg, f"train.{k}") for k in ("eval_seed", "final_eval_envs")],
                "control": cfg.get("control") or {"motion": "agents", "allocation": "agents"},
            }
            groups.setdefault(json.dumps(setting, sort_keys=True, default=str), []).append(job)
    return groups


def as_number(value) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None
