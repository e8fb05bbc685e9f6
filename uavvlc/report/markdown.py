"""report.md of a sweep: definitions, tables of evaluations and final-window means, the paper's
claims with their measured effects and verdicts, the figure links, and the command line.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

from uavvlc.learn.evaluation.placement import BoundSearch
from uavvlc.report.aggregate import aggregate_lines, export
from uavvlc.report.bound import BOUND_FILE, bound_lines, compute_bounds, current_bounds
from uavvlc.report.experiments import EXPERIMENTS, Experiment, PairwiseClaim
from uavvlc.report.figures import (
    TRAJECTORY_DECISIONS,
    experiment_figures,
    figure_trajectories,
    kept_figures,
    rollout_trajectories,
)
from uavvlc.report.formatting import MISSING, fmt, fmt_estimate, fmt_pct
from uavvlc.report.overrides import canon
from uavvlc.report.stats import (
    LEVEL,
    difference,
    mean_ci,
    relative_effect,
    seeds_needed,
    slope_ci,
    spearman,
    verdict,
)
from uavvlc.report.sweep import (
    IGNORED_OVERRIDES,
    IGNORED_PREFIXES,
    METRIC_LABEL,
    REFERENCES,
    SOURCES,
    TABLE_METRICS,
    Job,
    Sweep,
    SweepPlan,
    Variant,
    as_number,
    lookup,
    read_sweep,
    reference_groups,
)


# --------------------------------------------------------------------------------------------
# table cells
# --------------------------------------------------------------------------------------------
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
# the report
# --------------------------------------------------------------------------------------------
PRIMARY = "steady_eval"  # the source a claim's verdict is taken on
# claims of a direction only (E1, E2, E3): "clearly no effect" is an interval inside ±half of this
NO_EFFECT_DIRECTIONAL = 0.10


DEFINITIONS = f"""\
## Definitions

- **Job status.** *ok*: the folder has `summary.json` and the run reached its planned frames
  (`train.total_decisions // (train.num_envs * scenario.decisions_per_frame)`); *incomplete*: a
  `summary.json` of a run stopped early (signal; its checkpoint is `last.pt`), or stopped during
  its final evaluation (`final.pt` whole, no evaluation); *untrained*: a run that did no update
  (`updates` 0: its final evaluation is of the policy as initialized); *failed*: a folder with content but no
  `summary.json` (the last line of `error.txt` is shown; a job still running looks the same), or a
  summary whose `error` says what ended the run (non-finite numbers); *malformed*: a file the
  report cannot read exactly (a `metrics.csv` row cut short or with a wrong number of cells, a
  cell that is not a number, a `summary.json` without a key it needs or whose `frames` are not
  `metrics.csv`'s rows, an unreadable `config.yaml` or `.hydra/overrides.yaml`; the file is
  named); *not started*: an empty folder. Only ok runs enter any number.
- **Variant.** The jobs with the same overrides (`.hydra/overrides.yaml`, else parsed from the
  Hydra folder name `N_key=value,...`), leaving out {", ".join(f"`{k}`" for k in IGNORED_OVERRIDES)}
  and every key starting with {", ".join(f"`{p}`" for p in IGNORED_PREFIXES)} (Hydra's own settings,
  launchers, budget presets, loggers); values are compared as numbers where they are numbers. The
  variant's ok seeds are its replicates. A variant listed in `multirun.yaml` (the sweep's plan) or
  in SPEC 10 without any job folder is listed as missing.
- **Final-window mean (one run).** The mean of a `train/` column of `metrics.csv` over its last
  w = max(1, floor(T/10)) rows (T frames): the same window as `summary.json`'s
  `last_frames_reward`. Training frames carry exploration noise.
- **Evaluation (one run), [D14].** `summary.json`'s `final_eval`: the deterministic policy after
  training, one whole episode from reset on each of the held-out scenarios (`train.final_eval_envs`,
  seeded from `train.eval_seed`). *Steady-state eval* (primary): per scenario the mean over the
  episode's last 10% of frames (where trajectory design shows), averaged over the scenarios;
  *episode-mean eval*: the same over the whole episode. The references are `summary.json`'s
  `heuristic_policy_eval`, `ceiling_policy_eval` ([D17]: every UAV climbs to z_max over the disk's
  centre with the heuristic's allocation, no trajectory design; a learned policy below it has
  learned no trajectory) and `random_policy_eval` (random on the agents' part only under partial
  control [D15]) on the same scenarios, shown in the evaluation tables. A reference absent from
  every summary is "missing".
- **Across seeds.** For the n ok runs of a variant: the mean x̄, the sample standard deviation s
  (n-1 in the denominator) and the {LEVEL:.0%} interval x̄ ± t(0.975, n-1)·s/sqrt(n) (Student t),
  printed as `x̄ ± half-width`. n = 1: the interval is undefined and said so. No ok run:
  "{MISSING}", and no number is printed. Curves: at every frame the mean over the ok runs with the
  same t band (where n >= 2); x-axis = frame.
- **Difference of A over B.** Δ = ā - b̄ with Welch's interval Δ ± t(0.975, ν)·sqrt(s_A²/n_A +
  s_B²/n_B), ν by Welch-Satterthwaite; given for every claim's pair on the reward, rate, power and
  outage of the steady-state eval. Beside it the seeds per variant that the measured spreads
  need for Δ's interval to reach a half-width w (a guide to what deciding the claim costs: an
  interval that narrow can still straddle 0 or the claimed size when the mean sits near them):
  n = ⌈(1.96·sqrt(s_A² + s_B²)/w)²⌉, w = half the claimed size (for a direction, of
  {NO_EFFECT_DIRECTIONAL:.0%}) times |b̄|, or |Δ| where B's interval spans 0.
- **Relative effect of A over B**, printed only where B's {LEVEL:.0%} interval excludes 0 (the
  rewards sit near 0: the ceiling scores about -0.005); otherwise the verdict is taken on Δ's
  interval (reproduced: above 0, not reproduced: below 0) and the claimed size is not judged.
  e = (ā - b̄)/|b̄|. Dividing by |b̄| keeps the sign of ā - b̄,
  so e > 0 means A's value is larger also when rewards are negative (e = +0.08: A's mean reward
  lies 8% of |b̄| above B's; with negative rewards that is an 8% smaller penalty). Interval
  (Welch-style, no bootstrap): e ± t(0.975, ν)·sqrt(v_A + v_B) with the first-order delta method
  for ā/b̄, v_A = s_A²/(n_A·b̄²), v_B = ā²·s_B²/(n_B·b̄⁴), and the Welch-Satterthwaite degrees of
  freedom ν = (v_A + v_B)² / (v_A²/(n_A-1) + v_B²/(n_B-1)); it needs n_A, n_B >= 2.
- **Pairs on another metric** (E5). E5's claims compare the total rate or the power instead of
  the reward, one pair per combination of the grid's other factors (F = 5 over F = 3 at each M,
  alpha and CoMP; CoMP over non-CoMP at each F, M and alpha), by the same Δ, e and verdict; the
  power claim is one of a smaller value (its claimed side is e < 0).
- **Trend** (E1, E2). The OLS slope of the runs' values (one point per ok run, seeds pooled)
  against x (E1: alpha; E2: log10 R_min), with the interval slope ± t(0.975, n-2)·SE; beside it
  Spearman's rank correlation ρ of the variant means with x (descriptive, no interval).
- **Verdict.** *reproduced*: the {LEVEL:.0%} interval excludes 0 on the claimed side; *not
  reproduced*: its end on the claimed side lies below c/2, so the effect is opposite or smaller
  than half the claimed one, however far the interval reaches the other way (for a claimed size
  also an interval above 0: the sign holds, the size does not; a claim of a direction only with
  its interval above 0 is reproduced); the absolute Δ, used where the reference spans 0, is judged
  on its sign alone (c/2 = 0); c is the claimed size (E4: +12%, E6: +8%), or, for the claims of a
  direction only, c = {NO_EFFECT_DIRECTIONAL:.0%} (E3, E5: of the relative effect; E1, E2: of the
  mean |value|, as the fitted change over the swept range of x); *inconclusive*: otherwise, or when
  the interval is undefined or a variant it needs has no ok run. The verdict is taken on the
  steady-state eval; the episode-mean eval's and the training final window's (the paper's
  figures are training curves) are given beside it. A claim over K > 1 pairs (E3's baselines,
  E6's two velocity models, E5's cells) is *reproduced* where every pair is at 95% (each must
  hold, so no correction is needed), *not reproduced* where some pair is at the Bonferroni level
  1 - 0.05/K (K pairs at 95% each would refute a true claim up to K times as often), and
  *inconclusive* otherwise; the pairs' own verdicts are printed at 95%.
"""


@dataclass
class Claim:
    text: str
    lines: list[str]
    verdict: str
    note: str = ""  # how the verdict follows from the lines' (a claim over several pairs)


def _pairwise_claim(variants: list[Variant], exp: Experiment, claim: PairwiseClaim) -> Claim:
    factor = claim.factor or exp.factors[0]
    others = [f for f in exp.factors if f != factor]  # held fixed: one comparison per combination
    contexts: dict[tuple, dict[str, Variant]] = {}
    for variant in variants:
        context = tuple((k, v) for k, v in variant.key if k not in exp.override_keys)
        context += tuple((f, canon(variant.factor_values.get(f))) for f in others)
        contexts.setdefault(context, {})[canon(variant.factor_values.get(factor))] = variant
    shown = (lambda value: f"{factor}={value}") if others else str
    pairs = len(contexts) * len(claim.against)
    family_level = 1 - (1 - LEVEL) / pairs  # Bonferroni: a false "not reproduced" in 5% of claims
    lines, verdicts = [], []
    for context, by_value in contexts.items():
        a = by_value.get(canon(claim.better))
        prefix = f"[{', '.join(f'{k}={v}' for k, v in context)}] " if len(contexts) > 1 else ""
        for b_value in claim.against:
            b = by_value.get(canon(b_value))
            name = f"{prefix}{shown(claim.better)} over {shown(b_value)}"
            if a is None or b is None or not a.ok_jobs or not b.ok_jobs:
                absent = claim.better if a is None or not a.ok_jobs else b_value
                lines.append(f"- {name}: no ok runs of {shown(absent)}: **inconclusive**")
                verdicts.append(("inconclusive", "inconclusive"))
                continue
            parts = [_pair_part(a, b, source, label, claim) for source, label in SOURCES.items()]
            verdicts.append(
                (_pair_effect(a, b, PRIMARY, claim)[0], _pair_effect(a, b, PRIMARY, claim, family_level)[0])
            )
            lines.append(f"- {name} ({METRIC_LABEL[claim.metric]}): " + "; ".join(parts))
            lines.append(f"  - {SOURCES[PRIMARY]}, {claim.better} - {b_value}: " + _differences(a, b))
            lines.append(f"  - {_seeds_to_decide(a, b, claim)}")
    note = ""
    if pairs > 1:
        note = (
            f"over its {pairs} pairs: reproduced where every pair is at {LEVEL:.0%}, not reproduced where "
            f"one is at {family_level:.2%} (Bonferroni); the pairs' own verdicts below are at {LEVEL:.0%}"
        )
    return Claim(claim.text, lines, _overall_of_pairs(verdicts), note)


def _pair_effect(a: Variant, b: Variant, source: str, claim: PairwiseClaim, level: float = LEVEL):
    """(verdict, effect, B's estimate) of A over B on one source's claim metric, the effect's interval at
    ``level``: e = Δ/|b̄| where B's 95% interval excludes 0, else Δ (rewards sit near 0: a ratio to a
    mean that may be 0 says nothing, and the claimed size is not judged)."""
    a_values, b_values = a.values(source, claim.metric), b.values(source, claim.metric)
    base = b.estimate(source, claim.metric)
    if not _excludes_zero(base):
        diff = difference(a_values, b_values, level)
        return verdict(diff.lo, diff.hi, claim.direction), diff, base
    eff = relative_effect(a_values, b_values, level)
    half_size = (claim.size or NO_EFFECT_DIRECTIONAL) / 2
    return verdict(eff.lo, eff.hi, claim.direction, half_size, sized=claim.size is not None), eff, base


def _pair_part(a: Variant, b: Variant, source: str, label: str, claim: PairwiseClaim) -> str:
    """One source's effect of A over B on the claim's metric, with its 95% verdict."""
    unmeasured = [v.label for v in (a, b) if v.ok_jobs and not v.values(source, claim.metric)]
    if unmeasured:  # ok runs without this source (a sweep kept without metrics.csv has no training window)
        return f"{label}: not measured (the ok runs of {', '.join(unmeasured)} hold no value of it)"
    word, eff, base = _pair_effect(a, b, source, claim)
    if not _excludes_zero(base):
        why = "n = 1" if base.lo is None else f"{fmt(base.lo)} to {fmt(base.hi)}"
        return f"{label}: Δ = {_interval(eff, fmt)}, no percentage (the reference's interval: {why}): **{word}**"
    inside = ""
    if claim.size is not None and eff.lo is not None:
        where = "lies" if eff.lo <= claim.size <= eff.hi else "does not lie"
        inside = f"; the paper's {fmt_pct(claim.size)} {where} inside"
    return (
        f"{label}: e = {fmt_pct(eff.value)} {_interval(eff, fmt_pct, value=False)} "
        f"(n = {eff.n[0]} vs {eff.n[1]}){inside}: **{word}**"
    )


def _interval(eff, show, value: bool = True) -> str:
    """``value [lo, hi]`` (or the interval alone), with ν, or why the interval is undefined."""
    head = f"{show(eff.value)} " if value else ""
    if eff.lo is None:
        return f"{head}interval undefined ({eff.note})"
    return f"{head}[{show(eff.lo)}, {show(eff.hi)}]" + (f", ν = {eff.dof:.1f}" if eff.dof else "")


def _excludes_zero(estimate) -> bool:
    """Whether an estimate's interval lies on one side of 0 (a percentage of its mean says something)."""
    return estimate.lo is not None and not estimate.lo <= 0 <= estimate.hi


def _seeds_to_decide(a: Variant, b: Variant, claim: PairwiseClaim) -> str:
    """The seeds per variant for Δ's interval (primary source) to shrink to the width that can judge the claim."""
    a_values, b_values = a.values(PRIMARY, claim.metric), b.values(PRIMARY, claim.metric)
    base, diff = b.estimate(PRIMARY, claim.metric), difference(a_values, b_values)
    if _excludes_zero(base):
        half_size = (claim.size or NO_EFFECT_DIRECTIONAL) / 2
        width = half_size * abs(base.mean)
        goal = f"{fmt_pct(half_size)} of the reference's |mean|, half the claimed size"
    else:
        width = abs(diff.value) if diff.value is not None else 0.0
        goal = "the measured |Δ|, to tell its sign"
    n = seeds_needed(a_values, b_values, width)
    if n is None:
        return "seeds for the interval: undefined (fewer than 2 ok runs in a variant, or no difference to resolve)"
    now = f"now {diff.n[0]} vs {diff.n[1]}"
    return f"seeds for Δ's interval to reach ± {fmt(width)} ({goal}): about {n} per variant ({now})"


def _differences(a: Variant, b: Variant) -> str:
    """The absolute differences of the table's metrics on the primary source, Welch intervals."""
    cells = []
    for metric in TABLE_METRICS:
        diff = difference(a.values(PRIMARY, metric), b.values(PRIMARY, metric))
        cells.append(f"{METRIC_LABEL[metric]} Δ = {_interval(diff, fmt)}")
    return "; ".join(cells)


def _overall_of_pairs(verdicts: list[tuple[str, str]]) -> str:
    """A pairwise claim's verdict from its pairs' (95%, family-level) verdicts: an "all pairs" claim
    is reproduced only where each pair is (no correction needed), and refuted where one pair is at
    the Bonferroni level (so K pairs at 95% each don't refute a true claim K times as often)."""
    if not verdicts:
        return "inconclusive"
    if any(family == "not reproduced" for _, family in verdicts):
        return "not reproduced"
    if all(word == "reproduced" for word, _ in verdicts):
        return "reproduced"
    return "inconclusive"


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
        for source, label in SOURCES.items():
            xs, ys, mx, my, skipped = [], [], [], [], 0
            for variant in group:
                x = as_number(variant.factor_values.get(factor))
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
            if source == PRIMARY:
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
    """The experiment's claims (its record's), each measured on ``variants`` with a verdict."""
    out = []
    for claim in exp.claims:
        if isinstance(claim, PairwiseClaim):
            out.append(_pairwise_claim(variants, exp, claim))
        else:
            out.append(_trend_claim(variants, exp, claim.metric, claim.direction, claim.text, claim.log_x))
    return out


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
    if source == "final_window":
        return lines  # the references are evaluations: in the evaluation tables
    groups = reference_groups(variants)
    kind = "steady_references" if source == "steady_eval" else "references"
    for ref in REFERENCES:
        if len(groups) <= 1:
            jobs = next(iter(groups.values()), [])
            lines.append(_reference_row(f"*{ref} policy (reference, eval)*", jobs, ref, kind))
        else:
            for variant in variants:
                label = f"*{ref} policy (reference, eval) @ {variant.label}*"
                lines.append(_reference_row(label, variant.ok_jobs, ref, kind))
    return lines


def _reference_row(label: str, jobs: list[Job], ref: str, kind: str = "references") -> str:
    blocks = [getattr(j, kind).get(ref) for j in jobs if getattr(j, kind).get(ref)]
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
        seen = {canon(lookup(j.config, path)) for v in variants for j in v.ok_jobs if j.config}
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


def pick_trajectory_job(sweep: Sweep) -> tuple[Job, Variant] | None:
    """E7's run: the ok run with a final checkpoint that scores best on the steady-state reward.

    SPEC 10 draws E7 from the best run; a tie (or runs without a steady eval) goes to the first
    in report order, lowest seed first, so the same folder always draws the same run."""
    candidates = [
        (job, variant)
        for variants in sweep.variants.values()
        for variant in variants
        for job in sorted(variant.ok_jobs, key=lambda j: (j.seed is None, j.seed or 0))
        if (job.path / "checkpoints" / "final.pt").exists()
    ]
    if not candidates:
        return None
    return max(candidates, key=lambda pair: _finite_or_lowest(pair[0].steady_eval.get("reward")))


def _finite_or_lowest(value: float | None) -> float:
    return value if value is not None and math.isfinite(value) else -math.inf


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
        md.append(f"Planned in multirun.yaml: {planned} variant(s) x {_planned_seeds(sweep)}.")
    md.append("The claims first, then each experiment's tables and figures; the definitions at the end.")
    md.append("")

    sections, all_verdicts, bounds = [], [], current_bounds(sweep)
    for name, variants in sweep.variants.items():
        section, verdicts = _experiment_section(name, variants, sweep, root, bounds)
        sections += section
        all_verdicts += verdicts
    if all_verdicts:  # what a reader came for, first
        md += ["## Claims at a glance", "", "| experiment | claim | verdict |", "|---|---|---|"]
        md += [f"| {e} | {t} | **{v}** |" for e, t, v in all_verdicts]
        md.append("")
    md += sections

    if sweep.unidentified:
        md += ["## Job folders whose variant is unknown", ""]
        md += ["No overrides.yaml and no Hydra folder name to read the overrides from; not counted anywhere.", ""]
        md += [f"- `{j.path.relative_to(root).as_posix() or '.'}`: {j.status}; {j.note}" for j in sweep.unidentified]
        md.append("")

    md += _trajectory_section(sweep, root, trajectory, trajectory_frames, trajectory_run)
    md += _runs_table(sweep, root)
    md += [DEFINITIONS]
    out = root / "report.md"
    out.write_text("\n".join(md) + "\n")
    return out


def _planned_seeds(sweep: Sweep) -> str:
    """The plan's seeds, or (seeds run in one job, ``train.seeds``) the distinct seeds of its jobs."""
    seeds = sweep.plan.seeds or sorted({j.seed for j in sweep.jobs if j.seed is not None})
    return f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''}" if seeds else "no seed known"


def _not_swept_line(variants: list[Variant]) -> list[str]:
    """The variants without any job folder, in one line (not as rows of empty cells)."""
    by_origin: dict[str, list[str]] = {}
    for variant in (v for v in variants if not v.jobs):
        bare = Variant(variant.key, variant.experiment, common=variant.common)  # its label without the origin
        by_origin.setdefault(variant.origin, []).append(f"`{bare.label}`")
    lines = [f"Not run ({origin}): {', '.join(names)}." for origin, names in by_origin.items()]
    return [*lines, ""] if lines else []


def _experiment_section(
    name: str, variants: list[Variant], sweep: Sweep, root: Path, bounds: list[dict]
) -> tuple[list[str], list]:
    """One experiment's part of report.md (tables, unused runs, claims, figures) and its verdicts."""
    exp = EXPERIMENTS.get(name)
    heading = f"{exp.id}: {exp.title} (`{name}`)" if exp else f"Experiment `{name}` (not one of SPEC 10's: generic)"
    md, verdicts = [f"## {heading}", ""], []
    if exp:
        md += _setting_notes(exp, variants)
    if variants and variants[0].common:
        md += ["Overrides shared by all its variants: " + ", ".join(f"`{k}={v}`" for k, v in variants[0].common), ""]
    budget = _budget_line(variants)
    if budget:
        md += [budget, ""]
    md += _not_swept_line(variants)
    swept = [v for v in variants if v.jobs]
    for source, title in SOURCES.items():
        md += [f"### {title[0].upper() + title[1:]} ± 95% CI over seeds", ""]
        md += _table(swept, source, sweep.plan)
        md.append("")
    md += bound_lines(name, swept, bounds, f"python -m uavvlc.report {root}") if swept else []
    md += aggregate_lines(swept)
    md += _repeated_seed_lines(variants, root)
    bad = [j for v in variants for j in v.jobs if not j.ok]
    if bad:
        md += ["Runs not used:", ""]
        md += [f"- `{j.path.relative_to(root).as_posix()}` (seed {j.seed}): {j.status}; {j.note}" for j in bad]
        md.append("")
    for claim in claims_for(exp, variants) if exp else []:
        how = f" ({claim.note})" if claim.note else ""
        md += [f"### Claim: {claim.text}", "", f"Verdict: **{claim.verdict}**{how}", ""] + claim.lines + [""]
        verdicts.append((exp.id, claim.text, claim.verdict))
    paths = experiment_figures(exp, name, variants, root)
    kept = [] if paths else kept_figures(exp, name, root)
    if kept:
        md += ["The figure of an earlier build of this report (this folder holds no runs' metrics.csv):", ""]
    md += _figure_links(paths or kept, root) if paths or kept else ["No figure: no ok runs with metrics.", ""]
    return md, verdicts


def _repeated_seed_lines(variants: list[Variant], root: Path) -> list[str]:
    """A warning for every seed two ok jobs of one variant ran: both enter its intervals."""
    lines = [
        f"- **seed {seed} twice** in `{variant.label}`: "
        + ", ".join(f"`{job.path.relative_to(root).as_posix()}`" for job in jobs)
        for variant in variants
        for seed, jobs in variant.repeated_seeds.items()
    ]
    if not lines:
        return []
    return [
        "Seeds run by more than one job of a variant (each enters the intervals: a rerun, or a copied folder?):",
        "",
        *lines,
        "",
    ]


def _status_counts(jobs: list[Job]) -> str:
    counts: dict[str, int] = {}
    for job in jobs:
        counts[job.status] = counts.get(job.status, 0) + 1
    return ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "none"


TRAJECTORY_NOTE = "e7_trajectories.json"  # E7's text as drawn, for a later build without the checkpoint


def _trajectory_section(sweep: Sweep, root: Path, enabled: bool, frames: int, chosen) -> list[str]:
    md = ["## E7: UAV trajectories and user tracks of a trained policy, beside the heuristic's", ""]
    if not enabled:
        return md + ["Not drawn (--no-trajectory).", ""]
    if chosen is not None:
        chosen = Path(chosen)
        checkpoint = chosen if chosen.suffix == ".pt" else chosen / "checkpoints" / "final.pt"
        label = where = str(chosen)
        why = ", named by --trajectory-run"
    else:
        picked = pick_trajectory_job(sweep)
        if picked is None:
            return md + (_kept_trajectory(root) or ["Not drawn: no ok run with `checkpoints/final.pt`.", ""])
        job, variant = picked
        checkpoint = job.path / "checkpoints" / "final.pt"
        where = job.path.relative_to(root).as_posix() or "."
        label = f"{variant.experiment}: {variant.label}, seed {job.seed}"
        reward = job.steady_eval.get("reward")
        why = f", the best run with a checkpoint on the steady reward ({reward:+.4f})" if reward is not None else ""
    try:
        traj = rollout_trajectories(checkpoint, frames)
    except Exception as err:  # noqa: BLE001 - the report goes on and says why
        return md + [f"Not drawn: the rollout of `{checkpoint}` failed: {type(err).__name__}: {err}", ""]
    short = label if len(label) <= 80 else label[:77] + "..."
    title = f"E7: {traj['algo']} policy, {short}\n{traj['frames']} frames, deterministic, env seed {traj['seed']}"
    paths = figure_trajectories(traj, root, "e7_trajectories", title)
    md.append(
        f"Run `{where}` ({label}{why}): its `checkpoints/final.pt` (`uavvlc.learn.evaluation.trained.load_policy`), "
        "rolled out "
        f"deterministically for {traj['frames']} frames on one held-out scenario "
        f"(env seed = `train.eval_seed` = {traj['seed']}); "
        "circles: start, triangles: end of the UAVs; grey: user tracks (x: end). Right: the heuristic "
        "(`uavvlc.policies`) on the same scenario (same start, same user motion), on the same axes."
    )
    md.append("")
    drawn = [md[-2], "", *_figure_links(paths, root)]
    (root / TRAJECTORY_NOTE).write_text(json.dumps({"lines": drawn}, indent=2))
    return md + drawn[2:]


def _kept_trajectory(root: Path) -> list[str] | None:
    """E7 as an earlier build of this report drew it, when its checkpoint is no longer in the folder
    (a copy without checkpoints, as in docs/results) but its figure and note are."""
    try:
        lines = json.loads((root / TRAJECTORY_NOTE).read_text())["lines"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not (root / "e7_trajectories.png").is_file():
        return None
    kept = "(Drawn by an earlier build of this report; the run's checkpoint is not in this folder.)"
    return [lines[0] + " " + kept, *lines[1:]]


def _runs_table(sweep: Sweep, root: Path) -> list[str]:
    md = ["## All job folders", "", "| folder | experiment | seed | status | note |", "|---|---|---|---|---|"]
    for job in sweep.jobs:
        rel = job.path.relative_to(root).as_posix() or "."
        seed = job.seed if job.seed is not None else "?"
        md.append(f"| `{rel}` | {job.experiment or '-'} | {seed} | {job.status} | {job.note} |")
    md.append("")
    return md


# --------------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------------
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
    parser.add_argument(
        "--export", action="store_true", help="also write rliable_scores.json: the runs' scores as rliable reads them"
    )
    parser.add_argument(
        "--bound",
        action="store_true",
        help=f"compute the placement bound (SPEC 8c) of the heuristic and each setting's best run into {BOUND_FILE}",
    )
    parser.add_argument("--bound-candidates", type=int, default=BoundSearch.candidates, help="placements per round")
    parser.add_argument("--bound-rounds", type=int, default=BoundSearch.rounds, help="rounds of the bound's search")
    args = parser.parse_args(argv)
    if args.bound_candidates < 2 or args.bound_rounds < 1:
        parser.error(
            f"--bound-candidates={args.bound_candidates} (allowed >= 2), "
            f"--bound-rounds={args.bound_rounds} (allowed >= 1)"
        )
    if args.bound and args.sweep.is_dir():
        print(f"wrote {compute_bounds(read_sweep(args.sweep), BoundSearch(args.bound_candidates, args.bound_rounds))}")
    try:
        path = build_report(args.sweep, not args.no_trajectory, args.trajectory_frames, args.trajectory_run)
    except FileNotFoundError as err:
        raise SystemExit(str(err)) from None
    if args.export:
        print(f"wrote {export(read_sweep(args.sweep), args.sweep / 'rliable_scores.json')}")
    text = path.read_text()
    figures = sorted(p.name for p in path.parent.glob("*.png") if f"]({p.name})" in text)
    print(f"wrote {path} and {len(figures)} figure(s) (PNG and PDF): {', '.join(figures)}")
