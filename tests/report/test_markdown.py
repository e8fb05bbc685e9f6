"""``report.md`` of a sweep (``uavvlc/report/markdown.py``) on synthetic folders with known numbers: the
paper's claims with their measured effects and verdicts (a reference near zero judged on the
difference, every baseline needed, each grid cell compared, a family of pairs refuted only at the
family level), the tables with failed and missing variants marked, E7's pick of the best run
with a checkpoint."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml

from reports import motion_sweep, t975, table_rows, write_job
from uavvlc import report
from uavvlc.report import build_report, claims_for, difference, mean_ci, read_sweep


# claims on constructed sweeps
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
    missing = ["modified_team", "ddpg", "masac", "isac", "mappo", "ippo", "shac"]
    assert [label for label in labels if "not in this sweep" in label] == [
        f"algo={name} (listed in the experiment, not in this sweep)" for name in missing
    ]
    claim, team, families, gradient = claims_for(report.EXPERIMENTS["algorithms"], variants)
    assert claim.verdict == "inconclusive"  # two reproduced, ddpg missing
    assert sum("**reproduced**" in line.split("; episode-mean eval")[0] for line in claim.lines) == 2
    assert "no ok runs of ddpg" in claim.lines[-1]
    assert team.verdict == "inconclusive" and "no ok runs of modified_team" in team.lines[0]
    assert families.verdict == "inconclusive" and "no ok runs of masac" in families.lines[0]
    assert gradient.verdict == "inconclusive" and "no ok runs of shac" in gradient.lines[0]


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


def write_plan(root: Path, params: dict[str, str], task: list[str], experiment: str) -> None:
    plan = {"hydra": {"sweeper": {"params": params}, "overrides": {"task": task}}, "experiment": experiment}
    (root / "multirun.yaml").write_text(yaml.safe_dump(plan))


def parse_estimate(cell: str) -> tuple[float, float]:
    mean, half = cell.split(" ± ")
    return float(mean), float(half.split()[0])


# the whole report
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
    # alpha = 1 never started (a row, no numbers); 0.8 planned but absent, 0.2/0.4/0.6 only in SPEC 10:
    # named in one line each, not rows of empty cells
    assert "Not run (in multirun.yaml, no job folder): `scenario.alpha=0.8`." in md
    assert "Not run (listed in the experiment, not in this sweep): `scenario.alpha=0.2`, " in md
    for table in ("Training final window", "Steady-state eval", "Episode-mean eval"):
        rows = table_rows(md, "alpha_sweep", table)
        assert rows["scenario.alpha=1"][3:] == ["missing"] * 4
        assert not re.search(r"\d", "".join(rows["scenario.alpha=1"][3:]))
        assert not any("0.8" in label or "0.2" in label for label in rows)
        assert "1 not started (seed 0)" in rows["scenario.alpha=1"][2]
        if table.startswith("Training"):  # the references are evaluations: not in the training table
            assert not any(k.startswith("*") for k in rows)
            continue
        # references: no heuristic in any summary; random from every ok summary, per alpha
        heuristic = [r for k, r in rows.items() if k.startswith("*heuristic")]
        assert heuristic and all(r[3:] == ["missing"] * 4 for r in heuristic)
        random_rows = {k: r for k, r in rows.items() if k.startswith("*random")}
        assert random_rows["*random policy (reference, eval) @ scenario.alpha=0*"][3] == "-2 ± 0"
    assert "### Claim: The power rises with alpha (E1)." in md
    assert "n = 3 runs, 2 variants" in md
    # the claims first, the definitions last; the plan's seeds counted, never "?"
    assert (
        md.index("## Claims at a glance")
        < md.index("## E1")
        < md.index("## All job folders")
        < md.index("## Definitions")
    )
    assert "seed(s)" not in md and "? seed" not in md
    for ext in ("png", "pdf"):
        assert (root / f"e1_alpha_sweep.{ext}").stat().st_size > 1000
    assert "Not drawn: no ok run with `checkpoints/final.pt`." in md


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


def test_a_report_of_one_run_folder_names_its_experiment_and_figure_after_the_run(tmp_path):
    """Issue 40: no ``unnamed_curves.png`` for a run folder reported on its own."""
    job = write_job(tmp_path, "00-59-23_modified_seed0", ["seed=0"], seed=0, experiment=None)
    md = build_report(job, trajectory=False).read_text()
    assert "## Experiment `00-59-23_modified_seed0`" in md
    assert (job / "00-59-23_modified_seed0_curves.png").is_file() and "unnamed" not in md
