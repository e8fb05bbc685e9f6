"""``python -m uavvlc.bench env``: ``env.rollout`` throughput, beside the scalar reference on request.

The baseline is the scalar reference of ``tests/reference.py`` (plain Python loops, one scenario
at a time), which is also what the differential test checks the env against. It lives with the
tests, not in the package (an installed ``uavvlc`` has no ``tests/``), so the bench times it only
when given its file: ``--reference tests/reference.py`` from a source checkout; then both run in
the same process and the table has a ratio column.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import time
from pathlib import Path

import torch

from uavvlc.bench.arguments import device, integer_at_least, positive_number
from uavvlc.bench.timing import ratio
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv

REFERENCE_OPTION = "--reference"
SLOTS_PER_DECISION = (1, 2, 4, 5, 10, 20, 25, 50, 100)  # the divisors of N = 100


def load_reference(path: str | Path):
    """The scalar reference module from its file (``tests/reference.py`` of a source checkout)."""
    path = Path(path)
    if not path.is_file():
        raise SystemExit(f"{REFERENCE_OPTION} {path}: no such file (the scalar reference is tests/reference.py)")
    spec = importlib.util.spec_from_file_location("uavvlc_scalar_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "reference_step"):
        raise SystemExit(
            f"{REFERENCE_OPTION} {path}: no reference_step in it (the scalar reference is tests/reference.py)"
        )
    return module


def time_rollout(cfg: ScenarioConfig, batch: int, seconds: float, device: str) -> tuple[float, int]:
    """Seconds per step of ``env.rollout`` with random actions (the spec's ``rand``)."""
    env = UavVlcEnv(cfg, batch_size=batch, device=device, seed=0)
    env.rollout(3, break_when_any_done=False)  # warm-up
    steps = 8
    while True:
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds or steps >= 4096:
            return elapsed / steps, steps
        steps = min(4096, max(steps * 2, int(steps * seconds / max(elapsed, 1e-6))))


def time_step(cfg: ScenarioConfig, batch: int, seconds: float, device: str) -> float:
    """Seconds per ``env.step`` on one tensordict, without a rollout's bookkeeping and stacking.

    The tensordict is a mid-frame one (as most of a rollout's are), and its ``"next"`` entry is
    dropped after each step, so each step sees the same input as a rollout's step would.
    """
    env = UavVlcEnv(cfg, batch_size=batch, device=device, seed=0)
    td = env.rand_action(env.step_mdp(env.step(env.rand_action(env.reset()))))
    env.step(td).pop("next")
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(td).pop("next")
        steps += 1
    return (time.perf_counter() - start) / steps


def time_reference(reference, cfg: ScenarioConfig, seconds: float) -> float:
    """Seconds per scenario-step of the scalar reference, on random states and actions.

    The steps run on from slot 0 through frame starts, as the env's do. The reference draws no
    random numbers (its user-velocity redraw is the deterministic part of Gauss-Markov, one call
    per user and frame), so it is timed with ``gauss_markov_sigma = 0``: the physics per slot,
    which is what is compared, is the same.
    """
    cfg = dataclasses.replace(cfg, user_mobility="gauss_markov", gauss_markov_sigma=0.0)
    env = UavVlcEnv(cfg, batch_size=1, seed=0)
    state = {key: value[0].tolist() for key, value in env.random_state().items()}
    state["slot"] = 0
    generator = torch.Generator().manual_seed(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or steps == 0:
        action = (torch.rand(cfg.num_uavs, cfg.action_dim, generator=generator) * 2 - 1).tolist()
        out = reference.reference_step(cfg, state, action)
        state = {key: out[key] for key in ("uav_position", "uav_velocity", "uav_acceleration")} | {
            "user_position": out["user_position"],
            "user_velocity": out["user_velocity"],
            "slot": state["slot"] + cfg.slots_per_decision,
        }
        steps += 1
    return (time.perf_counter() - start) / steps


def bench_env(args: argparse.Namespace) -> None:
    reference = load_reference(args.reference) if args.reference else None
    print(
        f"# env.rollout with random actions; torch threads={torch.get_num_threads()}, device={args.device}, "
        f"slots per decision S={args.slots_per_decision}"
    )
    if reference is None:
        print(f"# no scalar reference timed ({REFERENCE_OPTION} tests/reference.py adds it): no ratio column")
    print(
        "| F | M | B | decisions/s | env-slots/s | ns per link-slot | step-only slots/s | reference slots/s | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for num_uavs, num_users in args.sizes:
        cfg = ScenarioConfig(
            num_uavs=num_uavs,
            num_users=num_users,
            slots_per_frame=100,
            decisions_per_frame=100 // args.slots_per_decision,
            frames_per_episode=10_000,
        )
        reference_step = time_reference(reference, cfg, args.seconds) if reference else None
        reference_slots = cfg.slots_per_decision / reference_step if reference_step else None
        for batch in args.batches:
            step, _ = time_rollout(cfg, batch, args.seconds, args.device)
            step_only = batch * cfg.slots_per_decision / time_step(cfg, batch, args.seconds / 2, args.device)
            decisions = batch / step
            slots = decisions * cfg.slots_per_decision
            per_link = step / (batch * num_uavs * num_users * cfg.slots_per_decision) * 1e9
            ref_col = f"{reference_slots:,.0f}" if reference_slots else "-"
            speedup = ratio(slots / reference_slots) if reference_slots else "-"
            print(
                f"| {num_uavs} | {num_users} | {batch} | {decisions:,.0f} | {slots:,.0f} | {per_link:.1f} | "
                f"{step_only:,.0f} | "
                f"{ref_col} | {speedup} |",
                flush=True,
            )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--batches", type=integer_at_least(1), nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--sizes", type=_size, nargs="+", default=[(3, 9), (5, 15)], help="F,M pairs, e.g. 3,9 5,15")
    parser.add_argument("--slots-per-decision", type=int, default=1, choices=SLOTS_PER_DECISION)
    parser.add_argument("--seconds", type=positive_number, default=1.0, help="time per measurement")
    parser.add_argument("--device", type=device, default="cpu")
    parser.add_argument(
        REFERENCE_OPTION,
        metavar="PATH",
        default=None,
        help="time the scalar reference of this file beside the env (tests/reference.py of a source checkout)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        num_uavs, num_users = (int(part) for part in text.split(","))
    except ValueError:
        num_uavs = num_users = 0
    if num_uavs < 1 or num_users < 1:
        raise argparse.ArgumentTypeError(f"size {text!r}: allowed F,M (integers >= 1) such as 3,9") from None
    return num_uavs, num_users
