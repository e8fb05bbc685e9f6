"""A run's ``summary.json`` and the line the trainer prints at its end."""

from __future__ import annotations

from pathlib import Path

# in the folder of a seed that a sequence of seeds ended before it began (uavvlc/learn/seeds/sequence.py)
NOT_STARTED = "not_started.txt"
# the label of the final evaluation of a run that did no update (never "learned")
UNTRAINED = "untrained (no update of the policy: the policy as initialized)"
# what the four policies of a run's last line are (the ceiling is read as an upper bound otherwise)
POLICIES_LEGEND = (
    "learned: the trained policy; heuristic: the rule-based controller (fly over the users, hover "
    "at a covering altitude; the bar); ceiling: no trajectory (climb and hover over the centre: the "
    "score of learning no motion, not an upper bound); random: uniform random actions"
)


def window_mean(rows: list[dict], key: str, first: bool) -> float | None:
    """Mean of ``key`` over the first (or last) 10% of the rows, at least one row."""
    values = [row[key] for row in rows if key in row]
    if not values:
        return None
    window = max(1, len(values) // 10)
    chosen = values[:window] if first else values[-window:]
    return sum(chosen) / len(chosen)


def run_summary(
    rows: list[dict],
    evaluations: dict,
    checkpoint: Path | None,
    timing: dict,
    stopped: str | None,
    error: str | None = None,
    policy_updates: int | None = None,
) -> dict:
    """What ``summary.json`` holds. ``evaluations``: ``final``, ``random``, ``heuristic``, ``ceiling`` (each an
    :func:`uavvlc.learn.evaluation.episodes.evaluate` result, or None when the run stopped early); ``stopped``: the
    signal that stopped it; ``error``: what ended it otherwise (non-finite numbers); ``checkpoint``:
    the one it leaves (None: none was written); ``policy_updates``: the updates that stepped the
    policy (None: every update did): "trained" means the evaluated policy was updated at least once."""
    last = rows[-1] if rows else {}
    policy_updates = last.get("updates", 0) if policy_updates is None else policy_updates
    return {
        "frames": len(rows),
        "decisions": last.get("decisions", 0),
        "updates": last.get("updates", 0),
        "policy_updates": policy_updates,
        "trained": policy_updates > 0,  # false: its final evaluation is of the untrained policy
        "first_frames_reward": window_mean(rows, "train/reward", first=True),
        "last_frames_reward": window_mean(rows, "train/reward", first=False),
        "final_eval": evaluations.get("final"),
        "random_policy_eval": evaluations.get("random"),
        "heuristic_policy_eval": evaluations.get("heuristic"),
        "ceiling_policy_eval": evaluations.get("ceiling"),
        "stopped_by": stopped,
        "error": error,
        "checkpoint": None if checkpoint is None else str(checkpoint),
        **timing,
    }


def summary_line(summary: dict) -> str:
    """Training's first and last frames, then the whole-episode evaluations side by side."""

    def number(value) -> str:
        return "n/a" if value is None else f"{value:.4f}"

    line = (
        f"reward: training first frames {number(summary['first_frames_reward'])} -> last frames "
        f"{number(summary['last_frames_reward'])}"
    )
    final = summary.get("final_eval")
    if summary.get("error"):
        return line + f"; ended by {summary['error']}"
    if final is None:
        when = "during" if str(summary.get("checkpoint")).endswith("final.pt") else "before"  # final.pt: trained
        return line + f"; stopped by {summary.get('stopped_by')} {when} the final evaluation"
    parts = []
    for label, key in (
        ("learned" if summary.get("trained", True) else UNTRAINED, "final_eval"),
        ("heuristic", "heuristic_policy_eval"),
        ("ceiling", "ceiling_policy_eval"),
        ("random", "random_policy_eval"),
    ):
        result = summary.get(key)
        if result is None:  # a summary written before the ceiling reference [D17]
            continue
        parts.append(f"{label} {number(result['steady_reward'])} / {number(result['reward'])}")
    return (
        line
        + f"; whole-episode evaluation on {final['scenarios']} held-out scenarios, steady state / episode mean: "
        + ", ".join(parts)
    )


def batch_summary(summaries: list[dict], seeds: list[int]) -> dict:
    """The batch's result: its ``seeds``, every seed's summary (``runs``) and the mean over the seeds
    of their final evaluations (``final_eval``, None unless every seed has one), how the batch ended
    (the seeds' own)."""
    finals = [summary["final_eval"] for summary in summaries]
    mean = None
    if all(finals):
        keys = [key for key in finals[0] if all(isinstance(f.get(key), int | float) for f in finals)]
        mean = {key: sum(f[key] for f in finals) / len(finals) for key in keys}
    # how the batch ended: the first seed that did not end done (seeds run one after another stop
    # at the seed a signal or an error ended, which need not be the first)
    return {
        "seeds": list(seeds),
        "runs": summaries,
        "final_eval": mean,
        "stopped_by": next((s["stopped_by"] for s in summaries if s["stopped_by"]), None),
        "error": next((s["error"] for s in summaries if s["error"]), None),
    }
