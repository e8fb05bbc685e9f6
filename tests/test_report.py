"""uavvlc.report on synthetic sweep folders with known numbers (no training, no torch rollout)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uavvlc import report
from uavvlc.report import (
    build_report,
    canon,
    claims_for,
    difference,
    expand_sweep_value,
    final_window_means,
    mean_ci,
    read_sweep,
    relative_effect,
    slope_ci,
    t_quantile,
    verdict,
)

FRAMES = 20  # per synthetic run; the final window is its last max(1, 20 // 10) = 2 frames
EVAL_KEYS = ("reward", "global_reward", "total_rate_mbps", "total_power_w", "outage", "served_users", "comp_users")


# ---------------------------------------------------------------------------------------------
# a synthetic sweep, written by hand
# ---------------------------------------------------------------------------------------------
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


def write_plan(root: Path, params: dict[str, str], task: list[str], experiment: str) -> None:
    plan = {"hydra": {"sweeper": {"params": params}, "overrides": {"task": task}}, "experiment": experiment}
    (root / "multirun.yaml").write_text(yaml.safe_dump(plan))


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


def parse_estimate(cell: str) -> tuple[float, float]:
    mean, half = cell.split(" ± ")
    return float(mean), float(half.split()[0])


# ---------------------------------------------------------------------------------------------
# statistics
# ---------------------------------------------------------------------------------------------
def test_t_quantile_against_closed_forms_and_tables():
    assert t_quantile(0.975, 1) == pytest.approx(t975(1), rel=1e-9)
    assert t_quantile(0.975, 2) == pytest.approx(t975(2), rel=1e-9)
    for dof, value in ((3, 3.182446305), (4, 2.776445105), (9, 2.262157163), (29, 2.045229642)):
        assert t_quantile(0.975, dof) == pytest.approx(value, rel=1e-7)
    assert t_quantile(0.975, 1e9) == pytest.approx(1.959963985, rel=1e-7)
    assert t_quantile(0.025, 4) == pytest.approx(-2.776445105, rel=1e-7)
    assert report.t_cdf(t_quantile(0.9, 3.7), 3.7) == pytest.approx(0.9, abs=1e-10)  # real dof (Welch)


def test_mean_ci_is_student_t():
    values = [1.0, 2.0, 4.0]
    mean = 7 / 3
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 2)
    est = mean_ci(values)
    assert est.mean == pytest.approx(mean)
    assert est.half_width == pytest.approx(t975(2) * sd / math.sqrt(3))
    one = mean_ci([5.0])
    assert one.mean == 5.0 and one.half_width is None and one.lo is None
    assert "CI undefined" in report.fmt_estimate(one)
    assert mean_ci([]).n == 0 and report.fmt_estimate(mean_ci([])) == "missing"


def test_relative_effect_delta_method_welch():
    a, b = [-0.9, -1.0, -1.1], [-1.2, -1.0]
    ma, mb = -1.0, -1.1
    va_s, vb_s = 0.01, 0.02  # sample variances
    va = va_s / (3 * mb**2)
    vb = ma**2 * vb_s / (2 * mb**4)
    dof = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 1)
    eff = relative_effect(a, b)
    assert eff.value == pytest.approx((ma - mb) / abs(mb))  # +9.1%: a's reward is the larger, rewards < 0
    assert eff.value > 0
    assert eff.dof == pytest.approx(dof)
    half = t_quantile(0.975, dof) * math.sqrt(va + vb)
    assert (eff.lo, eff.hi) == (pytest.approx(eff.value - half), pytest.approx(eff.value + half))
    assert relative_effect([1.0], [2.0, 2.1]).lo is None  # n = 1: undefined
    assert relative_effect([], [2.0, 2.1]).value is None


def test_slope_ci_ols():
    x = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0]
    y = [1.0, 1.2, 2.0, 2.2, 3.0, 3.2]  # slope 1, residuals ±0.1
    eff = slope_ci(x, y)
    assert eff.value == pytest.approx(1.0)
    se = math.sqrt((6 * 0.01) / 4 / 4.0)  # sse/(n-2)/sxx
    assert eff.hi - eff.value == pytest.approx(t_quantile(0.975, 4) * se)
    assert report.spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)


@pytest.mark.parametrize(
    "lo,hi,direction,margin,word",
    [
        (0.01, 0.2, +1, None, "reproduced"),
        (-0.2, -0.01, +1, None, "not reproduced"),
        (-0.1, 0.3, +1, None, "inconclusive"),
        (-0.02, 0.03, +1, 0.04, "not reproduced"),  # clearly no effect of the claimed size
        (-0.30, 0.03, +1, 0.04, "not reproduced"),  # at most +0.03 however far below: still none
        (-0.03, 0.30, -1, 0.04, "not reproduced"),  # the same along a claimed fall
        (-0.30, 0.05, +1, 0.04, "inconclusive"),  # the margin's end not excluded
        (0.01, 0.03, +1, 0.04, "reproduced"),  # a direction claim: any effect on its side
        (0.05, 0.30, +1, 0.04, "reproduced"),
        (-0.3, -0.1, -1, None, "reproduced"),
        (None, None, +1, None, "inconclusive"),
    ],
)
def test_verdict(lo, hi, direction, margin, word):
    assert verdict(lo, hi, direction, margin) == word


@pytest.mark.parametrize(
    "lo,hi,direction,word",
    [
        (0.01, 0.03, +1, "not reproduced"),  # the sign holds, under half the claimed size (0.04)
        (0.01, 0.05, +1, "reproduced"),  # the claimed size's half is not excluded
        (-0.03, -0.01, -1, "not reproduced"),
        (-0.02, 0.03, +1, "not reproduced"),
        (-0.02, 0.05, +1, "inconclusive"),
        (-0.068, 0.036, +1, "not reproduced"),  # E4's kind: at most +3.6%, below half of the size
    ],
)
def test_verdict_of_a_claimed_size(lo, hi, direction, word):
    assert verdict(lo, hi, direction, 0.04, sized=True) == word


def test_sweep_values_and_canonical_numbers():
    assert expand_sweep_value("0.0,0.2,1") == ["0", "0.2", "1"]
    assert expand_sweep_value("range(0,1,0.25)") == ["0", "0.25", "0.5", "0.75"]
    assert expand_sweep_value("choice(modified,ddpg)") == ["modified", "ddpg"]
    assert expand_sweep_value("glob(*)") is None
    assert canon("1.0") == canon("1") == canon(1) and canon("True") == canon(True) == "true"


def test_final_window_is_the_last_tenth():
    import numpy as np

    curves = {"train/reward": np.arange(1.0, 21.0), "train/outage": np.array([1.0, np.nan, 3.0])}
    means = final_window_means(curves)
    assert means["reward"] == pytest.approx(19.5)  # frames 19, 20
    assert means["outage"] == pytest.approx(3.0)  # max(1, 3 // 10) = 1 frame


# ---------------------------------------------------------------------------------------------
# claims on constructed sweeps
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "ca,cv,word",
    [
        ([-0.90, -0.91, -0.89], [-1.00, -1.01, -0.99], "reproduced"),  # +10%, tight
        ([-1.10, -1.11, -1.09], [-1.00, -1.01, -0.99], "not reproduced"),  # -10%, tight
        ([-0.5, -1.5, -0.9], [-1.0, -0.4, -1.6], "inconclusive"),  # noisy
        ([-1.001, -1.000, -0.999], [-1.000, -1.001, -0.999], "not reproduced"),  # clearly no effect
        ([-0.980, -0.981, -0.979], [-1.000, -1.001, -0.999], "not reproduced"),  # +2%, tight: under half of +8%
    ],
)
def test_motion_claim_verdicts(tmp_path, ca, cv, word):
    sweep = read_sweep(motion_sweep(tmp_path, ca, cv))
    (claim,) = claims_for(report.EXPERIMENTS["motion"], sweep.variants["motion"])
    assert claim.verdict == word
    expected = (sum(ca) / 3 - sum(cv) / 3) / abs(sum(cv) / 3)
    base = mean_ci(cv)
    if base.hi < 0:  # the reference's interval excludes 0: the relative effect is printed
        assert f"e = {100 * expected:+.1f}%" in claim.lines[0]
    else:  # it spans 0 (the noisy case): the absolute difference only
        assert "e = " not in claim.lines[0] and "no percentage" in claim.lines[0]
    assert f"reward Δ = {report.fmt(sum(ca) / 3 - sum(cv) / 3)} [" in claim.lines[1]


@pytest.mark.parametrize("ca,word", [([0.05, 0.06, 0.04], "reproduced"), ([-0.05, -0.06, -0.04], "not reproduced")])
def test_a_claim_over_a_reference_near_zero_is_judged_on_the_difference(tmp_path, ca, word):
    cv = [-0.01, 0.01, 0.0]  # its interval spans 0: a percentage of it would mean nothing
    sweep = read_sweep(motion_sweep(tmp_path, ca, cv))
    (claim,) = claims_for(report.EXPERIMENTS["motion"], sweep.variants["motion"])
    assert claim.verdict == word
    assert "e = " not in claim.lines[0] and "no percentage" in claim.lines[0]
    delta = difference(ca, cv)
    assert (
        f"steady-state eval: Δ = {report.fmt(delta.value)} [{report.fmt(delta.lo)}, {report.fmt(delta.hi)}]"
        in (claim.lines[0])
    )


def test_seeds_needed_follow_the_spread_and_the_width():
    a, b = [-0.9, -1.1], [-1.0, -1.2]  # sample sd 0.1414 each
    # (1.96 * sqrt(0.02 + 0.02) / 0.06)^2 = 42.7: 43 seeds each for an interval of ± 0.06
    assert report.seeds_needed(a, b, 0.06) == 43
    assert report.seeds_needed(a, b, 0.12) == 11  # half the width: a quarter of the seeds (10.7)
    assert report.seeds_needed([1.0], b, 0.06) is None and report.seeds_needed(a, b, 0.0) is None


def test_difference_is_welchs():
    a, b = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0]  # sample variances 1 and 5/3
    eff = difference(a, b)
    assert eff.value == pytest.approx(-3.5)
    assert eff.dof == pytest.approx(4.959, abs=1e-3)  # (1/3 + 5/12)^2 / ((1/3)^2/2 + (5/12)^2/3), by hand
    half = t_quantile(0.975, eff.dof) * math.sqrt(1 / 3 + 5 / 12)
    assert (eff.lo, eff.hi) == (pytest.approx(-3.5 - half), pytest.approx(-3.5 + half))
    assert difference([1.0], [2.0, 3.0]).lo is None and difference([], [1.0, 2.0]).value is None
    assert (difference([1.0, 1.0], [0.5, 0.5]).lo, difference([1.0, 1.0], [0.5, 0.5]).hi) == (0.5, 0.5)


def test_sweep_parts_under_one_parent_read_as_one_sweep(tmp_path):
    # a sweep run in parts (README: one swept key fixed per part, each its own multirun folder)
    ca, cv = [-0.90, -0.91, -0.89], [-1.00, -1.01, -0.99]
    whole = read_sweep(motion_sweep(tmp_path / "whole", ca, cv))
    motion_sweep(tmp_path / "parts" / "tmp", ca, cv)
    for job in sorted((tmp_path / "parts" / "tmp").iterdir()):
        part = tmp_path / "parts" / ("part1" if "constant_acceleration" in job.name else "part2")
        part.mkdir(exist_ok=True)
        job.rename(part / job.name)
    (tmp_path / "parts" / "tmp").rmdir()
    parts = read_sweep(tmp_path / "parts")
    assert len(parts.jobs) == len(whole.jobs) == 9
    (claim,) = claims_for(report.EXPERIMENTS["motion"], parts.variants["motion"])
    (expected,) = claims_for(report.EXPERIMENTS["motion"], whole.variants["motion"])
    assert claim.verdict == expected.verdict == "reproduced" and claim.lines == expected.lines


def test_algorithms_claim_needs_every_baseline(tmp_path):
    rewards = {"modified": -0.5, "maddpg": -0.8, "dec_maddpg": -0.9}  # ddpg never ran
    for i, (algo, value) in enumerate(rewards.items()):
        for seed in range(2):
            overrides = [f"algo={algo}", f"seed={seed}", "+experiment=algorithms"]
            write_job(
                tmp_path,
                f"{2 * i + seed}_x",
                overrides,
                seed=seed,
                experiment="algorithms",
                algo=algo,
                final={"reward": value + 0.01 * seed},
            )
    variants = read_sweep(tmp_path).variants["algorithms"]
    labels = [v.label for v in variants]
    missing = ["modified_team", "ddpg", "masac", "isac", "mappo", "ippo"]
    assert [label for label in labels if "not in this sweep" in label] == [
        f"algo={name} (listed in the experiment, not in this sweep)" for name in missing
    ]
    claim, team, families = claims_for(report.EXPERIMENTS["algorithms"], variants)
    assert claim.verdict == "inconclusive"  # two reproduced, ddpg missing
    assert sum("**reproduced**" in line.split("; episode-mean eval")[0] for line in claim.lines) == 2
    assert "no ok runs of ddpg" in claim.lines[-1]
    assert team.verdict == "inconclusive" and "no ok runs of modified_team" in team.lines[0]
    assert families.verdict == "inconclusive" and "no ok runs of masac" in families.lines[0]


def grid_sweep(root: Path, final_of) -> Path:
    """E5's 16 cells, 3 seeds each; ``final_of(f, m, alpha, comp)`` -> the run's numbers (jittered by seed)."""
    num = 0
    for f in (3, 5):
        for m in (9, 15):
            for alpha in (0.2, 0.8):
                for comp in (True, False):
                    for seed in range(3):
                        cell = [f"scenario.num_uavs={f}", f"scenario.num_users={m}", f"scenario.alpha={alpha}"]
                        overrides = [*cell, f"scenario.comp={comp}", f"seed={seed}", "+experiment=grid"]
                        final = {"reward": -1.0} | final_of(f, m, alpha, comp)
                        write_job(
                            root,
                            f"{num}_j",
                            overrides,
                            seed=seed,
                            experiment="grid",
                            final={k: v * (1 + 0.01 * (seed - 1)) for k, v in final.items()},
                            scenario={"num_uavs": f, "num_users": m, "alpha": alpha, "comp": comp},
                        )
                        num += 1
    return root


def test_grid_claims_compare_each_cell_on_rate_and_power(tmp_path):
    # F = 5 serves more rate everywhere; CoMP spends less power everywhere; CoMP's rate is higher
    # in every cell but one (F = 3, M = 9, alpha = 0.2), where it is lower: not reproduced
    def final_of(f, m, alpha, comp):
        worse = (f, m, alpha) == (3, 9, 0.2)
        rate = 10.0 * f + m + (2.0 if comp != worse else 0.0)
        return {"total_rate_mbps": rate, "total_power_w": 20.0 - (5.0 if comp else 0.0)}

    variants = read_sweep(grid_sweep(tmp_path, final_of)).variants["grid"]
    uavs, power, rate = claims_for(report.EXPERIMENTS["grid"], variants)
    assert uavs.verdict == "reproduced" and power.verdict == "reproduced"
    assert rate.verdict == "not reproduced"
    primary = {}  # claim -> the steady-state verdict of each pair
    for claim in (uavs, power, rate):  # one pair per combination of the other three factors
        pairs = [line.split("; episode-mean eval")[0] for line in claim.lines if line.startswith("- [")]
        primary[claim.text] = [pair.rsplit("**", 2)[-2] for pair in pairs]
    assert primary[uavs.text] == primary[power.text] == ["reproduced"] * 8
    assert sorted(primary[rate.text]) == ["not reproduced"] + ["reproduced"] * 7
    assert "scenario.num_uavs=5 over scenario.num_uavs=3 (total rate (Mb/s))" in uavs.lines[0]
    assert any("[scenario.num_users=15, scenario.alpha=0.8, scenario.comp=true] " in line for line in uavs.lines)
    bad = next(line for line in rate.lines if "scenario.num_uavs=3, scenario.num_users=9, scenario.alpha=0.2]" in line)
    assert bad.split("; episode-mean eval")[0].endswith("**not reproduced**")
    # power: CoMP's 15 W against 20 W, e = -25%, on the claimed (smaller) side
    assert "e = -25.0%" in power.lines[0] and "power (W)" in power.lines[0]
    # a larger power under CoMP would be against the claim
    flipped = read_sweep(grid_sweep(tmp_path / "flipped", lambda f, m, a, c: {"total_power_w": 20.0 + 5.0 * c}))
    (_, power_flipped, _) = claims_for(report.EXPERIMENTS["grid"], flipped.variants["grid"])
    assert power_flipped.verdict == "not reproduced"


def test_a_claim_over_several_pairs_is_refuted_only_at_the_family_level(tmp_path):
    # E6 has two pairs (K = 2). Against both velocity models acceleration scores Δ = -0.13 at a
    # spread where Δ's 95% interval (± 0.113) excludes 0 but its 97.5% (Bonferroni) one doesn't
    cv = [0.0, 0.05, -0.05]  # B's interval spans 0: the verdict is on Δ
    ca = [v - 0.13 for v in cv]
    pair = difference(ca, cv)
    family = difference(ca, cv, 1 - 0.05 / 2)
    assert pair.hi < 0 < family.hi  # the construction holds
    sweep = read_sweep(motion_sweep(tmp_path, ca, cv))
    (claim,) = claims_for(report.EXPERIMENTS["motion"], sweep.variants["motion"])
    pairs = [line.split("; episode-mean eval")[0] for line in claim.lines if line.startswith("- ")]
    assert all(pair.endswith("**not reproduced**") for pair in pairs)  # each at 95%
    assert claim.verdict == "inconclusive" and "97.50% (Bonferroni)" in claim.note
    # a wider effect is refuted at the family level too
    sweep = read_sweep(motion_sweep(tmp_path / "wide", [v - 0.3 for v in cv], cv))
    (claim,) = claims_for(report.EXPERIMENTS["motion"], sweep.variants["motion"])
    assert claim.verdict == "not reproduced"


# ---------------------------------------------------------------------------------------------
# the whole report
# ---------------------------------------------------------------------------------------------
def test_alpha_sweep_report_marks_failed_and_missing(tmp_path):
    root = tmp_path / "sweep"
    root.mkdir()
    write_plan(root, {"scenario.alpha": "0.0,0.5,0.8,1.0", "seed": "0,1"}, ["+experiment=alpha_sweep"], "alpha_sweep")
    num = 0
    values = {(0.0, 0): 10.0, (0.0, 1): 12.0, (0.5, 0): 20.0}
    for (alpha, seed), power in values.items():
        overrides = [f"scenario.alpha={alpha}", f"seed={seed}", "+experiment=alpha_sweep"]
        write_job(
            root,
            f"{num}_{','.join(overrides)}",
            overrides,
            seed=seed,
            experiment="alpha_sweep",
            final={"total_power_w": power, "reward": -alpha},
            scenario={"alpha": alpha},
        )
        num += 1
    overrides = ["scenario.alpha=0.5", "seed=1", "+experiment=alpha_sweep"]
    write_job(root, "3_failed", overrides, seed=1, experiment="alpha_sweep", scenario={"alpha": 0.5}, failed=True)
    (root / "4_+experiment=alpha_sweep,scenario.alpha=1.0,seed=0").mkdir()  # never started: folder name only

    md = build_report(root).read_text()  # no checkpoint: E7 skipped, no rollout
    rows = table_rows(md, "alpha_sweep")
    # alpha = 0: two seeds, power 10 and 12 -> 11 ± t(0.975, 1) * sd / sqrt(2)
    half = t975(1) * math.sqrt(2.0) / math.sqrt(2)  # sd of (10, 12) is sqrt(2)
    assert rows["scenario.alpha=0"][5] == f"11 ± {half:.2g}"
    assert parse_estimate(rows["scenario.alpha=0"][5]) == pytest.approx((11.0, half), rel=0.05)
    assert rows["scenario.alpha=0"][1] == "2 of 2 (seeds 0,1)"
    # alpha = 0.5: one ok seed, one failed -> no interval, the failure marked
    assert rows["scenario.alpha=0.5"][5] == "20 (n=1: CI undefined)"
    assert "1 failed (seed 1)" in rows["scenario.alpha=0.5"][2]
    assert "ValueError: synthetic failure" in md
    # alpha = 1 never started, 0.8 planned but absent, 0.2/0.4/0.6 only in SPEC 10: no numbers
    missing = [
        "scenario.alpha=1",
        "scenario.alpha=0.8 (in multirun.yaml, no job folder)",
        "scenario.alpha=0.2 (listed in the experiment, not in this sweep)",
        "scenario.alpha=0.6 (listed in the experiment, not in this sweep)",
    ]
    for table in ("Training final window", "Steady-state eval", "Episode-mean eval"):
        rows = table_rows(md, "alpha_sweep", table)
        for label in missing:
            assert rows[label][3:] == ["missing"] * 4, label
            assert not re.search(r"\d", "".join(rows[label][3:]))
        assert "1 not started (seed 0)" in rows["scenario.alpha=1"][2]
        if table.startswith("Training"):  # the references are evaluations: not in the training table
            assert not any(k.startswith("*") for k in rows)
            continue
        # references: no heuristic in any summary; random from every ok summary, per alpha
        heuristic = [r for k, r in rows.items() if k.startswith("*heuristic")]
        assert heuristic and all(r[3:] == ["missing"] * 4 for r in heuristic)
        random_rows = {k: r for k, r in rows.items() if k.startswith("*random")}
        assert random_rows["*random policy (reference, eval) @ scenario.alpha=0*"][3] == "-2 ± 0"
        assert (
            random_rows["*random policy (reference, eval) @ scenario.alpha=0.8 (in multirun.yaml, no job folder)*"][3:]
            == ["missing"] * 4
        )
    assert "### Claim: The power rises with alpha (E1)." in md
    assert "n = 3 runs, 2 variants" in md
    for ext in ("png", "pdf"):
        assert (root / f"e1_alpha_sweep.{ext}").stat().st_size > 1000
    assert "Not drawn: no ok run with `checkpoints/final.pt`." in md


def test_every_experiment_writes_its_figures(tmp_path):
    def sweep(name, experiment, variants):
        root = tmp_path / name
        num = 0
        for overrides, kwargs in variants:
            final = kwargs.pop("final", {"reward": -1.0})
            for seed in range(2):
                full = [*overrides, f"seed={seed}", f"+experiment={experiment}"]
                shifted = {k: v + 0.01 * seed for k, v in final.items()}
                job_kwargs = {"heuristic": {"reward": -1.2}} | kwargs
                write_job(root, f"{num}_j", full, seed=seed, experiment=experiment, final=shifted, **job_kwargs)
                num += 1
        return root

    algos = ["modified", "maddpg", "dec_maddpg", "ddpg"]

    roots = {
        "e3_algorithms": sweep(
            "algorithms",
            "algorithms",
            [([f"algo={a}"], {"algo": a, "final": {"reward": -1 + i / 10}}) for i, a in enumerate(algos)],
        ),
        "e2_min_rate_sweep": sweep(
            "min_rate",
            "min_rate_sweep",
            [
                (
                    [f"scenario.min_user_rate={r}"],
                    {"scenario": {"min_user_rate": r}, "final": {"total_rate_mbps": 30 - i}},
                )
                for i, r in enumerate((100, 10000, 1000000))
            ],
        ),
        "e4_comp": sweep(
            "comp",
            "comp",
            [
                ([f"scenario.comp={c}"], {"scenario": {"comp": c, "num_uavs": 5, "num_users": 15}})
                for c in (True, False)
            ],
        ),
        "e5_grid": sweep(
            "grid",
            "grid",
            [
                (
                    [f"scenario.num_uavs={f}", f"scenario.num_users={m}", f"scenario.alpha={a}", f"scenario.comp={c}"],
                    {
                        "scenario": {"num_uavs": f, "num_users": m, "alpha": a, "comp": c},
                        "final": {"total_power_w": 10 * f + a, "total_rate_mbps": m + 5 * c},
                    },
                )
                for f, m in ((3, 9), (5, 15))
                for a in (0.2, 0.8)
                for c in (True, False)
            ],
        ),
        "e6_motion": motion_sweep(tmp_path / "motion", [-0.9, -0.92], [-1.0, -1.02]),
        "smoke_curves": sweep("smoke", "smoke", [(["train.lr_actor=0.01"], {}), (["train.lr_actor=0.001"], {})]),
    }
    for stem, root in roots.items():
        md = build_report(root, trajectory=False).read_text()
        for ext in ("png", "pdf"):
            assert (root / f"{stem}.{ext}").stat().st_size > 1000, (stem, ext)
        assert f"]({stem}.png)" in md and f"]({stem}.pdf)" in md
    md = (roots["e3_algorithms"] / "report.md").read_text()  # one scenario: one row per reference
    assert "| *heuristic policy (reference, eval)* | 8 (from the runs' summaries) |" in md
    assert "-1.2 ± 0" in md
    assert "not one of SPEC 10's: generic" in (roots["smoke_curves"] / "report.md").read_text()
    md = (roots["e6_motion"] / "report.md").read_text()
    assert "Overrides shared by all its variants" not in md  # budget=quick is not a variant key
    assert "| scenario.motion=constant_acceleration | 2 (seeds 0,1) | 0 |" in md


def test_grid_figure_draws_the_steady_eval_of_runs_copied_without_metrics(tmp_path):
    """E5's figure reads the evaluation (the claims' source), so a sweep kept without its
    metrics.csv (docs/results/ keeps summaries only) still gets its figure."""
    root, num = tmp_path / "grid", 0
    for f in (3, 5):
        for c in (True, False):
            for seed in range(2):
                overrides = [f"scenario.num_uavs={f}", f"scenario.comp={c}", f"seed={seed}", "+experiment=grid"]
                final = {"total_power_w": 10.0 * f + seed, "total_rate_mbps": 5.0 * f + c}
                job = write_job(
                    root,
                    f"{num}_j",
                    overrides,
                    seed=seed,
                    experiment="grid",
                    final=final,
                    scenario={"num_uavs": f, "comp": c},
                    heuristic={"reward": -1.2, "total_power_w": 9.0},
                )
                (job / "metrics.csv").unlink()
                num += 1
    md = build_report(root, trajectory=False).read_text()
    assert "](e5_grid.png)" in md and (root / "e5_grid.png").stat().st_size > 1000
    # the claims' pairs say the training window is not measured, not that a variant has no runs
    assert "training final window: not measured (the ok runs of scenario." in md
    assert "no successful runs" not in md and "steady-state eval: e = " in md


def test_incomplete_run_and_cli(tmp_path):
    root = motion_sweep(tmp_path / "sweep", [-0.9, -0.91], [-1.0, -1.01])
    summary_path = next(root.glob("0_*")) / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["frames"] = 7  # a run stopped after 7 of 20 frames
    summary_path.write_text(json.dumps(summary))
    subprocess.run(
        [sys.executable, "-m", "uavvlc.report", str(root), "--no-trajectory"], check=True, capture_output=True
    )
    md = (root / "report.md").read_text()
    assert "incomplete (seed 0)" in md and "stopped early: 7 of 20 frames" in md
    assert "| scenario.motion=constant_acceleration | 1 (seed 1) |" in md
    assert "n=1: CI undefined" in md


def test_e7_draws_the_best_run_that_has_a_checkpoint(tmp_path):
    """SPEC 10: E7 from the best run. The steady reward decides; a run without final.pt is skipped."""
    from uavvlc.report.markdown import pick_trajectory_job

    root = motion_sweep(tmp_path / "sweep", [-0.9, -0.3], [-0.5, -0.1])  # cv seed 1 best, bounded cv too
    assert pick_trajectory_job(read_sweep(root)) is None  # no checkpoints yet

    def checkpoint(prefix: str) -> None:
        final = next(root.glob(f"{prefix}_*")) / "checkpoints" / "final.pt"
        final.parent.mkdir()
        final.write_bytes(b"")

    for prefix in ("0", "1", "2"):  # ca seeds 0 and 1, cv seed 0; not cv seed 1 (job 3)
        checkpoint(prefix)
    job, variant = pick_trajectory_job(read_sweep(root))
    assert (job.seed, job.steady_eval["reward"]) == (1, -0.3) and "constant_acceleration" in variant.label
    checkpoint("5")  # bounded cv seed 1, -0.1: the best of all now
    job, variant = pick_trajectory_job(read_sweep(root))
    assert job.path.name.startswith("5_") and job.steady_eval["reward"] == -0.1


@pytest.mark.slow
def test_real_tiny_run_with_trajectories(tmp_path):
    """A real run folder (about 10 s of training) read back, with E7's rollout of its checkpoint."""
    job = tmp_path / "sweep" / "job0"
    tiny = ["train.total_decisions=320", "train.num_envs=4", "train.init_random_decisions=80"]
    tiny += ["train.eval_every_decisions=160", "train.eval_envs=2", "train.final_eval_envs=2", "progress=false"]
    tiny += ["scenario.frames_per_episode=5"]
    subprocess.run([sys.executable, "-m", "uavvlc.train", *tiny, f"hydra.run.dir={job}"], check=True)
    md = build_report(job.parent, trajectory_frames=3).read_text()
    assert "progress=" not in md.split("## All job folders")[0]  # no variant key
    assert "1 (seed 0)" in md
    assert "rolled out deterministically for 3 frames" in md
    for ext in ("png", "pdf"):
        assert (job.parent / f"e7_trajectories.{ext}").stat().st_size > 1000
        assert (job.parent / f"unnamed_curves.{ext}").exists()


# ---------------------------------------------------------------------------------------------
# files the report cannot read exactly: the job is malformed, none of its numbers used
# ---------------------------------------------------------------------------------------------
def _edit_metrics(job: Path, edit) -> None:
    lines = (job / "metrics.csv").read_text().splitlines()
    (job / "metrics.csv").write_text(edit(lines))


def _edit_summary(job: Path, edit) -> None:
    summary = json.loads((job / "summary.json").read_text())
    edit(summary)
    (job / "summary.json").write_text(json.dumps(summary))


def _cell(lines: list[str], row: int, column: int, value: str) -> list[str]:
    cells = lines[row].split(",")
    cells[column] = value
    return lines[:row] + [",".join(cells)] + lines[row + 1 :]


DAMAGES = {
    # a write cut short: the last row's last number shorter ("-0.5" -> "-0."), no line end
    "cut": (lambda job: _edit_metrics(job, lambda lines: "\n".join(lines)[:-2]), "metrics.csv: its last line"),
    "cells": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(lines[:5] + [lines[5][:-5]] + lines[6:]) + "\n"),
        "metrics.csv line 6: 7 cells, the header has 8",
    ),
    "text": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(_cell(lines, 7, 3, "n/a")) + "\n"),
        "metrics.csv line 8, column train/reward: 'n/a' is not a number",
    ),
    "empty": (lambda job: (job / "metrics.csv").write_text(""), "metrics.csv: empty"),
    "rows": (
        lambda job: _edit_metrics(job, lambda lines: "\n".join(lines[:-1]) + "\n"),
        "metrics.csv: 19 rows, summary.json says 20 frames",
    ),
    "no_key": (lambda job: _edit_summary(job, lambda s: s.pop("final_eval")), "summary.json: no final_eval"),
    "no_frames": (lambda job: _edit_summary(job, lambda s: s.pop("frames")), "summary.json: no frames"),
    "no_checkpoint": (lambda job: _edit_summary(job, lambda s: s.pop("checkpoint")), "summary.json: no checkpoint"),
    "not_number": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].update(steady_reward="-1.0")),
        "summary.json: final_eval holds values that are not numbers (steady_reward)",
    ),
    "no_metric": (
        lambda job: _edit_summary(job, lambda s: s["final_eval"].pop("steady_reward")),
        "summary.json: final_eval has no steady_reward",
    ),
    "config": (lambda job: (job / "config.yaml").write_text("scenario: [\n"), "config.yaml: unreadable YAML"),
    "overrides": (
        lambda job: (job / ".hydra" / "overrides.yaml").write_text("seed: 0\n"),
        ".hydra/overrides.yaml: a YAML dict, not a list",
    ),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_job_with_a_file_it_cannot_read_exactly_is_malformed(tmp_path, damage):
    from uavvlc.report.sweep import load_job

    job = write_job(tmp_path, "w", ["seed=0"], seed=0, experiment=None)
    assert load_job(job).ok
    edit, note = DAMAGES[damage]
    edit(job)
    loaded = load_job(job)
    assert loaded.status == "malformed" and note in loaded.note, loaded.note
    assert not (loaded.final_eval or loaded.steady_eval or loaded.final_window or loaded.curves or loaded.summary)


def test_a_cut_metrics_row_takes_its_job_out_of_every_number(tmp_path):
    root = motion_sweep(tmp_path / "sweep", [-0.9, -0.7], [-1.0, -1.01])
    job = next(root.glob("1_*"))  # seed 1 of constant_acceleration: its last row cut inside a number
    _edit_metrics(job, lambda lines: "\n".join(lines)[:-2])
    md = build_report(root, trajectory=False).read_text()
    rows = table_rows(md, "motion", "Training final window")
    assert rows["scenario.motion=constant_acceleration"][1] == "1 (seed 0)"
    assert "1 malformed (seed 1)" in rows["scenario.motion=constant_acceleration"][2]
    assert rows["scenario.motion=constant_acceleration"][3].startswith("-0.9 ")  # seed 0's alone
    assert f"`{job.name}` (seed 1): malformed; metrics.csv: its last line has no line end" in md


def test_stops_in_the_final_evaluation_and_errors_are_not_ok(tmp_path):
    from uavvlc.report.sweep import load_job

    job = write_job(tmp_path, "w", ["seed=0"], seed=0, experiment=None)
    _edit_summary(job, lambda s: s.update(final_eval=None, stopped_by="SIGTERM"))
    loaded = load_job(job)
    assert loaded.status == "incomplete" and "stopped by SIGTERM during the final evaluation" in loaded.note
    _edit_summary(job, lambda s: s.update(stopped_by=None, error="non-finite loss: loss_actor is nan"))
    loaded = load_job(job)
    assert loaded.status == "failed" and "loss_actor is nan" in loaded.note and not loaded.final_window
