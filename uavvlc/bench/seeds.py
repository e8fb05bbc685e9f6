"""``python -m uavvlc.bench seeds``: N seeds in one process (``train.seeds=N``) against N separate runs.

For each N of ``--seeds``, in one sitting: the wall time of one ``python -m uavvlc.train`` with
``train.seeds=N`` (``--batched-threads`` torch threads), and of the N single runs of the same
seeds, ``--parallel`` at a time on one thread each (two on a 2-core machine: its best for separate
runs). Every run is its own process, started as a user starts it, so the times include start-up,
the periodic and final evaluations and the references (computed by every run: the cache of
references is off here; a batched run evaluates the references once; every run, batched or not,
computes its periodic evaluations and references in its worker process beside training unless
``train.evaluation_worker=false``). ``--override`` adds training
overrides to both (e.g. a shorter ``train.total_decisions`` with the same per-frame work),
``--separate-override`` to the separate runs only (e.g. ``train.evaluation_worker=false``: separate
runs two at a time already fill both cores, so a worker beside each only shares them). The table
is Markdown; the run folders go under ``--out``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from uavvlc.bench.arguments import integer_at_least, integer_list
from uavvlc.bench.timing import ratio
from uavvlc.learn.config import CONF_DIR

TRAIN = [sys.executable, "-m", "uavvlc.train"]
TRAIN_PRESETS = sorted(path.stem for path in (CONF_DIR / "train").glob("*.yaml"))


def run_command(overrides: list[str], folder: Path, threads: int) -> list[str]:
    """A training run's command line, quiet, in ``folder``."""
    return [*TRAIN, *overrides, "progress=false", f"train.threads={threads}", f"hydra.run.dir={folder}"]


def wall_time(commands: list[list[str]], parallel: int) -> float:
    """Seconds to run ``commands``, ``parallel`` at a time (each in its own process); a failed run raises."""
    start, pending, running = time.perf_counter(), list(commands), []
    while pending or running:
        while pending and len(running) < parallel:
            command = pending.pop(0)
            running.append((command, subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
        command, process = running.pop(0)
        _, err = process.communicate()
        if process.returncode:
            raise RuntimeError(f"bench seeds: {' '.join(command)} failed:\n{err.decode()[-2000:]}")
    return time.perf_counter() - start


def bench_seeds(args: argparse.Namespace) -> None:
    out = Path(args.out or tempfile.mkdtemp(prefix="uavvlc-bench-seeds-"))
    # the references computed by every run (none read from the cache): what the figures have measured
    base = [f"train={args.train}", f"seed={args.seed}", "train.reference_cache=false", *args.override]
    separate_overrides = [*args.override, *args.separate_override]
    own = f" ({' '.join(args.separate_override)})" if args.separate_override else ""
    print(
        f"{len(args.seeds)} batched runs and {sum(args.seeds)} separate ones, each as long as a "
        f"python -m uavvlc.train train={args.train} (train=quick: about 3 minutes on 2 cores, and the "
        "default --seeds 1 2 5 10 about 1.5 hours; docs/benchmarks.md)",
        flush=True,
    )
    print(f"train={args.train} {' '.join(args.override)}; separate runs{own} {args.parallel} at a time, 1 thread each;")
    print(f"the batched run on {args.batched_threads or 'torch default'} threads; run folders under {out}\n")
    print("| seeds N | one process, train.seeds=N (s) | N separate runs (s) | speed-up | s per seed, batched |")
    print("|---|---|---|---|---|")
    for n in args.seeds:
        batched_dir = out / f"batched_{n}"
        batched = wall_time([run_command([*base, f"train.seeds={n}"], batched_dir, args.batched_threads)], 1)
        folders = [out / f"separate_{n}" / f"seed{k}" for k in range(n)]
        singles = [
            run_command([*base[:1], f"seed={args.seed + k}", *separate_overrides], folder, 1)
            for k, folder in enumerate(folders)
        ]
        separate = wall_time(singles, args.parallel)
        print(f"| {n} | {batched:.1f} | {separate:.1f} | {ratio(separate / batched)} | {batched / n:.1f} |", flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=integer_list, default=[1, 2, 5, 10])
    parser.add_argument("--train", default="quick", choices=TRAIN_PRESETS, help="the train preset (conf/train/)")
    parser.add_argument("--seed", type=integer_at_least(0), default=0, help="the first seed")
    parser.add_argument("--parallel", type=integer_at_least(1), default=2, help="separate runs at a time")
    parser.add_argument(
        "--batched-threads",
        type=integer_at_least(0),
        default=1,
        help="the batched run's torch threads (0: torch's, every core)",
    )
    parser.add_argument("--override", action="append", default=[], help="a training override for every run")
    parser.add_argument(
        "--separate-override", action="append", default=[], help="a training override for the separate runs only"
    )
    parser.add_argument("--out", default=None, help="where the run folders go (default: a temporary folder)")
