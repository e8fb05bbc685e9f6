"""The report's figures (``uavvlc/report/figures.py``): every experiment writes its figures (E5's from
the steady evaluation, also of runs copied without metrics); E7's rollout of a checkpoint puts the
heuristic on the learned policy's scenario, in the env the policy was trained in (a design run's
too), drawn from a real tiny run."""

from __future__ import annotations

import subprocess
import sys

import pytest

from reports import motion_sweep, write_job
from runs import compose_run
from uavvlc.report import build_report
from uavvlc.train import train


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


def test_e7_rollout_puts_the_heuristic_on_the_learned_policys_scenario(tmp_path):
    from uavvlc.report.figures import figure_trajectories, rollout_trajectories

    train(compose_run("algo=modified"), tmp_path)
    traj = rollout_trajectories(tmp_path / "checkpoints" / "final.pt", frames=2)
    steps = 2 * 10  # frames x K
    assert traj["uav"].shape == traj["heuristic_uav"].shape == (steps + 1, 3, 3)
    # the same scenario: same start, and the users (whom no policy moves) walk the same tracks
    assert (traj["uav"][0] == traj["heuristic_uav"][0]).all()
    assert (traj["user"] == traj["heuristic_user"]).all()
    assert not (traj["uav"][1:] == traj["heuristic_uav"][1:]).all()  # but two different policies fly
    paths = figure_trajectories(traj, tmp_path, "e7", "title")
    assert {p.suffix for p in paths} == {".png", ".pdf"} and all(p.stat().st_size > 1000 for p in paths)


def test_the_reports_trajectories_fly_a_design_run_in_its_own_env(tmp_path):
    """E7's rollout of a checkpoint: the learned policy in the env it was trained in (here a residual
    over the heuristic with a near-zero correction: close to the heuristic's own tracks)."""
    from uavvlc.report.figures import rollout_trajectories

    train(compose_run("design.residual=heuristic", "train.total_decisions=160"), tmp_path)
    traj = rollout_trajectories(tmp_path / "checkpoints" / "final.pt", frames=3)
    assert traj["uav"].shape == traj["heuristic_uav"].shape == (31, 3, 3)  # 3 frames of 10 decisions
    assert abs(traj["uav"] - traj["heuristic_uav"]).max() < 0.5  # m: the correction starts near 0
    assert abs(traj["uav"] - traj["heuristic_uav"]).max() > 0.0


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


def test_a_copy_without_checkpoints_keeps_the_e7_its_report_drew(tmp_path):
    """docs/results holds sweeps copied without their checkpoints: rebuilding the report (to add the
    bound, say) keeps E7's figure and its text, and says the checkpoint is gone."""
    import shutil

    job = tmp_path / "sweep" / "0_algo=modified"
    train(compose_run("algo=modified"), job)
    first = build_report(job.parent, trajectory_frames=2).read_text()
    drawn = first.split("## E7", 1)[1].split("## All job folders", 1)[0]
    assert "](e7_trajectories.png)" in drawn and f"Run `{job.name}`" in drawn
    shutil.rmtree(job / "checkpoints")
    (job / "metrics.csv").unlink()  # nor its curves: the figure the first build drew stays, said so
    curves = sorted(job.parent.glob("*_curves.png"))
    assert len(curves) == 1
    drawn_bytes = curves[0].read_bytes()
    again = build_report(job.parent, trajectory_frames=2).read_text()
    assert curves[0].read_bytes() == drawn_bytes and f"]({curves[0].name})" in again
    assert "The figure of an earlier build of this report (this folder holds no runs' metrics.csv)" in again
    kept = again.split("## E7", 1)[1].split("## All job folders", 1)[0]
    assert "the run's checkpoint is not in this folder" in kept
    assert (
        kept.replace(" (Drawn by an earlier build of this report; the run's checkpoint is not in this folder.)", "")
        == drawn
    )
    (job.parent / "e7_trajectories.png").unlink()  # the note alone is not a figure
    assert "Not drawn: no ok run with `checkpoints/final.pt`." in build_report(job.parent).read_text()
