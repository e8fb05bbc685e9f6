"""The placement bound (SPEC 8c) in a sweep's report: ``python -m uavvlc.report <sweep> --bound``.

For each setting the references ran in (``reference_groups``: scenario, held-out scenarios and
partial control), two policies: the heuristic and the best learned run of the setting on the
steady reward. Each gets :func:`uavvlc.learn.evaluation.placement.policy_bound` (its reward at
the steady frames' first decisions, hovering at the heuristic's targets there, the best hover
placement a search finds), computed once and kept in ``placement_bound.json`` in the sweep
folder, so the report of a copy without checkpoints (``docs/results``) still shows it. A learned
run whose checkpoint is gone keeps a row with its steady reward only; the hover figures of a
setting depend on the policy only a little (the heuristic's k-means starts from where the UAVs
are, and the search's first round holds the policy's positions), so the heuristic's row says
what hovering allows there.

The file is written after each entry (by rename), and a later ``--bound`` computes only the
entries missing for the search asked, taking those its parts' files hold (a sweep run in parts):
a long computation can be split over sessions.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path

from uavvlc.report.formatting import fmt
from uavvlc.report.sweep import Job, Sweep, Variant, lookup, reference_groups

BOUND_FILE = "placement_bound.json"
BOUND_COLUMNS = {  # placement_bound's keys, as the report's columns say them
    "policy_at_instants": "the policy, where its UAVs are",
    "hover_at_heuristic_targets": "hovering at the heuristic's targets",
    "best_hover": "the best hover placement found",
    "best_hover_minus_policy": "best hover - the policy",
}


def _checkpoint(job: Job) -> Path:
    return job.path / "checkpoints" / "final.pt"


def _best_learned(jobs: list[Job]) -> Job | None:
    """The group's ok run with the highest steady reward (the lowest seed and first folder on a tie)."""
    scored = [j for j in jobs if math.isfinite(j.steady_eval.get("reward", math.nan))]
    ordered = sorted(scored, key=lambda j: (-j.steady_eval["reward"], j.seed or 0, str(j.path)))
    return ordered[0] if ordered else None


def _setting_label(group: list[Job], variants: list[Variant]) -> str:
    """The variants whose runs are in ``group``, as the report's tables name them."""
    paths = {j.path for j in group}
    return "; ".join(v.label for v in variants if any(j.path in paths for j in v.ok_jobs))


def bound_plan(sweep: Sweep) -> list[dict]:
    """Every entry the sweep's report shows: per experiment and reference setting, the heuristic and
    the best learned run (``job`` is the run's Job, absent for the heuristic)."""
    plan = []
    for experiment, variants in sweep.variants.items():
        swept = [v for v in variants if v.ok_jobs]
        for setting, group in reference_groups(swept).items():
            where = {"experiment": experiment, "setting": setting, "label": _setting_label(group, swept)}
            plan.append({**where, "policy": "heuristic", "run": None, "config": group[0].config})
            best = _best_learned(group)
            if best is not None:
                run = best.path.relative_to(sweep.root).as_posix() or "."
                label = next(v.label for v in swept if best in v.ok_jobs)
                learned = {"policy": "learned", "run": run, "run_label": f"{label}, seed {best.seed}"}
                plan.append({**where, **learned, "config": best.config, "job": best})
    return plan


def read_bounds(root: Path) -> list[dict]:
    """The entries of ``root/placement_bound.json`` (none when it is absent)."""
    path = Path(root) / BOUND_FILE
    if not path.is_file():
        return []
    try:
        return json.loads(path.read_text())["entries"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise SystemExit(f"{path}: not a placement-bound file ({type(err).__name__}: {err})") from None


def current_bounds(sweep: Sweep) -> list[dict]:
    """The file's entries the sweep's report shows now: those of :func:`bound_plan` (an entry of a
    run that is no longer its setting's best, or of a setting gone, is not shown)."""
    wanted = {_key(e) for e in bound_plan(sweep)}
    return [e for e in read_bounds(sweep.root) if _key(e) in wanted]


def _key(entry: dict) -> tuple:
    return entry["experiment"], entry["setting"], entry["policy"], entry["run"]


def _heuristic_key(entry: dict) -> str:
    """The heuristic's setting: the scenario and the held-out scenarios (it decides the whole action)."""
    setting = json.loads(entry["setting"])
    return json.dumps([setting["scenario"], setting["eval"]], sort_keys=True, default=str)


def _same_search(bound: dict | None, wanted: dict) -> bool:
    return bool(bound) and {k: bound.get(k) for k in wanted} == wanted


def _write(root: Path, entries: list[dict]) -> None:
    path = Path(root) / BOUND_FILE
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps({"entries": entries}, indent=2))
    os.replace(partial, path)  # a stopped computation leaves the last whole file, never half of one


def _compute(entry: dict, search) -> dict:
    """One entry's bound: the heuristic in the setting's scenario, or the learned run's checkpoint."""
    from uavvlc.config import ScenarioConfig
    from uavvlc.learn.config import ControlConfig
    from uavvlc.learn.evaluation.episodes import load_checkpoint_policy
    from uavvlc.learn.evaluation.placement import policy_bound
    from uavvlc.policies import CHECKPOINT_PREFIX

    cfg = entry["config"] or {}
    seed, envs = int(lookup(cfg, "train.eval_seed")), int(lookup(cfg, "train.final_eval_envs"))
    if entry["policy"] == "heuristic":
        scenario = ScenarioConfig.from_node(cfg["scenario"])
        return policy_bound("heuristic", scenario, ControlConfig(), None, seed, envs, search)
    spec = CHECKPOINT_PREFIX + str(_checkpoint(entry["job"]))
    _, run = load_checkpoint_policy(spec)
    return policy_bound(spec, run.scenario, run.control, run.design, seed, envs, search)


def _known_bounds(root: Path) -> tuple[dict, dict]:
    """The bounds computed before, in the folder's file and in its parts' (a sweep run in parts):
    learned ones by (experiment, run folder relative to ``root``), the heuristic's by setting."""
    learned, heuristic = {}, {}
    for path in sorted(Path(root).rglob(BOUND_FILE)):
        prefix = path.parent.relative_to(root).as_posix()
        for entry in read_bounds(path.parent):
            if not entry.get("bound"):
                continue
            if entry["policy"] == "heuristic":
                heuristic[_heuristic_key(entry)] = entry["bound"]
            else:
                run = entry["run"] if prefix == "." else prefix if entry["run"] == "." else f"{prefix}/{entry['run']}"
                learned[(entry["experiment"], run)] = entry["bound"]
    return learned, heuristic


def compute_bounds(sweep: Sweep, search, log: Callable[[str], None] = print) -> Path:
    """Compute every entry of :func:`bound_plan` not yet computed for ``search`` (in the sweep's file
    or its parts'); write the sweep's file after each."""
    learned, heuristic = _known_bounds(sweep.root)
    wanted = {"candidates": search.candidates, "rounds": search.rounds}
    plan, written = bound_plan(sweep), []
    before = {_key(e): e for e in read_bounds(sweep.root)}  # kept in the file until their turn comes
    for index, entry in enumerate(plan, 1):
        job = entry.get("job")
        public = {k: v for k, v in entry.items() if k not in ("config", "job")}
        public["steady_reward"] = job.steady_eval.get("reward") if job else None
        # the heuristic decides the whole action: its bound is the setting's whatever the partial control
        known = heuristic if job is None else learned
        key = _heuristic_key(entry) if job is None else (entry["experiment"], entry["run"])
        if _same_search(known.get(key), wanted):
            bound = known[key]
        elif job is not None and not _checkpoint(job).is_file():
            log(f"bound {index}/{len(plan)}: {entry['run']} has no checkpoint; its steady reward only")
            bound = None
        else:
            log(f"bound {index}/{len(plan)}: {entry['experiment']}, {entry['policy']} {entry['run'] or ''}".rstrip())
            bound = known[key] = _compute(entry, search)
        written.append({**public, "bound": bound})
        _write(sweep.root, written + [before[_key(e)] for e in plan[index:] if _key(e) in before])
    return Path(sweep.root) / BOUND_FILE


def _cell(bound: dict | None, key: str) -> str:
    if not bound or key not in bound:
        return "-"
    return f"{fmt(bound[key]['mean'])} ± {fmt(bound[key]['ci95'], 2)}"


def bound_lines(experiment: str, variants: list[Variant], entries: list[dict], command: str) -> list[str]:
    """The report's placement-bound table of one experiment (a line saying how to get it when absent)."""
    mine = [e for e in entries if e["experiment"] == experiment]
    title = "### The placement bound (SPEC 8c): what hovering allows at the steady frames"
    if not mine:
        return [title, "", f"Not computed: `{command} --bound` computes it (minutes per setting).", ""]
    search = next((e["bound"] for e in mine if e["bound"]), {})
    lines = [
        title,
        "",
        f"At the first decision of each steady frame of the {search.get('scenarios', '?')} held-out scenarios, "
        "the team reward of one decision (the UAVs' mean local reward), mean ± 95% interval over the "
        "scenarios; the hover placements allocate as the heuristic does; the search: "
        f"{search.get('candidates', '?')} placements x {search.get('rounds', '?')} rounds. An instrument, not "
        "a policy (it teleports). The learned run is the setting's best on the steady reward.",
        "",
        "| setting | policy | its steady reward (eval) | " + " | ".join(BOUND_COLUMNS.values()) + " |",
        "|" + "---|" * (3 + len(BOUND_COLUMNS)),
    ]
    for entry in mine:
        who = "heuristic" if entry["policy"] == "heuristic" else f"learned: {entry['run_label']} (`{entry['run']}`)"
        steady = entry["bound"]["policy_steady"]["mean"] if entry["bound"] else entry.get("steady_reward")
        cells = [_cell(entry["bound"], key) for key in BOUND_COLUMNS]
        if entry["bound"] is None:
            cells[0] = "its checkpoint was not kept"
        steady_cell = fmt(steady) if steady is not None else "-"
        lines.append(f"| {entry['label']} | {who} | {steady_cell} | " + " | ".join(cells) + " |")
    return [*lines, ""]
