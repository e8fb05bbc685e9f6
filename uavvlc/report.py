"""Figures and ``report.md`` of a sweep: ``python -m uavvlc.report <sweep folder>`` (or ``uavvlc-report``).

Reads the job folders of a Hydra multirun sweep (``.hydra/overrides.yaml``, ``config.yaml``,
``metrics.csv``, ``summary.json``, ``checkpoints/final.pt``), groups the jobs into variants (the
overrides without the seed), and writes into the sweep folder one PNG and one PDF per figure and
``report.md``: per experiment of SPEC 10 (E1-E7) a table of final-window means with 95% intervals
over seeds, the heuristic and random references, and for each of the paper's claims present the
measured effect with its interval and a verdict. The exact definitions are written at the top of
the report (``DEFINITIONS``); a number is only ever printed for a variant with successful runs.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

LEVEL = 0.95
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
REFERENCES = {"heuristic": "heuristic_policy_eval", "random": "random_policy_eval"}
MISSING = "missing"
# claims of a direction only (E1, E2, E3): "clearly no effect" is an interval inside ±half of this
NO_EFFECT_DIRECTIONAL = 0.10


# --------------------------------------------------------------------------------------------
# statistics (no scipy: Student's t from the regularized incomplete beta function)
# --------------------------------------------------------------------------------------------
def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 1000):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < eps:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, dof: float) -> float:
    """P(T <= t) for Student's t with ``dof`` (real, > 0) degrees of freedom."""
    tail = 0.5 * betainc(dof / 2.0, 0.5, dof / (dof + t * t))
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, dof: float) -> float:
    """The p-quantile of Student's t with ``dof`` (real, > 0) degrees of freedom."""
    if not 0.0 < p < 1.0 or not dof > 0:
        raise ValueError(f"t_quantile needs 0 < p < 1 and dof > 0, got p={p}, dof={dof}")
    if p < 0.5:
        return -t_quantile(1.0 - p, dof)
    if p == 0.5:
        return 0.0
    if dof > 1e7:
        return statistics.NormalDist().inv_cdf(p)
    lo, hi = 0.0, 2.0
    while t_cdf(hi, dof) < p:
        lo, hi = hi, hi * 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Estimate:
    """Mean over replicates with a Student-t interval; ``half_width`` is None when n < 2."""

    mean: float | None
    half_width: float | None
    n: int
    sd: float | None = None

    @property
    def lo(self) -> float | None:
        return None if self.half_width is None else self.mean - self.half_width

    @property
    def hi(self) -> float | None:
        return None if self.half_width is None else self.mean + self.half_width


def mean_ci(values, level: float = LEVEL) -> Estimate:
    """x̄ ± t((1+level)/2, n-1) s / sqrt(n) over the finite values (s: sample sd, n-1)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return Estimate(None, None, 0)
    mean = sum(xs) / n
    if n == 1:
        return Estimate(mean, None, 1)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    return Estimate(mean, t_quantile((1 + level) / 2, n - 1) * sd / math.sqrt(n), n, sd)


@dataclass(frozen=True)
class Effect:
    """A measured effect with its interval (lo/hi None: undefined, ``note`` says why)."""

    value: float | None
    lo: float | None
    hi: float | None
    dof: float | None = None
    n: tuple[int, ...] = ()
    note: str = ""


def relative_effect(a_values, b_values, level: float = LEVEL) -> Effect:
    """e = (ā - b̄)/|b̄| with a delta-method interval and Welch-Satterthwaite degrees of freedom."""
    a, b = mean_ci(a_values), mean_ci(b_values)
    counts = (a.n, b.n)
    if a.n == 0 or b.n == 0:
        return Effect(None, None, None, n=counts, note="a variant has no successful runs")
    if b.mean == 0:
        return Effect(None, None, None, n=counts, note="the baseline mean is 0: relative effect undefined")
    value = (a.mean - b.mean) / abs(b.mean)
    if a.n < 2 or b.n < 2:
        return Effect(value, None, None, n=counts, note="n = 1 in a variant: interval undefined")
    va = a.sd**2 / (a.n * b.mean**2)
    vb = a.mean**2 * b.sd**2 / (b.n * b.mean**4)
    var = va + vb
    if var == 0:
        return Effect(value, value, value, None, counts, "no spread between seeds: the interval is the point")
    dof = var**2 / (va**2 / (a.n - 1) + vb**2 / (b.n - 1))
    half = t_quantile((1 + level) / 2, dof) * math.sqrt(var)
    return Effect(value, value - half, value + half, dof, counts)


def slope_ci(x, y, level: float = LEVEL) -> Effect:
    """OLS slope of y on x with the t interval, n - 2 degrees of freedom."""
    pairs = [(float(u), float(v)) for u, v in zip(x, y, strict=True) if math.isfinite(u) and math.isfinite(v)]
    n = len(pairs)
    if n < 2 or len({u for u, _ in pairs}) < 2:
        return Effect(None, None, None, n=(n,), note="fewer than two distinct x values with successful runs")
    mx = sum(u for u, _ in pairs) / n
    my = sum(v for _, v in pairs) / n
    sxx = sum((u - mx) ** 2 for u, _ in pairs)
    slope = sum((u - mx) * (v - my) for u, v in pairs) / sxx
    if n < 3:
        return Effect(slope, None, None, n=(n,), note="two runs: interval undefined")
    sse = sum((v - my - slope * (u - mx)) ** 2 for u, v in pairs)
    half = t_quantile((1 + level) / 2, n - 2) * math.sqrt(sse / (n - 2) / sxx)
    return Effect(slope, slope - half, slope + half, n - 2, (n,))


def _ranks(values) -> list[float]:
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


def spearman(x, y) -> float | None:
    """Spearman's rank correlation (ties get mean ranks); None for fewer than 3 points or no spread."""
    if len(x) < 3:
        return None
    rx, ry = _ranks(list(x)), _ranks(list(y))
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry, strict=True))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return None if sxx == 0 or syy == 0 else sxy / math.sqrt(sxx * syy)


def verdict(lo: float | None, hi: float | None, direction: int, margin: float | None = None) -> str:
    """ "reproduced" / "not reproduced" / "inconclusive" for a claim that the effect has sign ``direction``.

    reproduced: the interval excludes 0 on the claimed side; not reproduced: it excludes 0 on the
    other side, or (with a ``margin``, half the claimed size) it lies inside (-margin, +margin).
    """
    if lo is None or hi is None:
        return "inconclusive"
    if (direction > 0 and lo > 0) or (direction < 0 and hi < 0):
        return "reproduced"
    if (direction > 0 and hi < 0) or (direction < 0 and lo > 0):
        return "not reproduced"
    if margin is not None and -margin < lo and hi < margin:
        return "not reproduced"
    return "inconclusive"


# --------------------------------------------------------------------------------------------
# the experiments of SPEC 10
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    id: str
    name: str
    title: str
    factors: tuple[str, ...]  # resolved-config paths that tell the variants apart
    override_keys: tuple[str, ...]  # override keys that set them
    spec_values: dict = field(default_factory=dict)  # factor path -> the values SPEC 10 lists
    spec_setting: dict = field(default_factory=dict)  # config path -> SPEC 10's fixed value


EXPERIMENTS = {
    "alpha_sweep": Experiment(
        "E1",
        "alpha_sweep",
        "reward, rate and power convergence over alpha",
        ("scenario.alpha",),
        ("scenario.alpha",),
        {"scenario.alpha": [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]},
    ),
    "min_rate_sweep": Experiment(
        "E2",
        "min_rate_sweep",
        "total rate against the minimum rate R_min",
        ("scenario.min_user_rate",),
        ("scenario.min_user_rate",),
    ),
    "algorithms": Experiment(
        "E3",
        "algorithms",
        "modified MADDPG against MADDPG, dec-MADDPG and DDPG",
        ("algo.name",),
        ("algo", "algo.name"),
        {"algo.name": ["modified", "maddpg", "dec_maddpg", "ddpg"]},
    ),
    "comp": Experiment(
        "E4",
        "comp",
        "CoMP against non-CoMP",
        ("scenario.comp",),
        ("scenario.comp",),
        {"scenario.comp": [True, False]},
        {"scenario.num_uavs": 5, "scenario.num_users": 15},
    ),
    "grid": Experiment(
        "E5",
        "grid",
        "rate against power over F, M, alpha and CoMP",
        ("scenario.num_uavs", "scenario.num_users", "scenario.alpha", "scenario.comp"),
        ("scenario.num_uavs", "scenario.num_users", "scenario.alpha", "scenario.comp"),
    ),
    "motion": Experiment(
        "E6",
        "motion",
        "constant acceleration against constant velocity",
        ("scenario.motion",),
        ("scenario.motion",),
        {"scenario.motion": ["constant_acceleration", "constant_velocity"]},
        {"scenario.alpha": 0.8},
    ),
}
GENERIC = "generic"

# override keys that do not make a variant: the replicate, the experiment itself, the budget
# preset, Hydra's own settings (hydra.*, hydra/launcher=...), and settings without effect on results
IGNORED_OVERRIDES = ("seed", "experiment", "budget", "progress", "resume", "train.threads")
IGNORED_PREFIXES = ("hydra", "budget.", "logger")


def _ignored(key: str) -> bool:
    return key in IGNORED_OVERRIDES or key.startswith(IGNORED_PREFIXES)


# --------------------------------------------------------------------------------------------
# reading a sweep
# --------------------------------------------------------------------------------------------
def canon(value) -> str:
    """One spelling per value: numbers as %.12g, booleans true/false, the rest as text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return format(float(value), ".12g")
    if value is None:
        return "null"
    if not isinstance(value, str):
        return json.dumps(value, sort_keys=True)
    text = value.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.lower() in ("true", "false"):
        return text.lower()
    if text.lower() in ("null", "none", "~"):
        return "null"
    try:
        return format(float(text), ".12g")
    except ValueError:
        return text


def parse_override(text: str) -> tuple[str, str]:
    """``+key=value`` -> (key, value); a deletion ``~key`` keeps its tilde."""
    text = str(text).strip()
    if text.startswith("~"):
        return text, ""
    key, _, value = text.partition("=")
    return key.lstrip("+"), value


def _split_top(text: str) -> list[str]:
    """Split at commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def expand_sweep_value(value) -> list[str] | None:
    """The canonical values a Hydra sweep value stands for (None: a form this reader does not expand)."""
    if not isinstance(value, str):
        return [canon(value)]
    text = value.strip()
    call = re.fullmatch(r"(\w+)\((.*)\)", text)
    if call:
        fn, args = call.group(1), _split_top(call.group(2))
        if fn == "choice":
            return [canon(a) for a in args]
        if fn == "range":
            try:
                nums = [float(a.split("=")[-1]) for a in args]
            except ValueError:
                return None
            start, stop, step = (0.0, nums[0], 1.0) if len(nums) == 1 else (*nums[:2], nums[2] if len(nums) > 2 else 1)
            if step == 0:
                return None
            count = max(0, math.ceil((stop - start) / step - 1e-9))
            return [canon(start + i * step) for i in range(count)]
        return None
    return [canon(p) for p in _split_top(text)]


@dataclass
class Job:
    path: Path
    status: str  # ok | incomplete | failed | not started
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
    final_eval: dict[str, float] = field(default_factory=dict)
    references: dict[str, dict | None] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _read_yaml(path: Path):
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return None


def _lookup(cfg: dict | None, dotted: str):
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv as float columns (empty cells: NaN)."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    columns = {}
    for name in rows[0]:
        values = []
        for row in rows:
            cell = row.get(name)
            try:
                values.append(float(cell) if cell not in (None, "") else math.nan)
            except ValueError:
                values.append(math.nan)
        columns[name] = np.asarray(values, dtype=float)
    return columns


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


def _folder_overrides(name: str) -> list[str] | None:
    """Overrides from a Hydra job folder name ``N_k=v,k=v`` (the default sweep subdir)."""
    match = re.fullmatch(r"\d+_(.+)", name)
    if not match:
        return None
    parts = re.split(r",(?=[+~]*[\w./@-]+=)", match.group(1))
    return parts if all("=" in p for p in parts) else None


def _expected_frames(cfg: dict | None) -> int | None:
    total = _lookup(cfg, "train.total_decisions")
    envs = _lookup(cfg, "train.num_envs")
    per_frame = _lookup(cfg, "scenario.decisions_per_frame")
    if not all(isinstance(v, int) and v > 0 for v in (total, envs, per_frame)):
        return None
    return max(1, total // (envs * per_frame))


def load_job(path: Path) -> Job:
    files = [p for p in path.rglob("*") if p.is_file()]
    job = Job(path=path, status="failed")
    overrides = _read_yaml(path / ".hydra" / "overrides.yaml")
    if isinstance(overrides, list):
        job.overrides, job.overrides_from = [str(o) for o in overrides], ".hydra/overrides.yaml"
    else:
        from_name = _folder_overrides(path.name)
        if from_name is not None:
            job.overrides, job.overrides_from = from_name, "folder name"
    for candidate in (path / "config.yaml", path / ".hydra" / "config.yaml"):
        cfg = _read_yaml(candidate) if candidate.exists() else None
        if isinstance(cfg, dict):
            job.config = cfg
            break
    parsed = [parse_override(o) for o in job.overrides or []]
    experiment = _lookup(job.config, "experiment")
    if not experiment:
        experiment = next((v for k, v in parsed if k == "experiment"), None)
    job.experiment = str(experiment) if experiment else None
    seed = _lookup(job.config, "seed")
    if seed is None:
        seed = next((v for k, v in parsed if k == "seed"), None)
    try:
        job.seed = int(float(seed)) if seed is not None else None
    except ValueError:
        job.seed = None
    if job.overrides is not None:
        job.key = tuple(sorted((k, canon(v)) for k, v in parsed if not _ignored(k)))

    if not files:
        job.status, job.note = "not started", "empty folder"
        return job
    summary_path = path / "summary.json"
    if summary_path.exists():
        try:
            job.summary = json.loads(summary_path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            job.note = f"unreadable summary.json ({err})"
            return job
    if (path / "metrics.csv").exists():
        try:
            job.curves = read_metrics(path / "metrics.csv")
        except (OSError, csv.Error) as err:
            job.note = f"unreadable metrics.csv ({err})"
    if job.summary is None:
        error = path / "error.txt"
        if error.exists():
            lines = [line.strip() for line in error.read_text(errors="replace").splitlines() if line.strip()]
            job.note = f"error.txt: {lines[-1] if lines else '(empty)'}"
        else:
            job.note = "no summary.json (failed, killed, or still running)"
        return job
    frames, expected = job.summary.get("frames"), _expected_frames(job.config)
    if str(job.summary.get("checkpoint", "")).endswith("last.pt") or (
        expected is not None and isinstance(frames, int) and frames < expected
    ):
        job.status, job.note = "incomplete", f"stopped early: {frames} of {expected or '?'} frames"
        return job
    job.status = "ok"
    job.final_window = final_window_means(job.curves)
    if "reward" not in job.final_window and isinstance(job.summary.get("last_frames_reward"), int | float):
        job.final_window["reward"] = float(job.summary["last_frames_reward"])  # the same window
    job.final_eval = _clean_eval(job.summary.get("final_eval"))
    job.references = {name: _clean_eval(job.summary.get(key)) or None for name, key in REFERENCES.items()}
    return job


def _natural(path: Path):
    """Hydra's job folders in job order: 2_... before 10_..."""
    match = re.match(r"(\d+)", path.name)
    return (0, int(match.group(1)), path.name) if match else (1, 0, path.name)


_JOB_MARKERS = {"summary.json", "metrics.csv", "config.yaml", "error.txt", ".hydra", "checkpoints"}


def find_job_folders(sweep: Path) -> list[Path]:
    """Job folders under ``sweep`` (or ``sweep`` itself when it is one run's folder); empty ones too."""
    if any((sweep / m).exists() for m in ("summary.json", "metrics.csv", ".hydra")):
        return [sweep]
    jobs: list[Path] = []

    def walk(folder: Path, depth: int) -> None:
        for child in sorted(folder.iterdir(), key=_natural):
            if not child.is_dir() or child.name.startswith("."):
                continue
            names = {p.name for p in child.iterdir()}
            if names & _JOB_MARKERS or not names:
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
    params = _lookup(hydra_cfg, "sweeper.params") or {}
    for key, value in params.items() if isinstance(params, dict) else []:
        dims[parse_override(f"{key}=")[0]] = expand_sweep_value(value)
    for text in _lookup(hydra_cfg, "overrides.task") or []:  # the command line wins over sweeper.params
        key, value = parse_override(text)
        dims[key] = expand_sweep_value(value)
    experiment = data.get("experiment") or (dims.get("experiment") or [None])[0]
    seeds = None
    if dims.get("seed"):
        try:
            seeds = [int(float(s)) for s in dims["seed"]]
        except ValueError:
            seeds = None
    kept = {k: v for k, v in dims.items() if not _ignored(k)}
    variants = None
    if all(v is not None for v in kept.values()):
        names = sorted(kept)
        variants = [tuple(zip(names, combo, strict=True)) for combo in itertools.product(*(kept[n] for n in names))]
    return SweepPlan(str(experiment) if experiment else None, variants, seeds)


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

    def estimate(self, source: str, metric: str) -> Estimate:
        return mean_ci(getattr(j, source).get(metric) for j in self.ok_jobs)

    def values(self, source: str, metric: str) -> list[float]:
        return [getattr(j, source)[metric] for j in self.ok_jobs if metric in getattr(j, source)]


def _factor_from_key(key: tuple, exp: Experiment, factor: str):
    names = {factor} | ({"algo", "algo.name"} if factor == "algo.name" else set())
    for k, v in key:
        if k in names:
            return _typed(v)
    return None


def _typed(text: str):
    text = canon(text)
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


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
    groups: dict[tuple[str, tuple], Variant] = {}
    unidentified = []
    for job in jobs:
        if job.key is None:
            unidentified.append(job)
            continue
        experiment = job.experiment or sweep_experiment or "unnamed"
        variant = groups.setdefault((experiment, job.key), Variant(job.key, experiment))
        variant.jobs.append(job)
    if plan and plan.variants is not None:
        experiment = sweep_experiment or "unnamed"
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
                value = _lookup(cfg, factor) if cfg else None
                variant.factor_values[factor] = (
                    value if value is not None else _factor_from_key(variant.key, exp, factor)
                )
        for factor, listed in exp.spec_values.items():  # SPEC 10's values missing from the sweep
            present = {canon(v.factor_values.get(factor)) for v in variants}
            for value in listed:
                if canon(value) not in present and len(exp.factors) == 1:
                    item = (exp.override_keys[0] if factor == "algo.name" else factor, canon(value))
                    key = tuple(sorted((*common, item)))
                    variants.append(Variant(key, name, origin="listed in SPEC 10, not in this sweep", common=common))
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


# --------------------------------------------------------------------------------------------
# formatting
# --------------------------------------------------------------------------------------------
def fmt(x: float | None, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return MISSING
    text = f"{x:.{digits}g}"
    return "0" if text in ("-0", "0") else text


def fmt_estimate(est: Estimate, expected_n: int | None = None) -> str:
    if est.n == 0:
        return MISSING
    if est.half_width is None:
        return f"{fmt(est.mean)} (n=1: CI undefined)"
    half = 0.0 if est.half_width <= 1e-9 * max(1.0, abs(est.mean)) else est.half_width  # float noise
    text = f"{fmt(est.mean)} ± {fmt(half, 2)}"
    return text if expected_n in (None, est.n) else f"{text} (n={est.n})"


def fmt_pct(x: float | None) -> str:
    return "undefined" if x is None else f"{100 * x:+.1f}%"


def _seed_list(jobs: list[Job]) -> str:
    seeds = sorted(j.seed for j in jobs if j.seed is not None)
    unknown = sum(1 for j in jobs if j.seed is None)
    text = ",".join(str(s) for s in seeds)
    return text + (f"{',' if text else ''}{unknown}x ?" if unknown else "")


def _seeds_word(jobs: list[Job]) -> str:
    return "seed" if len(jobs) == 1 else "seeds"


def _runs_cell(variant: Variant, plan: SweepPlan | None) -> tuple[str, str]:
    ok = variant.ok_jobs
    bad = [j for j in variant.jobs if not j.ok]
    of = f" of {len(plan.seeds)}" if plan and plan.seeds and not variant.origin else ""
    ok_cell = f"{len(ok)}{of}" + (f" ({_seeds_word(ok)} {_seed_list(ok)})" if ok else "")
    if not bad:
        return ok_cell, "0"
    kinds = {}
    for job in bad:
        kinds.setdefault(job.status, []).append(job)
    bad_cell = "; ".join(f"{len(js)} {status} ({_seeds_word(js)} {_seed_list(js)})" for status, js in kinds.items())
    return ok_cell, f"**{bad_cell}**"


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, stem: str) -> list[Path]:
    paths = [out / f"{stem}.png", out / f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=120, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    _pyplot().close(fig)
    return paths


def curve_band(jobs: list[Job], column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per frame the mean over runs and the 95% t band (NaN where fewer than two runs)."""
    runs = [(j.curves["frame"], j.curves[column]) for j in jobs if column in j.curves and "frame" in j.curves]
    if not runs:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    frames = np.unique(np.concatenate([f[np.isfinite(f)] for f, _ in runs]))
    table = np.full((len(runs), len(frames)), np.nan)
    for i, (f, v) in enumerate(runs):
        ok = np.isfinite(f)
        table[i, np.searchsorted(frames, f[ok])] = v[ok]
    count = np.isfinite(table).sum(0)
    keep = count > 0
    frames, table, count = frames[keep], table[:, keep], count[keep]
    mean = np.nanmean(table, axis=0)
    half = np.full(len(frames), np.nan)
    many = count >= 2
    if many.any():
        sd = np.nanstd(table[:, many], axis=0, ddof=1)
        tq = np.array([t_quantile((1 + LEVEL) / 2, n - 1) for n in count[many]])
        half[many] = tq * sd / np.sqrt(count[many])
    return frames, mean, mean - half, mean + half


def _plot_curves(ax, variants: list[Variant], names: dict, metric: str, colours: dict) -> bool:
    drawn = False
    for variant in variants:
        frames, mean, lo, hi = curve_band(variant.ok_jobs, f"train/{metric}")
        if len(frames) == 0:
            continue
        colour = colours.get(id(variant))
        n = len(variant.ok_jobs)
        (line,) = ax.plot(frames, mean, color=colour, lw=1.4, label=f"{names[id(variant)]} (n={n})")
        ax.fill_between(frames, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        drawn = True
    ax.set_xlabel("frame")
    ax.set_ylabel(METRIC_LABEL[metric])
    ax.grid(alpha=0.3)
    return drawn


def _single_reference(variants: list[Variant], name: str) -> Estimate | None:
    """The reference's eval reward when all the variants share one reference setting."""
    groups = _reference_groups(variants)
    if len(groups) != 1:
        return None
    (jobs,) = groups.values()
    return mean_ci((j.references.get(name) or {}).get("reward") for j in jobs)


def _reference_groups(variants: list[Variant]) -> dict[str, list[Job]]:
    """Ok jobs grouped by the setting their references ran in (scenario and held-out seeds)."""
    groups: dict[str, list[Job]] = {}
    for variant in variants:
        for job in variant.ok_jobs:
            cfg = job.config or {}
            setting = {
                "scenario": cfg.get("scenario"),
                "eval": [_lookup(cfg, f"train.{k}") for k in ("eval_seed", "eval_envs", "eval_frames")],
            }
            groups.setdefault(json.dumps(setting, sort_keys=True, default=str), []).append(job)
    return groups


def _display_names(exp: Experiment | None, variants: list[Variant]) -> dict:
    names = {}
    for variant in variants:
        fv = variant.factor_values
        if exp is None:
            name = variant.label
        elif exp.name == "alpha_sweep":
            name = f"α = {fmt(_num(fv.get('scenario.alpha')), 3)}"
        elif exp.name == "min_rate_sweep":
            name = f"R_min = {fmt(_num(fv.get('scenario.min_user_rate')), 3)} b/s"
        elif exp.name == "algorithms":
            name = str(fv.get("algo.name"))
        elif exp.name == "comp":
            name = "CoMP" if fv.get("scenario.comp") is True else "no CoMP"
        elif exp.name == "motion":
            name = str(fv.get("scenario.motion")).replace("_", " ")
        else:
            name = variant.label
        names[id(variant)] = name
    # variants that differ in more than the factor keep their full label
    seen: dict[str, int] = {}
    for name in names.values():
        seen[name] = seen.get(name, 0) + 1
    for variant in variants:
        if seen[names[id(variant)]] > 1:
            names[id(variant)] = f"{names[id(variant)]} [{variant.label}]"
    return names


def _num(value) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _colours(variants: list[Variant], factor: str | None = None) -> dict:
    plt = _pyplot()
    if factor:
        values = [_num(v.factor_values.get(factor)) for v in variants]
        finite = [x for x in values if x is not None]
        if finite:
            lo, hi = min(finite), max(finite)
            cmap = plt.get_cmap("viridis")
            return {
                id(v): cmap(0.9 * ((x - lo) / (hi - lo) if hi > lo else 0.5)) if x is not None else None
                for v, x in zip(variants, values, strict=True)
            }
    cmap = plt.get_cmap("tab10")
    return {id(v): cmap(i % 10) for i, v in enumerate(variants)}


def figure_curves(
    variants: list[Variant], exp: Experiment | None, metrics, out: Path, stem: str, title: str, colour_by=None
):
    plt = _pyplot()
    shown = [v for v in variants if v.ok_jobs]
    if not shown:
        return []
    names, colours = _display_names(exp, shown), _colours(shown, colour_by)
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        _plot_curves(ax, shown, names, metric, colours)
        if metric == "reward" and exp is not None and exp.name in ("algorithms", "comp", "motion"):
            for ref, style in (("heuristic", "--"), ("random", ":")):
                est = _single_reference(variants, ref)
                if est is not None and est.n:
                    ax.axhline(est.mean, color="k", ls=style, lw=1, label=f"{ref} policy (eval)")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title + "  (mean over seeds, 95% t band)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, stem)


def figure_min_rate(variants: list[Variant], out: Path, stem: str):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    drawn = False
    positive = all((_num(v.factor_values.get("scenario.min_user_rate")) or 0) > 0 for v in variants if v.ok_jobs)
    for source, marker, label in (
        ("final_window", "o-", "training, final window"),
        ("final_eval", "s--", "final eval"),
    ):
        xs, ys, errs = [], [], []
        for variant in variants:
            x = _num(variant.factor_values.get("scenario.min_user_rate"))
            est = variant.estimate(source, "total_rate_mbps")
            if x is None or est.n == 0:
                continue
            xs.append(x)
            ys.append(est.mean)
            errs.append(est.half_width or 0.0)
            for value in variant.values(source, "total_rate_mbps"):
                ax.plot(x, value, marker[0], color="0.6", ms=3, alpha=0.6)
        if xs:
            ax.errorbar(xs, ys, yerr=errs, fmt=marker, capsize=3, label=label)
            drawn = True
    if not drawn:
        plt.close(fig)
        return []
    if positive:
        ax.set_xscale("log")
    ax.set_xlabel("R_min (b/s)" + ("" if positive else " (linear: a value <= 0)"))
    ax.set_ylabel("total rate (Mb/s)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("E2: total rate against R_min (mean, 95% CI; grey: seeds)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, stem)


def figure_grid(variants: list[Variant], out: Path, stem: str):
    plt = _pyplot()
    from matplotlib.lines import Line2D

    shown = [
        v
        for v in variants
        if v.estimate("final_window", "total_power_w").n and v.estimate("final_window", "total_rate_mbps").n
    ]
    if not shown:
        return []
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    cmap = plt.get_cmap("viridis")
    markers = "osD^vP*Xh<>"
    fm_values = sorted(
        {
            (_num(v.factor_values.get("scenario.num_uavs")), _num(v.factor_values.get("scenario.num_users")))
            for v in shown
        },
        key=lambda t: tuple(-1 if x is None else x for x in t),
    )
    for variant in shown:
        fv = variant.factor_values
        power = variant.estimate("final_window", "total_power_w")
        rate = variant.estimate("final_window", "total_rate_mbps")
        alpha = _num(fv.get("scenario.alpha"))
        colour = cmap(alpha if alpha is not None else 0.5)
        fm = (_num(fv.get("scenario.num_uavs")), _num(fv.get("scenario.num_users")))
        filled = fv.get("scenario.comp") is not False
        ax.errorbar(
            power.mean,
            rate.mean,
            xerr=power.half_width or 0.0,
            yerr=rate.half_width or 0.0,
            fmt=markers[fm_values.index(fm) % len(markers)],
            color=colour,
            mfc=colour if filled else "none",
            mec=colour,
            ms=8,
            capsize=2,
            lw=1,
        )
    handles = [
        Line2D([], [], ls="", marker=markers[i % len(markers)], color="0.3", label=f"F={fmt(f, 3)}, M={fmt(m, 3)}")
        for i, (f, m) in enumerate(fm_values)
    ]
    handles += [
        Line2D([], [], ls="", marker="o", color="0.3", label="CoMP on (filled)"),
        Line2D([], [], ls="", marker="o", color="0.3", mfc="none", label="CoMP off (hollow)"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="best")
    scalar = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(scalar, ax=ax, label="alpha")
    ax.set_xlabel("total power (W), training final window")
    ax.set_ylabel("total rate (Mb/s), training final window")
    ax.grid(alpha=0.3)
    ax.set_title("E5: rate against power, one point per variant (95% CI bars)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, stem)


TRAJECTORY_DECISIONS = 2000  # the default rollout: one episode, at most this many decisions


def rollout_trajectories(checkpoint: Path, frames: int | None = None) -> dict:
    """Positions of the UAVs and users under a trained policy, deterministic, one held-out scenario.

    ``frames`` defaults to one episode (at most ``TRAJECTORY_DECISIONS`` decisions); it is capped
    at one episode, so that no reset breaks the tracks.
    """
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from uavvlc.env import UavVlcEnv
    from uavvlc.train import load_policy

    actor, run = load_policy(checkpoint)
    if frames is None:
        frames = max(1, TRAJECTORY_DECISIONS // run.scenario.decisions_per_frame)
    frames = max(1, min(frames, run.scenario.frames_per_episode))  # one episode: no reset jump
    env = UavVlcEnv(run.scenario, batch_size=1, seed=run.train.eval_seed)
    steps = frames * run.scenario.decisions_per_frame
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(steps, actor, break_when_any_done=False)

    def track(name: str) -> np.ndarray:
        positions = data.get(("state", name))[0]
        last = data.get(("next", "state", name))[0, -1:]
        return torch.cat([positions, last]).double().cpu().numpy()  # [T + 1, n, 3]

    return {
        "uav": track("uav_position"),
        "user": track("user_position"),
        "frames": frames,
        "seed": run.train.eval_seed,
        "algo": run.algo.name,
    }


def figure_trajectories(traj: dict, out: Path, stem: str, title: str):
    plt = _pyplot()
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("tab10")
    for f in range(traj["uav"].shape[1]):
        xyz = traj["uav"][:, f]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=cmap(f % 10), lw=1.6, label=f"UAV {f}")
        ax.scatter(*xyz[0], color=cmap(f % 10), marker="o", s=20)
        ax.scatter(*xyz[-1], color=cmap(f % 10), marker="^", s=30)
    for m in range(traj["user"].shape[1]):
        xyz = traj["user"][:, m]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color="0.5", lw=0.8, label="users" if m == 0 else None)
        ax.scatter(*xyz[-1], color="0.4", marker="x", s=12)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=9)
    return _save(fig, out, stem)


# --------------------------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------------------------
DEFINITIONS = f"""\
## Definitions

- **Job status.** *ok*: the folder has `summary.json` and the run reached its planned frames
  (`train.total_decisions // (train.num_envs * scenario.decisions_per_frame)`); *incomplete*: a
  `summary.json` of a run stopped early (signal; its checkpoint is `last.pt`); *failed*: a folder
  with content but no `summary.json` (the last line of `error.txt` is shown; a job still running
  looks the same); *not started*: an empty folder. Only ok runs enter any number.
- **Variant.** The jobs with the same overrides (`.hydra/overrides.yaml`, else parsed from the
  Hydra folder name `N_key=value,...`), leaving out {", ".join(f"`{k}`" for k in IGNORED_OVERRIDES)}
  and every key starting with {", ".join(f"`{p}`" for p in IGNORED_PREFIXES)} (Hydra's own settings,
  launchers, budget presets, loggers); values are compared as numbers where they are numbers. The
  variant's ok seeds are its replicates. A variant listed in `multirun.yaml` (the sweep's plan) or
  in SPEC 10 without any job folder is listed as missing.
- **Final-window mean (one run).** The mean of a `train/` column of `metrics.csv` over its last
  w = max(1, floor(T/10)) rows (T frames): the same window as `summary.json`'s
  `last_frames_reward`. Training frames carry exploration noise.
- **Final eval (one run).** `summary.json`'s `final_eval`: the deterministic policy on the held-out
  scenarios after training. The references are `summary.json`'s `heuristic_policy_eval` and
  `random_policy_eval` on the same held-out scenarios (evaluations, not training windows; the same
  rows stand in both tables). A reference absent from every summary is "missing".
- **Across seeds.** For the n ok runs of a variant: the mean x̄, the sample standard deviation s
  (n-1 in the denominator) and the {LEVEL:.0%} interval x̄ ± t(0.975, n-1)·s/sqrt(n) (Student t),
  printed as `x̄ ± half-width`. n = 1: the interval is undefined and said so. No ok run:
  "{MISSING}", and no number is printed. Curves: at every frame the mean over the ok runs with the
  same t band (where n >= 2); x-axis = frame.
- **Relative effect of A over B.** e = (ā - b̄)/|b̄|. Dividing by |b̄| keeps the sign of ā - b̄,
  so e > 0 means A's value is larger also when rewards are negative (e = +0.08: A's mean reward
  lies 8% of |b̄| above B's; with negative rewards that is an 8% smaller penalty). Interval
  (Welch-style, no bootstrap): e ± t(0.975, ν)·sqrt(v_A + v_B) with the first-order delta method
  for ā/b̄, v_A = s_A²/(n_A·b̄²), v_B = ā²·s_B²/(n_B·b̄⁴), and the Welch-Satterthwaite degrees of
  freedom ν = (v_A + v_B)² / (v_A²/(n_A-1) + v_B²/(n_B-1)); it needs n_A, n_B >= 2.
- **Trend** (E1, E2). The OLS slope of the runs' values (one point per ok run, seeds pooled)
  against x (E1: alpha; E2: log10 R_min), with the interval slope ± t(0.975, n-2)·SE; beside it
  Spearman's rank correlation ρ of the variant means with x (descriptive, no interval).
- **Verdict.** *reproduced*: the {LEVEL:.0%} interval excludes 0 on the claimed side; *not
  reproduced*: it excludes 0 on the other side, or it lies inside (-c/2, +c/2), a clearly
  smaller effect than claimed; c is the claimed size (E4: +12%, E6: +8%), or, for the claims of a
  direction only, c = {NO_EFFECT_DIRECTIONAL:.0%} (E3: of the relative effect; E1, E2: of the
  mean |value|, as the fitted change over the swept range of x); *inconclusive*: otherwise, or when
  the interval is undefined or a variant it needs has no ok run. The verdict is taken on the
  training final window (the paper's figures are training curves); the final eval's is given
  beside it.
"""


@dataclass
class Claim:
    text: str
    lines: list[str]
    verdict: str


def _pairwise_claim(
    variants: list[Variant], exp: Experiment, a_value, b_values, text: str, size: float | None
) -> Claim:
    factor = exp.factors[0]
    contexts: dict[tuple, dict[str, Variant]] = {}
    for variant in variants:
        context = tuple((k, v) for k, v in variant.key if k not in exp.override_keys)
        contexts.setdefault(context, {})[canon(variant.factor_values.get(factor))] = variant
    lines, verdicts = [], []
    for context, by_value in contexts.items():
        a = by_value.get(canon(a_value))
        prefix = f"[{', '.join(f'{k}={v}' for k, v in context)}] " if len(contexts) > 1 else ""
        for b_value in b_values:
            b = by_value.get(canon(b_value))
            name = f"{prefix}{a_value} over {b_value}"
            if a is None or b is None or not a.ok_jobs or not b.ok_jobs:
                lines.append(
                    f"- {name}: no ok runs of {a_value if a is None or not a.ok_jobs else b_value}: **inconclusive**"
                )
                verdicts.append("inconclusive")
                continue
            parts = []
            for source, label in (("final_window", "training final window"), ("final_eval", "final eval")):
                eff = relative_effect(a.values(source, "reward"), b.values(source, "reward"))
                word = verdict(eff.lo, eff.hi, +1, (size or NO_EFFECT_DIRECTIONAL) / 2)
                if source == "final_window":
                    verdicts.append(word)
                interval = (
                    f"[{fmt_pct(eff.lo)}, {fmt_pct(eff.hi)}]" + (f", ν = {eff.dof:.1f}" if eff.dof else "")
                    if eff.lo is not None
                    else f"interval undefined ({eff.note})"
                )
                inside = ""
                if size is not None and eff.lo is not None:
                    inside = (
                        f"; the paper's {fmt_pct(size)} {'lies' if eff.lo <= size <= eff.hi else 'does not lie'} inside"
                    )
                parts.append(
                    f"{label}: e = {fmt_pct(eff.value)} {interval} (n = {eff.n[0]} vs {eff.n[1]}){inside}: **{word}**"
                )
            lines.append(f"- {name} (reward): " + "; ".join(parts))
    overall = _overall(verdicts)
    return Claim(text, lines, overall)


def _overall(verdicts: list[str]) -> str:
    if not verdicts:
        return "inconclusive"
    if "not reproduced" in verdicts:
        return "not reproduced"
    if all(v == "reproduced" for v in verdicts):
        return "reproduced"
    return "inconclusive"


def _trend_claim(
    variants: list[Variant], exp: Experiment, metric: str, direction: int, text: str, log_x: bool
) -> Claim:
    factor = exp.factors[0]
    lines, verdicts = [], []
    contexts: dict[tuple, list[Variant]] = {}
    for variant in variants:
        context = tuple((k, v) for k, v in variant.key if k not in exp.override_keys)
        contexts.setdefault(context, []).append(variant)
    unit = METRIC_LABEL[metric] + (" per decade of R_min" if log_x else " per unit alpha")
    for context, group in contexts.items():
        prefix = f"[{', '.join(f'{k}={v}' for k, v in context)}] " if len(contexts) > 1 else ""
        parts = []
        for source, label in (("final_window", "training final window"), ("final_eval", "final eval")):
            xs, ys, mx, my, skipped = [], [], [], [], 0
            for variant in group:
                x = _num(variant.factor_values.get(factor))
                values = variant.values(source, metric)
                if x is None or not values:
                    continue
                if log_x and x <= 0:
                    skipped += 1
                    continue
                x = math.log10(x) if log_x else x
                xs += [x] * len(values)
                ys += values
                mx.append(x)
                my.append(sum(values) / len(values))
            eff = slope_ci(xs, ys)
            margin = None  # "clearly no effect": the fitted change over the swept range within ±5% of mean |y|
            if xs and max(xs) > min(xs) and any(ys):
                margin = NO_EFFECT_DIRECTIONAL / 2 * (sum(abs(v) for v in ys) / len(ys)) / (max(xs) - min(xs))
            word = verdict(eff.lo, eff.hi, direction, margin)
            if source == "final_window":
                verdicts.append(word)
            rho = spearman(mx, my)
            interval = f"[{fmt(eff.lo)}, {fmt(eff.hi)}]" if eff.lo is not None else f"interval undefined ({eff.note})"
            note = f"; {skipped} variant(s) with R_min <= 0 left out" if skipped else ""
            parts.append(
                f"{label}: slope = {fmt(eff.value)} {interval} {unit} (n = {len(ys)} runs, "
                f"{len(mx)} variants), Spearman ρ of the means = {fmt(rho, 3) if rho is not None else 'undefined'}"
                f"{note}: **{word}**"
            )
        lines.append(f"- {prefix}" + "; ".join(parts))
    return Claim(text, lines, _overall(verdicts))


def claims_for(exp: Experiment, variants: list[Variant]) -> list[Claim]:
    if exp.name == "motion":
        return [
            _pairwise_claim(
                variants,
                exp,
                "constant_acceleration",
                ["constant_velocity"],
                "Constant acceleration gives about +8% reward over constant velocity (E6).",
                0.08,
            )
        ]
    if exp.name == "comp":
        return [_pairwise_claim(variants, exp, True, [False], "CoMP gives about +12% reward over non-CoMP (E4).", 0.12)]
    if exp.name == "algorithms":
        return [
            _pairwise_claim(
                variants,
                exp,
                "modified",
                ["maddpg", "dec_maddpg", "ddpg"],
                "The proposed (modified) MADDPG earns more reward than MADDPG, dec-MADDPG and DDPG (E3).",
                None,
            )
        ]
    if exp.name == "min_rate_sweep":
        return [
            _trend_claim(variants, exp, "total_rate_mbps", -1, "The total rate falls as R_min rises (E2).", log_x=True)
        ]
    if exp.name == "alpha_sweep":
        return [_trend_claim(variants, exp, "total_power_w", +1, "The power rises with alpha (E1).", log_x=False)]
    return []


def _table(variants: list[Variant], source: str, plan: SweepPlan | None) -> list[str]:
    head = ["variant", "ok runs", "failed / not started"] + [METRIC_LABEL[m] for m in TABLE_METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant in variants:
        ok_cell, bad_cell = _runs_cell(variant, plan)
        n_ok = len(variant.ok_jobs)
        if n_ok:
            cells = [fmt_estimate(variant.estimate(source, m), n_ok) for m in TABLE_METRICS]
        else:
            cells = [MISSING] * len(TABLE_METRICS)
        lines.append("| " + " | ".join([variant.label, ok_cell, bad_cell, *cells]) + " |")
    groups = _reference_groups(variants)
    for ref in REFERENCES:
        if len(groups) <= 1:
            jobs = next(iter(groups.values()), [])
            lines.append(_reference_row(f"*{ref} policy (reference, eval)*", jobs, ref))
        else:
            for variant in variants:
                lines.append(
                    _reference_row(f"*{ref} policy (reference, eval) @ {variant.label}*", variant.ok_jobs, ref)
                )
    return lines


def _reference_row(label: str, jobs: list[Job], ref: str) -> str:
    blocks = [j.references.get(ref) for j in jobs if j.references.get(ref)]
    if not blocks:
        cells = [MISSING] * len(TABLE_METRICS)
        count = "0"
    else:
        cells = [fmt_estimate(mean_ci(b.get(m) for b in blocks), len(blocks)) for m in TABLE_METRICS]
        count = f"{len(blocks)} (from the runs' summaries)"
    return "| " + " | ".join([label, count, "", *cells]) + " |"


def _figure_links(paths: list[Path], root: Path) -> list[str]:
    pngs = [p for p in paths if p.suffix == ".png"]
    out = []
    for png in pngs:
        rel = png.relative_to(root).as_posix()
        out.append(f"![{png.stem}]({rel})  ")
        out.append(f"[{png.stem}.pdf]({png.with_suffix('.pdf').relative_to(root).as_posix()})")
        out.append("")
    return out


def _setting_notes(exp: Experiment, variants: list[Variant]) -> list[str]:
    notes = []
    for path, wanted in exp.spec_setting.items():
        seen = {canon(_lookup(j.config, path)) for v in variants for j in v.ok_jobs if j.config}
        if seen and seen != {canon(wanted)}:
            notes.append(
                f"Note: SPEC 10 runs this at {path}={canon(wanted)}; these runs have {', '.join(sorted(seen))}."
            )
    return notes + [""] if notes else notes


def _budget_line(variants: list[Variant]) -> str:
    frames = sorted({j.summary.get("frames") for v in variants for j in v.ok_jobs if j.summary} - {None})
    decisions = sorted({j.summary.get("decisions") for v in variants for j in v.ok_jobs if j.summary} - {None})
    if not frames:
        return ""
    return f"Ok runs: {', '.join(map(str, frames))} frames, {', '.join(map(str, decisions))} decisions each."


def _pick_trajectory_job(sweep: Sweep) -> tuple[Job, Variant] | None:
    """The first variant's (in report order) lowest-seed ok run with a final checkpoint."""
    for variants in sweep.variants.values():
        for variant in variants:
            for job in sorted(variant.ok_jobs, key=lambda j: (j.seed is None, j.seed or 0)):
                if (job.path / "checkpoints" / "final.pt").exists():
                    return job, variant
    return None


def build_report(
    root: str | Path,
    trajectory: bool = True,
    trajectory_frames: int | None = None,
    trajectory_run: str | Path | None = None,
) -> Path:
    """Read the sweep under ``root``; write its figures (PNG and PDF) and report.md there."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a folder")
    sweep = read_sweep(root)
    md = [f"# Sweep report: `{root.name}`", ""]
    md.append(f"Folder `{root}`: {len(sweep.jobs)} job folder(s); " + _status_counts(sweep.jobs) + ".")
    if sweep.plan:
        planned = len(sweep.plan.variants) if sweep.plan.variants is not None else "?"
        seeds = len(sweep.plan.seeds) if sweep.plan.seeds else "?"
        md.append(f"Planned in multirun.yaml: {planned} variant(s) x {seeds} seed(s).")
    md += ["", DEFINITIONS]

    all_verdicts = []
    for name, variants in sweep.variants.items():
        exp = EXPERIMENTS.get(name)
        heading = f"{exp.id}: {exp.title} (`{name}`)" if exp else f"Experiment `{name}` (not one of SPEC 10's: generic)"
        md += [f"## {heading}", ""]
        if exp:
            md += _setting_notes(exp, variants)
        if variants and variants[0].common:
            md += [
                "Overrides shared by all its variants: " + ", ".join(f"`{k}={v}`" for k, v in variants[0].common),
                "",
            ]
        budget = _budget_line(variants)
        if budget:
            md += [budget, ""]
        for source, title in (("final_window", "Training, final-window mean"), ("final_eval", "Final eval")):
            md += [f"### {title} ± 95% CI over seeds", ""]
            md += _table(variants, source, sweep.plan)
            md.append("")
        bad = [j for v in variants for j in v.jobs if not j.ok]
        if bad:
            md += ["Runs not used:", ""]
            md += [f"- `{j.path.relative_to(root).as_posix()}` (seed {j.seed}): {j.status}; {j.note}" for j in bad]
            md.append("")
        if exp:
            claims = claims_for(exp, variants)
            for claim in claims:
                md += [f"### Claim: {claim.text}", "", f"Verdict: **{claim.verdict}**", ""] + claim.lines + [""]
                all_verdicts.append((exp.id, claim.text, claim.verdict))
        paths = _figures(exp, name, variants, root)
        md += _figure_links(paths, root) if paths else ["No figure: no ok runs with metrics.", ""]

    if sweep.unidentified:
        md += ["## Job folders whose variant is unknown", ""]
        md += ["No overrides.yaml and no Hydra folder name to read the overrides from; not counted anywhere.", ""]
        md += [f"- `{j.path.relative_to(root).as_posix() or '.'}`: {j.status}; {j.note}" for j in sweep.unidentified]
        md.append("")

    md += _trajectory_section(sweep, root, trajectory, trajectory_frames, trajectory_run)
    if all_verdicts:
        md += ["## Claims at a glance", "", "| experiment | claim | verdict |", "|---|---|---|"]
        md += [f"| {e} | {t} | **{v}** |" for e, t, v in all_verdicts]
        md.append("")
    md += _runs_table(sweep, root)
    out = root / "report.md"
    out.write_text("\n".join(md) + "\n")
    return out


def _status_counts(jobs: list[Job]) -> str:
    counts: dict[str, int] = {}
    for job in jobs:
        counts[job.status] = counts.get(job.status, 0) + 1
    return ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "none"


def _figures(exp: Experiment | None, name: str, variants: list[Variant], root: Path) -> list[Path]:
    if exp is None:
        return figure_curves(variants, None, TABLE_METRICS, root, f"{_safe(name)}_curves", f"{name}")
    stem = f"{exp.id.lower()}_{exp.name}"
    if exp.name == "alpha_sweep":
        metrics = ("reward", "total_rate_mbps", "total_power_w")
        return figure_curves(variants, exp, metrics, root, stem, "E1: convergence over alpha", "scenario.alpha")
    if exp.name == "min_rate_sweep":
        return figure_min_rate(variants, root, stem)
    if exp.name == "algorithms":
        return figure_curves(variants, exp, ("reward",), root, stem, "E3: algorithms")
    if exp.name == "comp":
        return figure_curves(variants, exp, ("reward", "total_rate_mbps"), root, stem, "E4: CoMP vs non-CoMP")
    if exp.name == "grid":
        return figure_grid(variants, root, stem)
    if exp.name == "motion":
        return figure_curves(variants, exp, ("reward",), root, stem, "E6: acceleration vs velocity")
    return []


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name)


def _trajectory_section(sweep: Sweep, root: Path, enabled: bool, frames: int, chosen) -> list[str]:
    md = ["## E7: UAV trajectories and user tracks of a trained policy", ""]
    if not enabled:
        return md + ["Not drawn (--no-trajectory).", ""]
    if chosen is not None:
        chosen = Path(chosen)
        checkpoint = chosen if chosen.suffix == ".pt" else chosen / "checkpoints" / "final.pt"
        label = where = str(chosen)
    else:
        picked = _pick_trajectory_job(sweep)
        if picked is None:
            return md + ["Not drawn: no ok run with `checkpoints/final.pt`.", ""]
        job, variant = picked
        checkpoint = job.path / "checkpoints" / "final.pt"
        where = job.path.relative_to(root).as_posix() or "."
        label = f"{variant.experiment}: {variant.label}, seed {job.seed}"
    try:
        traj = rollout_trajectories(checkpoint, frames)
    except Exception as err:  # noqa: BLE001 - the report goes on and says why
        return md + [f"Not drawn: the rollout of `{checkpoint}` failed: {type(err).__name__}: {err}", ""]
    short = label if len(label) <= 80 else label[:77] + "..."
    title = f"E7: {traj['algo']} policy, {short}\n{traj['frames']} frames, deterministic, env seed {traj['seed']}"
    paths = figure_trajectories(traj, root, "e7_trajectories", title)
    md.append(
        f"Run `{where}` ({label}): its `checkpoints/final.pt` (`uavvlc.train.load_policy`), rolled out "
        f"deterministically for {traj['frames']} frames on one held-out scenario "
        f"(env seed = `train.eval_seed` = {traj['seed']}); "
        "circles: start, triangles: end of the UAVs; grey: user tracks (x: end)."
    )
    md.append("")
    return md + _figure_links(paths, root)


def _runs_table(sweep: Sweep, root: Path) -> list[str]:
    md = ["## All job folders", "", "| folder | experiment | seed | status | note |", "|---|---|---|---|---|"]
    for job in sweep.jobs:
        rel = job.path.relative_to(root).as_posix() or "."
        seed = job.seed if job.seed is not None else "?"
        md.append(f"| `{rel}` | {job.experiment or '-'} | {seed} | {job.status} | {job.note} |")
    md.append("")
    return md


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="uavvlc-report", description="Figures (PNG, PDF) and report.md of a sweep folder of uavvlc.train runs."
    )
    parser.add_argument("sweep", type=Path, help="a Hydra multirun sweep folder (or one run folder)")
    parser.add_argument("--no-trajectory", action="store_true", help="skip E7's rollout of a trained policy")
    parser.add_argument(
        "--trajectory-frames",
        type=int,
        default=None,
        help=f"frames of E7's rollout (default: one episode, at most {TRAJECTORY_DECISIONS} decisions)",
    )
    parser.add_argument("--trajectory-run", type=Path, default=None, help="E7's run folder or checkpoint")
    args = parser.parse_args(argv)
    try:
        path = build_report(args.sweep, not args.no_trajectory, args.trajectory_frames, args.trajectory_run)
    except FileNotFoundError as err:
        raise SystemExit(str(err)) from None
    text = path.read_text()
    figures = sorted(p.name for p in path.parent.glob("*.png") if f"]({p.name})" in text)
    print(f"wrote {path} and {len(figures)} figure(s) (PNG and PDF): {', '.join(figures)}")


if __name__ == "__main__":
    main()
