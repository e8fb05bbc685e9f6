"""A sweep folder made from one real tiny run, to try ``uavvlc.report`` on real file formats.

    .venv/bin/python scripts/fake_sweep.py /tmp/fake_sweep [--experiment motion] [--seeds 3] [--run RUN]
    .venv/bin/python -m uavvlc.report /tmp/fake_sweep

Trains one tiny run (about 10 s on 2 cores; or takes ``--run``, an existing run folder), then
copies it once per variant and seed of the experiment, as a Hydra multirun would lay them out
(``N_key=value,...`` folders with ``.hydra/overrides.yaml``, and ``multirun.yaml``), with the
variant's value written into ``config.yaml`` and the reward curves and evaluations shifted by a
known offset per variant (0.05 per variant index, 0.01 per seed). The last job fails
(``error.txt``, no ``summary.json``) and one more folder is left empty (a job that never
started). The numbers are made up: this checks the reader, not the science.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from uavvlc.report.experiments import EXPERIMENTS, sweep_params, typed

ONE_FACTOR = sorted(name for name, exp in EXPERIMENTS.items() if len(exp.factors) == 1)

TINY = [
    "train.total_decisions=320",
    "train.num_envs=4",
    "train.init_random_decisions=80",
    "train.eval_every_decisions=160",
    "train.eval_envs=2",
    "train.final_eval_envs=2",
    "scenario.frames_per_episode=5",
    "progress=false",
]


def tiny_run(folder: Path) -> Path:
    cmd = [sys.executable, "-m", "uavvlc.train", *TINY, f"hydra.run.dir={folder}"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return folder


def _set(cfg: dict, dotted: str, value) -> None:
    node = cfg
    *parents, last = dotted.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value


def _text(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def make_sweep(out: Path, base: Path, experiment: str, seeds: int) -> Path:
    """Jobs for each value the experiment's sweep (conf/experiment/) runs, ``seeds`` each."""
    key = EXPERIMENTS[experiment].override_keys[0]
    values = [typed(v) for v in sweep_params(experiment)[key]]
    out.mkdir(parents=True, exist_ok=True)
    num = 0
    for index, value in enumerate(values):
        for seed in range(seeds):
            overrides = [f"{key}={_text(value)}", f"seed={seed}", f"+experiment={experiment}"]
            job = out / f"{num}_{','.join(sorted(overrides))}"
            num += 1
            if job.exists():
                shutil.rmtree(job)
            shutil.copytree(base, job)
            (job / ".hydra").mkdir(exist_ok=True)
            (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
            cfg = yaml.safe_load((job / "config.yaml").read_text())
            _set(cfg, "algo.name" if key == "algo" else key, value)
            cfg["seed"], cfg["experiment"] = seed, experiment
            (job / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
            shift = 0.05 * index + 0.01 * seed
            _shift_metrics(job / "metrics.csv", shift)
            summary = json.loads((job / "summary.json").read_text())
            for block in ("final_eval",):
                if summary.get(block):
                    summary[block]["reward"] += shift
            summary["last_frames_reward"] += shift
            (job / "summary.json").write_text(json.dumps(summary, indent=2))
    (job / "summary.json").unlink()  # the last job failed
    (job / "error.txt").write_text("Traceback (most recent call last):\nRuntimeError: made-up failure\n")
    (out / f"{num}_{key}={_text(values[-1])},seed={seeds},+experiment={experiment}").mkdir(exist_ok=True)
    plan = {
        "hydra": {
            "sweeper": {"params": {key: ",".join(_text(v) for v in values), "seed": ",".join(map(str, range(seeds)))}},
            "overrides": {"task": [f"+experiment={experiment}"]},
        },
        "experiment": experiment,
    }
    (out / "multirun.yaml").write_text(yaml.safe_dump(plan))
    return out


def _shift_metrics(path: Path, shift: float) -> None:
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    columns = list(rows[0])
    for row in rows:
        for name in ("train/reward", "eval/reward"):
            if row.get(name):
                row[name] = str(float(row[name]) + shift)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--experiment", default="motion", choices=ONE_FACTOR)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--run", type=Path, default=None, help="an existing run folder to copy")
    args = parser.parse_args()
    base = args.run or tiny_run(args.out.parent / f"{args.out.name}_base_run")
    print(make_sweep(args.out, base, args.experiment, args.seeds))


if __name__ == "__main__":
    main()
