"""Train the UAVs: ``python -m uavvlc.train [algo=...] [train=quick|standard|paper] [key=value ...]``.

The Hydra entry point over ``conf/``: it composes the run config, builds a
:class:`uavvlc.learn.run.experiment.Experiment` in Hydra's run folder, fits it and prints the
summary line. Everything it runs lives in :mod:`uavvlc.learn`.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from uavvlc.config import ConfigError
from uavvlc.learn.algorithms import NonFiniteLoss
from uavvlc.learn.compose import checkpoint_run_config, register_configs, resume_config, to_run_config
from uavvlc.learn.config import CONF_DIR, RunConfig, check_device, not_batched
from uavvlc.learn.records import checkpoint
from uavvlc.learn.records.checkpoint import CheckpointError
from uavvlc.learn.records.claim import FolderInUse, claimed, release
from uavvlc.learn.records.dashboard import check_logger_available
from uavvlc.learn.records.run_folder import (
    RecordWriteError,
    backed_up_run_files,
    backup_run_files,
    check_run_folder,
    discard_failed_start,
    read_run_files,
    restore_run_files,
    write_text_atomic,
)
from uavvlc.learn.records.summary import POLICIES_LEGEND, summary_line
from uavvlc.learn.run.experiment import Experiment
from uavvlc.learn.run.guards import NonFiniteWeights, StopSignals
from uavvlc.learn.seeds.folders import batch_runs, seed_folders, seed_run_files, seed_runs, write_seed_folders
from uavvlc.learn.seeds.sequence import SeedSequence

register_configs()
# submitit's warnings about a cluster without accounting (every job poll) are noise: see
# conf/hydra/launcher/slurm.yaml; a user's own SUBMITIT_LOG_LEVEL wins
os.environ.setdefault("SUBMITIT_LOG_LEVEL", "ERROR")
# what a single run reports as one line (exit status 1) rather than a traceback: bad input, NaN
ONE_LINE_ERRORS = (ConfigError, CheckpointError, NonFiniteLoss, NonFiniteWeights, RecordWriteError)


def train(
    cfg: DictConfig | RunConfig,
    output_dir: str | Path,
    stop_after_frames: int | None = None,
    overrides: list[str] | None = None,
    hydra_dir: str | Path | None = None,
) -> dict:
    """Run one training job into ``output_dir``; returns its summary (also written as summary.json).

    With ``resume=PATH`` the run continues under its checkpoint's config: ``overrides`` (the
    command line's) may change only what cannot change its numbers (``RESUME_ALLOWED``). A folder
    that holds a run is refused unless this run resumes it from one of its checkpoints. Nothing is
    written into the run folder before the config is valid and the checkpoint has loaded and
    matched; a failure until then puts the run's Hydra metadata back (``hydra_dir``: the run's
    ``.hydra`` folder, kept in its checkpoints and in ``.hydra/original/``, see
    :mod:`uavvlc.learn.records.run_folder`).
    ``stop_after_frames`` acts like a SIGTERM after that many frames (for tests of resume).
    """
    out = Path(output_dir)
    # from the start: a signal while the run is set up stops it at its first safe point (with a
    # checkpoint and a summary) instead of killing it with half its files written
    with StopSignals() as signals, claimed(out) as claim:
        try:
            experiment = prepared_experiment(cfg, out, stop_after_frames, overrides, hydra_dir, signals, claim)
        except BaseException:
            restore_run_files(hydra_dir, backed_up_run_files(hydra_dir))  # Hydra rewrote them for this attempt
            raise
        backup_run_files(hydra_dir)  # the run starts: its own copy, for a failed attempt to put back
        out.mkdir(parents=True, exist_ok=True)
        if len(experiment.members) > 1:  # every seed's run folder, each a single run's
            write_seed_folders(out, experiment.members)
        else:  # the resolved config, also outside Hydra (whole or not at all: the report reads it)
            write_text_atomic(out / "config.yaml", OmegaConf.to_yaml(OmegaConf.structured(experiment.run)))
        return experiment.fit()


def prepared_experiment(cfg, out: Path, stop_after_frames, overrides, hydra_dir, signals, claim) -> Experiment:
    """The checked run (a resume's: its checkpoint loaded and matched), before anything is written
    but the folder's claim (``claim()``: held by this process from then on, already when Hydra's
    callback took it; a run started into the folder together with this one is refused)."""
    run = to_run_config(cfg)
    check_run_folder(out, run.resume)  # before the claim: a refused folder gains no claim file
    claim()
    check_run_folder(out, run.resume)  # again, held: nothing can have started in it since
    if run.train.seeds > 1:
        return prepared_batch(run, out, stop_after_frames, hydra_dir, signals)
    saved = None
    if run.resume:
        saved = load_resume(run.resume)
        # Hydra rewrote them for this attempt: the run's own, from the checkpoint (or the run's copy)
        restore_run_files(hydra_dir, saved.get("run_files") or backed_up_run_files(hydra_dir))
        run = resume_config(checkpoint_run_config(saved, f"resume: {run.resume}"), run, overrides)
    check_logger_available(run.logger.dashboards())
    # whether this machine has the device: here, not in validate_run (checkpoints are read elsewhere too)
    check_device("train.device", run.train.device)
    files = read_run_files(hydra_dir)
    experiment = Experiment(run, out, stop_after_frames=stop_after_frames, run_files=files, signals=signals)
    if saved is not None:
        try:
            experiment.load_state_dict(saved)
        except CheckpointError as err:
            raise CheckpointError(f"resume: {run.resume}: {err}") from None
    return experiment


def prepared_batch(run: RunConfig, out: Path, stop_after_frames, hydra_dir, signals) -> Experiment | SeedSequence:
    """A run of several seeds (``train.seeds > 1``), checked (its seed folders too) before anything
    is written: batched, or its seeds one after another where it is not batched (``not_batched``)."""
    check_logger_available(run.logger.dashboards())
    check_device("train.device", run.train.device)
    runs = seed_runs(run)
    folders = seed_folders(out, runs)
    files = read_run_files(hydra_dir)
    own_files = [seed_run_files(files, single.seed) for single in runs]
    kind = SeedSequence if not_batched(run) else Experiment.of_seeds
    return kind(runs, folders, stop_after_frames=stop_after_frames, run_files=own_files, signals=signals)


def load_resume(path: str) -> dict:
    try:
        return checkpoint.load(path)
    except CheckpointError as err:
        raise CheckpointError(f"resume: {err}") from None


def write_error_files(output_dir: Path, lines: list[str]) -> str:
    """``error.txt`` (``lines``: the traceback's) in the run folder and a batched run's seed folders;
    where it went (or why it could not be written)."""
    text = "".join(lines)
    try:
        (output_dir / "error.txt").write_text(text)
        for folder in batch_runs(output_dir) or []:  # a batched run's seeds failed with it
            if folder.is_dir():
                (folder / "error.txt").write_text(text)
    except OSError as err:
        return f"not written: {RecordWriteError.of(output_dir / 'error.txt', err)}"
    return str(output_dir / "error.txt")


@hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    """One run; returns its steady-state evaluation reward ([D14]), the objective a Hydra sweeper
    (``+experiment=tuning``, Optuna) maximizes (``train.seeds > 1``: its mean over the seeds); None
    when the run failed or stopped early."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    hydra_dir = output_dir / hydra_cfg.output_subdir if hydra_cfg.output_subdir else None
    single = hydra_cfg.mode != RunMode.MULTIRUN
    try:
        summary = train(cfg, output_dir, overrides=list(hydra_cfg.overrides.task), hydra_dir=hydra_dir)
    except BaseException as err:
        return job_failed(
            err, output_dir, hydra_dir, f"{hydra_cfg.job.name}.log", None if single else hydra_cfg.job.num
        )
    finally:
        release(output_dir)  # the Hydra callback's claim: nothing of this run writes into the folder after
    job = None if single else f"job {hydra_cfg.job.num} ({hydra_cfg.job.override_dirname or 'no overrides'})"
    return job_done(summary, output_dir, job)


def job_failed(err: BaseException, output_dir: Path, hydra_dir: Path | None, log_name: str, job: int | None):
    """A run that ``err`` ended: the process exits saying why (one line), or, for a sweep's job
    (``job``: its number), the failure is recorded in ``error.txt`` and the sweep goes on (None)."""
    import traceback

    if isinstance(err, SystemExit):  # a second signal: out at once (summary.json says so once the run began)
        if job is None:
            discard_failed_start(output_dir, hydra_dir, log_name)
        raise err
    if isinstance(err, FolderInUse):  # another process's folder: nothing written into it, a sweep ends too
        raise SystemExit(str(err)) from None
    if not isinstance(err, Exception):
        raise err
    if job is None and isinstance(err, ONE_LINE_ERRORS):
        # a start that failed before writing anything leaves nothing new, not even Hydra's files
        discard_failed_start(output_dir, hydra_dir, log_name)
        raise SystemExit(str(err)) from None
    # anything else is a bug: its traceback in error.txt (the report marks the job failed); in
    # a sweep, one failed job must not stop or corrupt the others: recorded, the others go on
    where = write_error_files(output_dir, traceback.format_exception(err))
    if job is None:
        raise SystemExit(f"{type(err).__name__}: {checkpoint.one_line(err)} (the traceback: {where})") from None
    print(f"job {job} failed; traceback in {where}")
    return None


def job_done(summary: dict, output_dir: Path | None = None, job: str | None = None) -> float | None:
    """Print a finished run's summary line (every seed's, a sweep's ``job`` named on each), what its
    four policies are and its run folder; the sweeper's objective (None: stopped early)."""
    prefix = f"{job}: " if job else ""
    if "runs" in summary:  # a batched run (train.seeds): every seed's line
        for seed, run in zip(summary["seeds"], summary["runs"], strict=True):
            print(f"{prefix}seed {seed}: {summary_line(run)}")
        for seed in summary.get("not_started", []):  # seeds run one after another, the sequence ended
            print(f"{prefix}seed {seed}: not started (its folder says why)")
    else:
        print(prefix + summary_line(summary))
    if summary["final_eval"] is not None and job is None:
        print(POLICIES_LEGEND)
    if output_dir is not None:
        print(f"{prefix}run folder: {output_dir}")
    stopped_by_signal = summary["stopped_by"] in signal.Signals.__members__
    # 128 + N after signal N, so that a shell, or Hydra's basic launcher, runs nothing more; a job
    # under submitit (its own process) returns instead: submitit needs the job's result to finish
    if stopped_by_signal and "SUBMITIT_FOLDER" not in os.environ:
        raise SystemExit(128 + signal.Signals[summary["stopped_by"]].value)
    return summary["final_eval"]["steady_reward"] if summary["final_eval"] else None


if __name__ == "__main__":
    main()
