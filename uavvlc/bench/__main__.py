"""``python -m uavvlc.bench env|train|seeds|window [options]``; ``--help`` lists the options."""

from __future__ import annotations

import argparse
import logging
import sys

import torch

from uavvlc.bench import env, seeds, updates, window
from uavvlc.bench.arguments import integer_at_least


def make_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The command line, and its subcommands' parsers by name."""
    parser = argparse.ArgumentParser(prog="python -m uavvlc.bench", description=__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    env.add_arguments(sub.add_parser("env", help="env.rollout throughput (beside the scalar reference: --reference)"))
    updates.add_arguments(sub.add_parser("train", help="one update of each algorithm against two baselines"))
    seeds.add_arguments(sub.add_parser("seeds", help="train.seeds=N in one process against N separate runs"))
    window.add_arguments(sub.add_parser("window", help="one analytic-gradient window beside one off-policy update"))
    for name in ("env", "train", "window"):
        sub.choices[name].add_argument(
            "--threads", type=integer_at_least(1), default=None, help="torch threads (default: torch's)"
        )
    return parser, dict(sub.choices)


def main(argv: list[str] | None = None) -> None:
    parser, _ = make_parser()
    args = parser.parse_args(argv)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # storage-initialization notices
    if getattr(args, "threads", None):  # seeds: every run its own process, its threads its own
        torch.set_num_threads(args.threads)
    benches = {
        "env": env.bench_env,
        "train": updates.bench_train,
        "seeds": seeds.bench_seeds,
        "window": window.bench_window,
    }
    benches[args.what](args)


if __name__ == "__main__":
    main(sys.argv[1:])
