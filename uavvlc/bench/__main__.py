"""``python -m uavvlc.bench env|train [options]``; ``--help`` lists the options."""

from __future__ import annotations

import argparse
import logging
import sys

import torch

from uavvlc.bench import env, updates


def make_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The command line, and its subcommands' parsers by name."""
    parser = argparse.ArgumentParser(prog="python -m uavvlc.bench", description=__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    env.add_arguments(sub.add_parser("env", help="env.rollout throughput (beside the scalar reference: --reference)"))
    updates.add_arguments(sub.add_parser("train", help="one update of each algorithm against two baselines"))
    for name in ("env", "train"):
        sub.choices[name].add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    return parser, dict(sub.choices)


def main(argv: list[str] | None = None) -> None:
    parser, _ = make_parser()
    args = parser.parse_args(argv)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # storage-initialization notices
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.what == "env":
        env.bench_env(args)
    else:
        updates.bench_train(args)


if __name__ == "__main__":
    main(sys.argv[1:])
