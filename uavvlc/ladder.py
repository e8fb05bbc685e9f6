"""The learning ladder [D16]: ``python -m uavvlc.ladder [rungs=L1,L2] [seeds=3] [training overrides ...]``.

Trains one configuration (any ``python -m uavvlc.train`` override: ``algo=``, ``train=``,
``control.motion=``, ``hydra/launcher=slurm``, ...) on the chosen rungs (``conf/scenario/L*.yaml``)
and seeds, then writes ``ladder.md`` and ``ladder.csv`` into the sweep folder
(:mod:`uavvlc.report.ladder`): per rung and seed the learned policy beside the ceiling, the
heuristic at its best coverage margin on that rung and random, and the closures from the ceiling
and from random, with 95% intervals over seeds. The ladder's own keys are ``conf/ladder.yaml``'s.

The training is one Hydra multirun (``python -m uavvlc.train -m +experiment=ladder scenario=...
seed=...``), so its launchers (joblib here, SLURM on a cluster) run the jobs; every rung's config
is composed and checked first, and the heuristic's margin scan is computed once per rung and
evaluation setting and cached (``cache_dir``), on the scenario and held-out scenarios the jobs run.
``report=DIR`` rewrites the tables of a ladder sweep from what is there (for example after SLURM
jobs finished, or a part was rerun).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR, RunConfig, not_batched
from uavvlc.learn.evaluation.references import heuristic_margin_scan
from uavvlc.report.ladder import rung_of, write_tables
from uavvlc.report.sweep import find_job_folders, load_job

LADDER_CONFIG = CONF_DIR / "ladder.yaml"


def parse(argv: list[str]) -> tuple[dict, list[str]]:
    """The ladder's own ``key=value`` items (``conf/ladder.yaml``'s keys) and the training overrides."""
    cfg = OmegaConf.to_container(OmegaConf.load(LADDER_CONFIG))
    overrides = []
    for item in argv:
        key, sep, value = item.partition("=")
        if sep and key in cfg:
            cfg[key] = OmegaConf.to_container(OmegaConf.from_dotlist([f"v={value}"]))["v"]
        else:
            overrides.append(item)
    if isinstance(cfg["rungs"], str):  # rungs=L1,L2 (Hydra's sweep spelling) or rungs=L1
        cfg["rungs"] = [name.strip() for name in cfg["rungs"].split(",") if name.strip()]
    if isinstance(cfg["rungs"], list):
        cfg["rungs"] = [str(name) for name in cfg["rungs"]]
    for key in ("cache_dir", "report"):  # a folder named 5
        if isinstance(cfg[key], int | float) and not isinstance(cfg[key], bool):
            cfg[key] = str(cfg[key])
    return check(cfg, overrides), overrides


def rung_names() -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / "scenario").glob("L*.yaml"))


def check(cfg: dict, overrides: list[str]) -> dict:
    problems = []
    rungs = cfg["rungs"]
    if not isinstance(rungs, list) or not rungs or any(r not in rung_names() for r in rungs):
        problems.append(f"rungs={rungs!r}: allowed a non-empty list of {rung_names()} (rungs=L1,L2)")
    margins = cfg["heuristic_margins"]
    if not isinstance(margins, list) or not margins or not all(_is_number(m) and 0 <= m < math.inf for m in margins):
        problems.append(f"heuristic_margins={margins!r}: allowed a non-empty list of numbers >= 0 (m), e.g. [0,5]")
    for key in ("cache_dir", "report"):
        if not (isinstance(cfg[key], str) and cfg[key]) and not (key == "report" and cfg[key] is None):
            problems.append(f"{key}={cfg[key]!r}: allowed a folder's path" + (" or null" if key == "report" else ""))
    for key in ("seeds", "first_seed"):
        low = 1 if key == "seeds" else 0
        if not isinstance(cfg[key], int) or isinstance(cfg[key], bool) or cfg[key] < low:
            problems.append(f"{key}={cfg[key]!r}: allowed an integer >= {low}")
    if not (isinstance(cfg["sound_closure"], int | float) and 0 < cfg["sound_closure"] <= 1):
        problems.append(f"sound_closure={cfg['sound_closure']!r}: allowed a number in (0, 1]")
    if not (isinstance(cfg["min_gap"], int | float) and not isinstance(cfg["min_gap"], bool) and cfg["min_gap"] >= 0):
        problems.append(f"min_gap={cfg['min_gap']!r}: allowed a number >= 0")
    fixed = [
        o for o in overrides if o.split("=", 1)[0].lstrip("+~") in ("scenario", "seed", "experiment", "train.seeds")
    ]
    if fixed:
        problems.append(
            f"{fixed}: the ladder sets scenario=, seed=, train.seeds= and experiment= itself (use rungs=, seeds=)"
        )
    if problems:
        raise ConfigError("invalid ladder arguments:\n  " + "\n  ".join(problems))
    return cfg


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def compose_runs(rungs: list[str], overrides: list[str]) -> dict[str, RunConfig]:
    """Each rung's run config as the sweep will compose it, checked before any work starts."""
    from hydra import compose, initialize_config_dir

    register_configs()
    run_overrides = [o for o in overrides if not o.lstrip("+~").startswith("hydra")]
    runs = {}
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        for rung in rungs:
            try:
                cfg = compose("config", overrides=["+experiment=ladder", f"scenario={rung}", *run_overrides])
            except Exception as err:  # Hydra's message names the override
                raise ConfigError(f"ladder: {err}") from None
            runs[rung] = to_run_config(cfg)
    return runs


def margin_scan(run: RunConfig, margins: list[float], cache_dir: Path) -> dict[float, dict]:
    """The heuristic's margin scan on the run's scenario and held-out scenarios, from the cache if there."""
    hp = run.train
    key = {"scenario": run.scenario.to_dict(), "margins": margins, "seed": hp.eval_seed, "envs": hp.final_eval_envs}
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    path = cache_dir / f"margin_scan_{digest}.json"
    if path.is_file():
        return {float(m): block for m, block in json.loads(path.read_text())["scan"].items()}
    scan = heuristic_margin_scan(run.scenario, margins, hp.eval_seed, hp.final_eval_envs, device=hp.device)
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps({"key": key, "scan": {str(m): block for m, block in scan.items()}}, indent=1))
    tmp.replace(path)
    return scan


def sweep_dir(overrides: list[str]) -> tuple[Path, list[str]]:
    """The sweep folder (``hydra.sweep.dir=`` if given), and the overrides that set it."""
    given = [o for o in overrides if o.startswith("hydra.sweep.dir=")]
    if given:
        return Path(given[-1].split("=", 1)[1]), overrides
    folder = Path("multirun") / "ladder" / time.strftime("%Y-%m-%d_%H-%M-%S")
    return folder, [*overrides, f"hydra.sweep.dir={folder}"]


def seed_overrides(cfg: dict, runs: dict[str, RunConfig]) -> list[str]:
    """One job per rung training its seeds in one process (``train.seeds``: one run folder per
    seed), or one job per seed where the configuration is not batched (``not_batched``)."""
    first, count = cfg["first_seed"], cfg["seeds"]
    if any(not_batched(run) for run in runs.values()):
        return [f"seed={','.join(str(first + k) for k in range(count))}"]
    return [f"seed={first}", f"train.seeds={count}"]


def launch(cfg: dict, overrides: list[str], runs: dict[str, RunConfig]) -> int:
    """The multirun over rungs and seeds; its exit status (1 when a job failed)."""
    command = [sys.executable, "-m", "uavvlc.train", "-m", "+experiment=ladder"]
    command += [f"scenario={','.join(cfg['rungs'])}", *seed_overrides(cfg, runs), *overrides]
    print("+", shlex.join(command[1:]), flush=True)
    return subprocess.run(command, check=False).returncode


def job_scans(folder: Path, margins: list[float], cache_dir: Path) -> dict[str, dict[float, dict]]:
    """Each rung's margin scan, on the scenario and held-out scenarios its jobs ran (their config.yaml)."""
    scans: dict[str, dict[float, dict]] = {}
    for job in (load_job(path) for path in find_job_folders(folder)):
        rung = rung_of(job)
        if rung is None or rung in scans or not isinstance(job.config, dict):
            continue
        try:
            run = to_run_config(job.config)
        except ConfigError as err:
            print(f"{job.path}: config.yaml not readable as a run config ({err}); left out")
            continue
        scans[rung] = margin_scan(run, margins, cache_dir)
    return scans


def usage() -> str:
    """``--help``: what the ladder does, its own keys (conf/ladder.yaml, with their comments) and examples."""
    return (
        "python -m uavvlc.ladder [rungs=L1,L2] [seeds=3] [any python -m uavvlc.train override ...]\n\n"
        "Trains one configuration on the learning ladder's rungs [D16] (conf/scenario/L*.yaml) and seeds,\n"
        "then writes ladder.md and ladder.csv into the sweep folder: per rung and seed the learned policy\n"
        "beside the ceiling, the heuristic at its best coverage margin and random, with 95% intervals.\n\n"
        "Its own keys (conf/ladder.yaml); every other key=value goes to the training runs:\n\n"
        + LADDER_CONFIG.read_text()
        + "\nExamples:\n"
        "  python -m uavvlc.ladder rungs=L1 seeds=3 train=smoke      a try in a minute\n"
        "  python -m uavvlc.ladder rungs=L1,L2 seeds=3 train=standard algo=mappo\n"
        "  python -m uavvlc.ladder report=multirun/<date>/<time>     the tables again, no training\n"
        "Training's keys: python -m uavvlc.train --help, docs/keys.md; the ladder: docs/usage.md.\n"
    )


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "-h" in argv or "--help" in argv:
        print(usage(), end="")
        return 0
    command = shlex.join(["python", "-m", "uavvlc.ladder", *argv])
    try:
        cfg, overrides = parse(argv)
        runs = {} if cfg["report"] else compose_runs(cfg["rungs"], overrides)
        for run in runs.values():  # every rung composed and checked, its scan cached, before any training
            margin_scan(run, cfg["heuristic_margins"], Path(cfg["cache_dir"]))
    except ConfigError as err:
        raise SystemExit(str(err)) from None
    status = 0
    if cfg["report"]:
        folder = Path(cfg["report"])
        if not folder.is_dir():
            raise SystemExit(f"report={folder}: no such ladder sweep folder")
    else:
        folder, overrides = sweep_dir(overrides)
        status = launch(cfg, overrides, runs)
        if not folder.is_dir():
            raise SystemExit(f"the ladder's sweep wrote nothing into {folder} (exit status {status})")
    scans = job_scans(folder, cfg["heuristic_margins"], Path(cfg["cache_dir"]))
    rows = write_tables(folder, scans, command, cfg["sound_closure"], cfg["min_gap"])
    print((folder / "ladder.md").read_text())
    print(f"written: {folder / 'ladder.md'}, {folder / 'ladder.csv'} ({len(rows)} runs)")
    return status


if __name__ == "__main__":
    sys.exit(main())
