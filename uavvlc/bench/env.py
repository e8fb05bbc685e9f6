"""``python -m uavvlc.bench env``: ``env.rollout`` throughput beside the scalar reference.

The baseline is the scalar reference of ``tests/reference.py`` (plain Python loops, one scenario
at a time), which is also what the differential test checks the env against, timed in the same
process.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import torch

from uavvlc.bench.timing import ratio
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv

REFERENCE_PATH = Path(__file__).resolve().parents[2] / "tests" / "reference.py"


def load_reference():
    """The scalar reference, from a source checkout (it lives with the tests)."""
    if not REFERENCE_PATH.exists():
        return None
    spec = importlib.util.spec_from_file_location("uavvlc_scalar_reference", REFERENCE_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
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
    """Seconds per scenario-step of the scalar reference, on random states and actions."""
    env = UavVlcEnv(cfg, batch_size=1, seed=0)
    state = {key: value[0].tolist() for key, value in env.random_state().items()}
    state["slot"] = 1  # mid-frame: no user velocity redraw (the reference draws none)
    generator = torch.Generator().manual_seed(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        action = (torch.rand(cfg.num_uavs, cfg.action_dim, generator=generator) * 2 - 1).tolist()
        out = reference.reference_step(cfg, state, action)
        state = {key: out[key] for key in ("uav_position", "uav_velocity", "uav_acceleration")} | {
            "user_position": out["user_position"],
            "user_velocity": out["user_velocity"],
            "slot": 1,
        }
        steps += 1
    return (time.perf_counter() - start) / steps


def bench_env(args: argparse.Namespace) -> None:
    reference = None if args.no_reference else load_reference()
    print(
        f"# env.rollout with random actions; torch threads={torch.get_num_threads()}, device={args.device}, "
        f"slots per decision S={args.slots_per_decision}"
    )
    if reference is None:
        print("# scalar reference not found (run from a source checkout): no ratio column")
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
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--sizes", type=_size, nargs="+", default=[(3, 9), (5, 15)], help="F,M pairs, e.g. 3,9 5,15")
    parser.add_argument("--slots-per-decision", type=int, default=1, choices=[1, 2, 4, 5, 10, 20, 25, 50, 100])
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--no-reference", action="store_true")


def _size(text: str) -> tuple[int, int]:
    try:
        num_uavs, num_users = (int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected F,M such as 3,9") from None
    return num_uavs, num_users
