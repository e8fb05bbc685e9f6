"""The learning ladder's tables [D16]: per rung and seed, the learned policy beside its references.

A ladder sweep (``python -m uavvlc.ladder``, ``conf/experiment/ladder.yaml``) trains one
configuration on the chosen rungs (``scenario=L1 ... L6``) and seeds. Per rung and seed the table
holds, steady state ([D14]: the mean over the episode's last 10% of frames) and episode mean:

- the learned policy's final evaluation, and the ceiling [D17] and random references of the same
  run (the same held-out scenarios; random on the agents' part only under partial control [D15]);
- the heuristic at its best coverage margin on that rung (the scan of [D16], on the same
  held-out scenarios: ``margin_scan``);
- the closure from the ceiling, ``(learned - ceiling) / (heuristic - ceiling)`` (the judged one),
  and from random, ``(learned - random) / (heuristic - random)``.

Per rung, the mean over seeds with a 95% Student-t interval, and whether the learner is sound
there (every seed closes at least ``sound_closure`` of the ceiling-to-heuristic gap, steady state).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

from uavvlc.report.formatting import fmt, fmt_estimate
from uavvlc.report.overrides import parse_override
from uavvlc.report.stats import mean_ci
from uavvlc.report.sweep import Job, find_job_folders, load_job

WINDOWS = {"steady": "steady_reward", "episode": "reward"}  # column prefix -> evaluation key
POLICIES = ("learned", "ceiling", "heuristic", "random")
CLOSURES = ("closure_ceiling", "closure_random")


def closure(value: float | None, low: float | None, high: float | None) -> float | None:
    """``(value - low) / (high - low)``: the share of the gap from ``low`` to ``high`` closed (None
    where a number is missing or the gap is 0)."""
    if value is None or low is None or high is None or high == low:
        return None
    return (value - low) / (high - low)


def best_margin(scan: dict[float, dict]) -> tuple[float, dict]:
    """The margin whose heuristic has the highest steady reward, and that evaluation (ties: the smallest margin)."""
    return max(sorted(scan.items()), key=lambda item: item[1]["steady_reward"])


@dataclass
class LadderRow:
    rung: str
    seed: int
    values: dict[str, float | None] = field(default_factory=dict)  # "{window}_{policy|closure}"
    margin: float | None = None
    status: str = "ok"
    # the closures whose gap (heuristic - ceiling, or heuristic - random) is below min_gap: undefined
    undefined: set[str] = field(default_factory=set)


def rung_of(job: Job) -> str | None:
    for key, value in (parse_override(o) for o in job.overrides or []):
        if key == "scenario":
            return str(value)
    return None


def job_row(job: Job, rung: str, scan: dict[float, dict], min_gap: float = 0.0) -> LadderRow:
    """One rung and seed: the job's learned, ceiling and random, the scan's best heuristic, the
    closures (undefined where the heuristic is less than ``min_gap`` above the closure's base)."""
    row = LadderRow(rung, job.seed if job.seed is not None else -1, status=job.status)
    margin, heuristic = best_margin(scan)
    row.margin = margin
    summary = job.summary or {}
    sources = {
        "learned": summary.get("final_eval") if job.ok else None,
        "ceiling": summary.get("ceiling_policy_eval"),
        "heuristic": heuristic,
        "random": summary.get("random_policy_eval"),
    }
    for window, key in WINDOWS.items():
        got = {name: _number(block, key) for name, block in sources.items()}
        row.values |= {f"{window}_{name}": got[name] for name in POLICIES}
        for name, base in (("closure_ceiling", got["ceiling"]), ("closure_random", got["random"])):
            gap = None if base is None or got["heuristic"] is None else got["heuristic"] - base
            if gap is not None and abs(gap) < min_gap:
                row.undefined.add(f"{window}_{name}")
                continue
            row.values[f"{window}_{name}"] = closure(got["learned"], base, got["heuristic"])
    return row


def _number(block, key: str) -> float | None:
    value = block.get(key) if isinstance(block, dict) else None
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def read_ladder(sweep: Path, scans: dict[str, dict[float, dict]], min_gap: float = 0.0) -> list[LadderRow]:
    """Rows of every job under ``sweep`` whose rung has a scan, in rung then seed order."""
    rows = []
    for folder in find_job_folders(sweep):
        job = load_job(folder)
        rung = rung_of(job)
        if rung in scans:
            rows.append(job_row(job, rung, scans[rung], min_gap))
    return sorted(rows, key=lambda row: (row.rung, row.seed))


def columns() -> list[str]:
    return [f"{window}_{name}" for window in WINDOWS for name in (*POLICIES, *CLOSURES)]


def write_csv(rows: list[LadderRow], path: Path) -> None:
    """One row per rung and seed, then per rung its means and 95% half-widths over seeds (``seed = mean``/``ci95``)."""
    header = ["rung", "seed", "status", "heuristic_margin_m", *columns()]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            cells = ["undefined" if c in row.undefined else row.values.get(c) for c in columns()]
            writer.writerow([row.rung, row.seed, row.status, row.margin, *cells])
        for rung, group in _by_rung(rows).items():
            estimates = {c: mean_ci([r.values.get(c) for r in group]) for c in columns()}
            writer.writerow([rung, "mean", "", group[0].margin, *(estimates[c].mean for c in columns())])
            writer.writerow([rung, "ci95", "", "", *(estimates[c].half_width for c in columns())])


def _by_rung(rows: list[LadderRow]) -> dict[str, list[LadderRow]]:
    out: dict[str, list[LadderRow]] = {}
    for row in rows:
        out.setdefault(row.rung, []).append(row)
    return out


def sound(group: list[LadderRow], threshold: float) -> bool | None:
    """Every seed of the rung closes at least ``threshold`` of the ceiling-to-heuristic gap (steady);
    None: undefined, the gap of some seed below ``min_gap`` (nothing to close)."""
    if any("steady_closure_ceiling" in row.undefined for row in group):
        return None
    values = [row.values.get("steady_closure_ceiling") for row in group]
    return bool(values) and all(v is not None and v >= threshold for v in values)


VERDICTS = {True: "sound", False: "not sound", None: "undefined (no ceiling-to-heuristic gap)"}


def markdown(rows: list[LadderRow], command: str, threshold: float, min_gap: float = 0.0) -> str:
    lines = [
        "# Learning ladder [D16]",
        "",
        f"Made by: `{command}`",
        "",
        "Whole-episode evaluation [D14] on the runs' held-out scenarios; steady = the mean over the "
        "episode's last 10% of frames. Closure from the ceiling = (learned - ceiling) / (heuristic - "
        "ceiling), from random = (learned - random) / (heuristic - random). The heuristic is the best of "
        "its coverage-margin scan on the rung (margin in m). Per rung: mean ± 95% t-interval over seeds; "
        f"sound = every seed closes at least {threshold:.0%} of the ceiling-to-heuristic gap (steady); a "
        f"closure whose gap is below {min_gap:g} is undefined (nothing to close), and so is the verdict.",
        "",
    ]
    for window in WINDOWS:
        lines += [f"## {window.capitalize()}", ""]
        lines += [
            "| rung | seed | learned | ceiling | heuristic (margin) | random | closure from ceiling "
            "| closure from random |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for rung, group in _by_rung(rows).items():
            for row in group:
                v = row.values
                cells = [fmt(v.get(f"{window}_{name}")) for name in POLICIES]
                cells[2] = f"{cells[2]} ({fmt(row.margin)})"
                learned = cells[0] if row.status == "ok" else f"{row.status}"
                closures = [
                    "undefined" if f"{window}_{name}" in row.undefined else _pct(v.get(f"{window}_{name}"))
                    for name in CLOSURES
                ]
                lines.append(f"| {rung} | {row.seed} | {learned} | " + " | ".join(cells[1:] + closures) + " |")
            lines.append(_summary_line(rung, group, window, threshold))
        lines.append("")
    return "\n".join(lines)


def _summary_line(rung: str, group: list[LadderRow], window: str, threshold: float) -> str:
    est = {c: mean_ci([r.values.get(f"{window}_{c}") for r in group]) for c in (*POLICIES, *CLOSURES)}
    verdict = VERDICTS[sound(group, threshold)] if window == "steady" else ""
    cells = [fmt_estimate(est[name]) for name in POLICIES]
    closures = [
        "undefined" if any(f"{window}_{name}" in r.undefined for r in group) else _pct_estimate(est[name])
        for name in CLOSURES
    ]
    return f"| **{rung}** | all {verdict} | " + " | ".join(cells + closures) + " |"


def _pct(value: float | None) -> str:
    return "missing" if value is None else f"{100 * value:.0f}%"


def _pct_estimate(est) -> str:
    if est.n == 0:
        return "missing"
    if est.half_width is None:
        return f"{100 * est.mean:.0f}% (n=1)"
    return f"{100 * est.mean:.0f}% ± {100 * est.half_width:.0f}"


def write_tables(
    sweep: Path, scans: dict[str, dict[float, dict]], command: str, threshold: float, min_gap: float = 0.0
) -> list[LadderRow]:
    """``ladder.md`` and ``ladder.csv`` in ``sweep``; returns the rows."""
    rows = read_ladder(sweep, scans, min_gap)
    write_csv(rows, sweep / "ladder.csv")
    (sweep / "ladder.md").write_text(markdown(rows, command, threshold, min_gap))
    return rows
