"""The report's matplotlib figures (PNG and PDF): curves with t bands, E2's rate against R_min,
E5's rate against power, and E7's trajectories from a rollout of a trained policy.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from uavvlc.report.experiments import Experiment
from uavvlc.report.formatting import fmt
from uavvlc.report.stats import LEVEL, Estimate, mean_ci, t_quantile
from uavvlc.report.sweep import METRIC_LABEL, TABLE_METRICS, Job, Variant, as_number, reference_groups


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


def _plot_curves(ax, variants: list[Variant], names: dict, metric: str, colours: dict, prefix: str = "train/") -> bool:
    drawn = False
    for variant in variants:
        frames, mean, lo, hi = curve_band(variant.ok_jobs, f"{prefix}{metric}")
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


def _single_reference(variants: list[Variant], name: str, kind: str = "references") -> Estimate | None:
    """The reference's eval reward (``kind``: episode ``references`` or ``steady_references``) when
    all the variants share one reference setting."""
    groups = reference_groups(variants)
    if len(groups) != 1:
        return None
    (jobs,) = groups.values()
    return mean_ci((getattr(j, kind).get(name) or {}).get("reward") for j in jobs)


def _display_names(exp: Experiment | None, variants: list[Variant]) -> dict:
    names = {}
    for variant in variants:
        fv = variant.factor_values
        if exp is None:
            name = variant.label
        elif exp.name == "alpha_sweep":
            name = f"α = {fmt(as_number(fv.get('scenario.alpha')), 3)}"
        elif exp.name == "min_rate_sweep":
            name = f"R_min = {fmt(as_number(fv.get('scenario.min_user_rate')), 3)} b/s"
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


def _colours(variants: list[Variant], factor: str | None = None) -> dict:
    plt = _pyplot()
    if factor:
        values = [as_number(v.factor_values.get(factor)) for v in variants]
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


CURVE_ROWS = (
    ("train/", "references", "training (exploration noise)"),
    ("eval/steady_", "steady_references", "periodic eval, steady state (whole episodes)"),
)


def figure_curves(
    variants: list[Variant], exp: Experiment | None, metrics, out: Path, stem: str, title: str, colour_by=None
):
    """Per metric the training curve (top) and the periodic evaluation's steady state (bottom),
    with the heuristic, ceiling [D17] and random references' evaluations as horizontal lines."""
    plt = _pyplot()
    shown = [v for v in variants if any(j.curves for j in v.ok_jobs)]
    if not shown:  # no metrics.csv in the folder (a copy without them): nothing to draw
        return []
    names, colours = _display_names(exp, shown), _colours(shown, colour_by)
    fig, axes = plt.subplots(2, len(metrics), figsize=(4.6 * len(metrics), 7.2), squeeze=False)
    for row, (prefix, kind, label) in enumerate(CURVE_ROWS):
        for ax, metric in zip(axes[row], metrics, strict=True):
            _plot_curves(ax, shown, names, metric, colours, prefix)
            ax.set_title(label, fontsize=8)
            if metric == "reward":
                for ref, style in (("heuristic", "--"), ("ceiling", "-."), ("random", ":")):
                    est = _single_reference(variants, ref, kind)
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
    positive = all((as_number(v.factor_values.get("scenario.min_user_rate")) or 0) > 0 for v in variants if v.ok_jobs)
    for source, marker, label in (
        ("steady_eval", "d-", "steady-state eval"),
        ("final_eval", "s--", "episode-mean eval"),
        ("final_window", "o:", "training, final window"),
    ):
        xs, ys, errs = [], [], []
        for variant in variants:
            x = as_number(variant.factor_values.get("scenario.min_user_rate"))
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

    # the steady-state eval, the source E5's claims are judged on (a sweep copied without its
    # metrics.csv has no training window, and the training frames carry exploration noise)
    shown = [
        v
        for v in variants
        if v.estimate("steady_eval", "total_power_w").n and v.estimate("steady_eval", "total_rate_mbps").n
    ]
    if not shown:
        return []
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    cmap = plt.get_cmap("viridis")
    markers = "osD^vP*Xh<>"
    fm_values = sorted(
        {
            (as_number(v.factor_values.get("scenario.num_uavs")), as_number(v.factor_values.get("scenario.num_users")))
            for v in shown
        },
        key=lambda t: tuple(-1 if x is None else x for x in t),
    )
    for variant in shown:
        fv = variant.factor_values
        power = variant.estimate("steady_eval", "total_power_w")
        rate = variant.estimate("steady_eval", "total_rate_mbps")
        alpha = as_number(fv.get("scenario.alpha"))
        colour = cmap(alpha if alpha is not None else 0.5)
        fm = (as_number(fv.get("scenario.num_uavs")), as_number(fv.get("scenario.num_users")))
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
        _heuristic_point(ax, variant, (power.mean, rate.mean), markers[fm_values.index(fm) % len(markers)])
    ax.legend(handles=_grid_legend(fm_values, markers), fontsize=7, loc="best")
    scalar = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(scalar, ax=ax, label="alpha")
    ax.set_xlabel("total power (W), steady-state eval")
    ax.set_ylabel("total rate (Mb/s), steady-state eval")
    ax.grid(alpha=0.3)
    ax.set_title("E5: rate against power, one point per variant (95% CI bars)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, stem)


def _grid_legend(fm_values: list[tuple], markers: str) -> list:
    """E5's legend: a marker per (F, M) cell, the fill for CoMP, the heuristic's grey point."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], ls="", marker=markers[i % len(markers)], color="0.3", label=f"F={fmt(f, 3)}, M={fmt(m, 3)}")
        for i, (f, m) in enumerate(fm_values)
    ]
    return handles + [
        Line2D([], [], ls="", marker="o", color="0.3", label="CoMP on (filled)"),
        Line2D([], [], ls="", marker="o", color="0.3", mfc="none", label="CoMP off (hollow)"),
        Line2D([], [], ls="", marker="o", color="0.6", ms=4, label="heuristic (grey, line to the policy)"),
    ]


def _heuristic_point(ax, variant: Variant, policy: tuple[float, float], marker: str):
    """The cell's heuristic on the same held-out scenarios (its steady-state eval), joined to the policy."""
    values = [(j.steady_references.get("heuristic") or {}) for j in variant.ok_jobs]
    power = mean_ci(v.get("total_power_w") for v in values)
    rate = mean_ci(v.get("total_rate_mbps") for v in values)
    if not (power.n and rate.n):
        return
    ax.plot([policy[0], power.mean], [policy[1], rate.mean], color="0.75", lw=0.6, zorder=0)
    ax.plot(power.mean, rate.mean, marker, color="0.6", ms=4, zorder=1)


TRAJECTORY_DECISIONS = 2000  # the default rollout: one episode, at most this many decisions


def rollout_trajectories(checkpoint: Path, frames: int | None = None) -> dict:
    """Positions of the UAVs and users under a trained policy and under the heuristic, each
    deterministic on the same held-out scenario (same env seed: same start and user motion).

    ``frames`` defaults to one episode (at most ``TRAJECTORY_DECISIONS`` decisions); it is capped
    at one episode, so that no reset breaks the tracks.
    """
    from uavvlc.env import UavVlcEnv
    from uavvlc.learn.designs.env import make_env
    from uavvlc.learn.evaluation.episodes import make_policy
    from uavvlc.learn.evaluation.trained import load_policy

    actor, run = load_policy(checkpoint)
    if frames is None:
        frames = max(1, TRAJECTORY_DECISIONS // run.scenario.decisions_per_frame)
    frames = max(1, min(frames, run.scenario.frames_per_episode))  # one episode: no reset jump
    steps = frames * run.scenario.decisions_per_frame
    seed = run.train.eval_seed
    # the learned policy acts in the env it was trained in (its partial control and designs: a
    # residual, a waypoint, relative features); the heuristic in the plain one. Same scenario.
    learned = _rollout(make_env(run, batch_size=1, seed=seed), steps, lambda env: actor)
    plain = UavVlcEnv(run.scenario, batch_size=1, seed=seed)
    heuristic = _rollout(plain, steps, lambda env: make_policy("heuristic", env, seed=seed))
    return {
        "uav": learned["uav"],
        "user": learned["user"],
        "heuristic_uav": heuristic["uav"],
        "heuristic_user": heuristic["user"],
        "frames": frames,
        "seed": seed,
        "algo": run.algo.name,
    }


def _rollout(env, steps: int, policy_for) -> dict[str, np.ndarray]:
    """``[steps + 1, n, 3]`` tracks of a deterministic rollout of ``env`` (one scenario)."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(steps, policy_for(env), break_when_any_done=False)

    def track(name: str) -> np.ndarray:
        positions = data.get(("state", name))[0]
        last = data.get(("next", "state", name))[0, -1:]
        return torch.cat([positions, last]).double().cpu().numpy()

    return {"uav": track("uav_position"), "user": track("user_position")}


def figure_trajectories(traj: dict, out: Path, stem: str, title: str):
    """The learned policy's tracks (left) beside the heuristic's on the same scenario (right)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(12, 5.5))
    panels = ((traj["uav"], traj["user"], f"{traj['algo']} (learned)"),)
    if "heuristic_uav" in traj:
        panels += ((traj["heuristic_uav"], traj["heuristic_user"], "heuristic"),)
    everything = np.concatenate([np.concatenate([u, m], axis=1) for u, m, _ in panels], axis=1).reshape(-1, 3)
    low, high = everything.min(axis=0), everything.max(axis=0)
    for i, (uav, user, name) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1, projection="3d")
        _draw_tracks(ax, uav, user, plt.get_cmap("tab10"))
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_zlim(low[2], high[2])
        ax.set_title(name, fontsize=9)
    fig.suptitle(title, fontsize=9)
    return _save(fig, out, stem)


def _draw_tracks(ax, uav: np.ndarray, user: np.ndarray, cmap) -> None:
    for f in range(uav.shape[1]):
        xyz = uav[:, f]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=cmap(f % 10), lw=1.6, label=f"UAV {f}")
        ax.scatter(*xyz[0], color=cmap(f % 10), marker="o", s=20)
        ax.scatter(*xyz[-1], color=cmap(f % 10), marker="^", s=30)
    for m in range(user.shape[1]):
        xyz = user[:, m]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color="0.5", lw=0.8, label="users" if m == 0 else None)
        ax.scatter(*xyz[-1], color="0.4", marker="x", s=12)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")


def experiment_figures(exp: Experiment | None, name: str, variants: list[Variant], root: Path) -> list[Path]:
    """The figure an experiment's record asks for (curves of the table's metrics for a generic one)."""
    if exp is None:
        return figure_curves(variants, None, TABLE_METRICS, root, f"{_safe(name)}_curves", f"{name}")
    stem, figure = f"{exp.id.lower()}_{exp.name}", exp.figure
    if figure.kind == "min_rate":
        return figure_min_rate(variants, root, stem)
    if figure.kind == "grid":
        return figure_grid(variants, root, stem)
    return figure_curves(variants, exp, figure.metrics, root, stem, figure.title, figure.colour_by)


def kept_figures(exp: Experiment | None, name: str, root: Path) -> list[Path]:
    """The experiment's figure as an earlier build of the report drew it (PNG and PDF), if there."""
    stem = f"{exp.id.lower()}_{exp.name}" if exp else f"{_safe(name)}_curves"
    paths = [root / f"{stem}.{ext}" for ext in ("png", "pdf")]
    return paths if all(p.is_file() for p in paths) else []


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name)
