"""A run's references computed in a worker process beside its training (``train.reference_worker``).

The heuristic, ceiling and random references of the final evaluation [D14, D17] depend on the run's
config only (its scenario, control split and held-out scenarios), never on what it learns. So a run
starts one worker process when it starts, which computes them on another core while the run trains,
and the run collects them at its final evaluation. The worker builds the same env from the same
seed with the run's torch threads, so its numbers are the inline ones, bit for bit on CPU (tested).

The worker is ``python -m uavvlc.learn.reference_worker``, a fresh interpreter (not a
``multiprocessing`` child, which would re-run the caller's main script): the run's config goes in
as its argument, pickled; it sends one byte when it begins computing (its imports done, about 7 s
here), then the pickled numbers, on its stdout. When the run needs the references:

- the worker has begun: the run waits for its numbers (they are at most one computation away);
- it has not (a run shorter than the worker's start): the run kills it and computes them itself;
- it failed: the run says so in one line and computes them itself.

It runs in its own session, so a Ctrl-C at the terminal reaches the run only, which kills the
worker when it ends; a worker left by a killed run finishes, finds no reader and exits.
"""

from __future__ import annotations

import base64
import os
import pickle
import select
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable

import torch

from uavvlc.learn.config import RunConfig, control_split
from uavvlc.learn.envs import make_env
from uavvlc.learn.evaluation import EvaluationStopped
from uavvlc.learn.references import reference_evaluations

WORKER = [sys.executable, "-m", "uavvlc.learn.reference_worker"]  # the config is appended
BEGUN = b"\x01"  # the worker's first byte: imports done, computing
POLL_S = 0.2  # how often a run waiting for the worker asks whether to stop


def run_references(run: RunConfig, should_stop: Callable[[], bool] | None = None) -> dict[str, dict[str, float]]:
    """The references of ``run``'s final evaluation: ``final_eval_envs`` held-out scenarios from ``eval_seed``."""
    hp = run.train
    env = make_env(run, hp.final_eval_envs, seed=hp.eval_seed)
    return reference_evaluations(env, control_split(run.control, run.scenario), hp.eval_seed, should_stop)


class ReferenceWorker:
    """The worker computing ``run``'s references (started at once); a context manager that kills it on exit."""

    def __init__(self, run: RunConfig):
        self.errors = tempfile.TemporaryFile()  # its stderr: a file, so a chatty worker never blocks
        config = base64.b64encode(pickle.dumps(run)).decode()  # a few kB
        self.process = subprocess.Popen(
            [*WORKER, config],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self.errors,
            start_new_session=True,
        )
        self.received = bytearray()
        self.ended = False  # its stdout reached its end

    def _read(self, timeout: float) -> None:
        """What the worker sent within ``timeout`` seconds (to ``received``; ``ended`` at its end)."""
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        if ready:
            chunk = os.read(self.process.stdout.fileno(), 1 << 16)
            self.received += chunk
            self.ended = not chunk

    def begun(self, timeout: float = 0.0) -> bool:
        """Whether the worker has begun computing (waiting up to ``timeout`` seconds for it)."""
        if not self.received and not self.ended:
            self._read(timeout)
        return bool(self.received) or self.ended

    def result(self, should_stop: Callable[[], bool] | None = None) -> dict | None:
        """The worker's references; None if it had not begun (then killed) or failed (with a note).
        ``should_stop``, asked while waiting, raises :class:`EvaluationStopped` when it answers true."""
        if not self.begun():
            self.close()
            return None
        while not self.ended:
            if should_stop is not None and should_stop():
                raise EvaluationStopped("stopped while waiting for the references")
            self._read(POLL_S)
        if self.process.wait() == 0 and self.received.startswith(BEGUN):
            return pickle.loads(self.received[len(BEGUN) :])
        self.errors.seek(0)
        lines = self.errors.read().decode(errors="replace").strip().splitlines() or ["no message"]
        print(f"the reference worker failed (exit {self.process.returncode}: {lines[-1]}); computing them here")
        return None

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self.process.stdout.close()
        self.errors.close()

    def __enter__(self) -> ReferenceWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main() -> None:
    """The worker: a pickled :class:`RunConfig` (base64) as its argument, its references on stdout."""
    signal.signal(signal.SIGUSR2, signal.SIG_IGN)  # SLURM's warning is the run's to act on
    run = pickle.loads(base64.b64decode(sys.argv[1]))
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # whatever else prints goes to stderr
    if run.train.threads:
        torch.set_num_threads(run.train.threads)  # the run's threads: the same sums, the same numbers
    out.write(BEGUN)
    out.flush()
    out.write(pickle.dumps(run_references(run)))
    out.close()


if __name__ == "__main__":
    main()
