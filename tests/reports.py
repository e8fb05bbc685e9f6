"""Synthetic sweep folders for the report's tests, written by hand with known numbers (no
training, no torch rollout), and readers of the tables the report writes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

FRAMES = 20  # per synthetic run; the final window is its last max(1, 20 // 10) = 2 frames


EVAL_KEYS = ("reward", "global_reward", "total_rate_mbps", "total_power_w", "outage", "served_users", "comp_users")


# a synthetic sweep, written by hand
def write_job(
    root: Path,
    name: str,
    overrides: list[str],
    *,
    seed: int,
    experiment: str | None,
    final: dict[str, float] | None = None,
    evaluation: dict[str, float] | None = None,
    scenario: dict | None = None,
    algo: str = "modified",
    heuristic: dict[str, float] | None = None,
    failed: bool = False,
) -> Path:
    """One job folder: the last two frames of each train/ curve hold ``final``, the earlier ones far off."""
    job = root / name
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    cfg = {
        "scenario": {"num_uavs": 3, "num_users": 9, "decisions_per_frame": 10, "alpha": 0.8, "comp": True}
        | (scenario or {}),
        "algo": {"name": algo},
        "train": {
            "total_decisions": FRAMES * 40,
            "num_envs": 4,
            "eval_seed": 10000,
            "eval_envs": 2,
            "final_eval_envs": 2,
        },
        "seed": seed,
        "experiment": experiment,
    }
    (job / "config.yaml").write_text(yaml.safe_dump(cfg))
    final = {"reward": -1.0, "total_rate_mbps": 20.0, "total_power_w": 30.0, "outage": 0.2} | (final or {})
    names = ["frame", "decisions", "updates"] + [f"train/{k}" for k in final] + ["eval/reward"]
    lines = [",".join(names)]
    for frame in range(1, FRAMES + 1):
        last = frame > FRAMES - 2
        cells = [str(frame), str(frame * 40), str(frame * 10)]
        cells += [repr(v if last else v - 1000.0) for v in final.values()]
        cells.append("-0.5" if frame % 10 == 0 else "")
        lines.append(",".join(cells))
    if failed:
        (job / "metrics.csv").write_text("\n".join(lines[:5]) + "\n")
        (job / "error.txt").write_text("Traceback (most recent call last):\nValueError: synthetic failure\n")
        return job
    (job / "metrics.csv").write_text("\n".join(lines) + "\n")
    evaluation = {k: 1.0 for k in EVAL_KEYS} | (evaluation or final)
    evaluation |= {f"steady_{k}": v for k, v in evaluation.items() if not k.startswith("steady_")}
    summary = {
        "frames": FRAMES,
        "decisions": FRAMES * 40,
        "updates": FRAMES * 10,
        "first_frames_reward": final["reward"] - 1000.0,
        "last_frames_reward": final["reward"],
        "final_eval": evaluation,
        "random_policy_eval": {k: 0.5 for k in EVAL_KEYS} | {"reward": -2.0, "steady_reward": -2.0},
        "checkpoint": str(job / "checkpoints" / "final.pt"),
    }
    if heuristic is not None:
        summary["heuristic_policy_eval"] = {k: 0.7 for k in EVAL_KEYS} | heuristic
        summary["heuristic_policy_eval"] |= {f"steady_{k}": v for k, v in summary["heuristic_policy_eval"].items()}
    (job / "summary.json").write_text(json.dumps(summary))
    return job


def motion_sweep(root: Path, ca_rewards, cv_rewards) -> Path:
    num = 0
    variants = [("constant_acceleration", ca_rewards), ("constant_velocity", cv_rewards)]
    variants.append(("constant_velocity_bounded", cv_rewards))
    for motion, rewards in variants:
        for seed, value in enumerate(rewards):
            overrides = [f"scenario.motion={motion}", f"seed={seed}", "+experiment=motion", "budget=quick"]
            write_job(
                root,
                f"{num}_{','.join(overrides)}",
                overrides,
                seed=seed,
                experiment="motion",
                final={"reward": value},
                scenario={"motion": motion},
                heuristic={"reward": -1.5},
            )
            num += 1
    return root


def t975(dof: int) -> float:
    """Closed forms of Student's t quantile: dof 1 (Cauchy) and dof 2."""
    p = 0.975
    if dof == 1:
        return math.tan(math.pi * (p - 0.5))
    if dof == 2:
        return (2 * p - 1) / math.sqrt(2 * p * (1 - p))
    raise ValueError(dof)


def table_rows(md: str, section: str, table: str = "Training") -> dict[str, list[str]]:
    """The rows of a section's table as {first cell: cells}."""
    text = md.split(f"(`{section}`)", 1)[1]
    text = text.split(f"### {table}", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in text.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0]] = cells
    return rows
