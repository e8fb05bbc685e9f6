"""A run's evaluations computed in a worker process beside its training (``train.evaluation_worker``).

What a run evaluates does not change what it trains: the references of the final evaluation
([D14], [D17]: heuristic, ceiling, random) depend on its config only, and a periodic evaluation
(the ``eval/`` columns) on the actor's weights at its frame only. So a run hands them to one worker
process, which computes them on another core while the run trains:

- the references, from the start; the final evaluation collects them;
- each periodic evaluation, from the actor's weights the run sends at that frame
  (:meth:`EvaluationWorker.submit`); the run holds that frame's metrics row, and the rows after it,
  back until the numbers return (``uavvlc.learn.run.experiment``).

The worker builds the same envs from the same seeds and the same actor, and runs with the run's
torch threads, so its numbers are the inline ones, bit for bit on CPU (tested: ``metrics.csv`` and
``summary.json`` alike with and without it). It needs cores of its own for those threads: a run
whose threads and the worker's would outnumber its cores does not start it, and says so
(:func:`no_room`). It serves a waiting periodic evaluation first (the
run's rows wait on it), the references one policy at a time in between.

The worker is ``python -m uavvlc.learn.evaluation.worker``: a fresh interpreter (a ``multiprocessing``
child would re-run the caller's main script), its config and seed count pickled in its argument,
length-prefixed pickled messages on its stdin and stdout. It runs in its own session, so a Ctrl-C at
the terminal reaches the run only, which kills the worker as it ends; a worker whose run was
killed reads the end of its stdin and exits. When the run needs a result and the worker has failed,
died, or not yet begun (its start-up, about 7 s of imports here, longer than a short run), the run
says so in one line (but for the last, which is routine), kills it and computes the rest itself.
"""

from __future__ import annotations

import base64
import os
import pickle
import queue
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time

import torch

from uavvlc.learn.algorithms import make_actor
from uavvlc.learn.config import RunConfig, control_split
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.evaluation.episodes import EvaluationStopped, evaluate, evaluate_seeds
from uavvlc.learn.evaluation.references import reference_evaluation
from uavvlc.policies import REFERENCE_POLICIES

WORKER = [sys.executable, "-m", "uavvlc.learn.evaluation.worker"]  # its config is appended
POLL_S = 0.2  # how often a run waiting on the worker asks whether to stop
HEADER = struct.Struct(">Q")  # a message's length, before its pickle


def periodic_env(run: RunConfig, seeds: int):
    """The env of a run's periodic evaluations: ``eval_envs`` held-out scenarios per seed, from ``eval_seed``."""
    hp = run.train
    return make_env(run, seeds * hp.eval_envs, seed=hp.eval_seed if seeds == 1 else [hp.eval_seed] * seeds)


def periodic_evaluation(actor, env, run: RunConfig, seeds: int) -> list[dict[str, float]]:
    """A periodic evaluation of ``actor`` (``seeds`` stacked policies) on ``env``: one result per seed."""
    seed = run.train.eval_seed
    return [evaluate(actor, env, seed)] if seeds == 1 else evaluate_seeds(actor, env, seed, seeds)


def reference_env(run: RunConfig):
    """The env of a run's references: its final evaluation's ``final_eval_envs`` scenarios."""
    return make_env(run, run.train.final_eval_envs, seed=run.train.eval_seed)


def available_cores() -> int:
    """The cores this process may run on: its affinity (a SLURM allocation, a taskset), else the machine's."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def no_room(threads: int, cores: int) -> str | None:
    """Why a worker beside a run of ``threads`` torch threads on ``cores`` cores would only slow it
    down (None: it has room). The worker runs as many threads as the run (the same sums, the same
    numbers), and two processes whose threads outnumber the cores fight over them: a default
    ``train=quick`` run on 2 threads of this 2-core machine took several times longer with a
    worker on 2 threads beside it than without (docs/training.md)."""
    if 2 * threads <= cores:
        return None
    room = f"; train.threads={cores // 2} leaves it room" if cores >= 2 else ""
    return (
        f"the evaluation worker is not started: the run's {threads} torch threads and the worker's "
        f"{threads} would share {cores} cores{room}"
    )


def send(stream, message) -> None:
    payload = pickle.dumps(message)
    stream.write(HEADER.pack(len(payload)) + payload)
    stream.flush()


class Unfinished(Exception):
    """The worker cannot deliver (failed, died, not begun): the run computes what it owes itself."""


class EvaluationWorker:
    """The worker of a run of ``seeds`` seeds (started at once); a context manager that kills it on exit."""

    def __init__(self, run: RunConfig, seeds: int = 1, references: bool = True):
        # a few kB; the run's torch threads (train.threads=0 leaves them to torch, which a test
        # process may have set): the worker runs as many, so its sums are the run's; ``references``:
        # whether it computes them (not when the run has them from its cache)
        config = base64.b64encode(pickle.dumps((run, seeds, torch.get_num_threads(), references))).decode()
        self.errors = tempfile.TemporaryFile()  # its stderr: a file, so a chatty worker never blocks
        self.process = subprocess.Popen(
            [*WORKER, config],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.errors,
            start_new_session=True,
        )
        self.received = bytearray()
        self.begun = False
        self.references: dict | None = None
        self.policies: dict = {}  # key -> results, as they arrive
        self.unsent: list = []  # requests made before it began (it reads its stdin only then)
        self.failure: str | None = None  # why it cannot deliver, once it cannot

    # -- what the run calls ----------------------------------------------------------------------
    def submit(self, key, actor_state: dict) -> None:
        """A periodic evaluation of the actor with ``actor_state``, its results filed under ``key``
        (sent once the worker has begun: a full pipe to a worker still importing would block the run)."""
        self._pump(0.0)
        self.unsent.append(("policy", key, actor_state))
        if self.begun:
            self._send_unsent()

    def wait_until_begun(self, timeout: float) -> bool:
        """Whether the worker has begun within ``timeout`` seconds (its start-up done)."""
        deadline = time.monotonic() + timeout
        while not self.begun and self.failure is None and time.monotonic() < deadline:
            self._pump(min(POLL_S, max(0.0, deadline - time.monotonic())))
        return self.begun

    def policy(self, key, wait: bool, should_stop=None):
        """The results filed under ``key``; None if not yet there and not ``wait``. Raises
        :class:`Unfinished` when the worker cannot deliver, :class:`EvaluationStopped` when
        ``should_stop`` answers true while waiting."""
        return self._collect(lambda: self.policies.pop(key, None), wait, should_stop)

    def reference_results(self, should_stop=None) -> dict:
        """The references, waiting for them (see :meth:`policy`)."""
        return self._collect(lambda: self.references, True, should_stop)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        for stream in (self.process.stdin, self.process.stdout, self.errors):
            stream.close()

    def __enter__(self) -> EvaluationWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the pipe ------------------------------------------------------------------------------
    def _send_unsent(self) -> None:
        while self.unsent and self.failure is None:
            try:
                send(self.process.stdin, self.unsent.pop(0))
            except OSError:  # its stdin closed: it has exited; what it said last names why
                while self.failure is None:
                    self._pump(1.0)

    def _collect(self, found, wait: bool, should_stop):
        self._pump(0.0)
        while (result := found()) is None:
            if self.failure is not None:
                raise Unfinished(self.failure)
            if not wait:
                return None
            if not self.begun:  # a run shorter than the worker's start: not worth waiting for
                self._fail(None)
                raise Unfinished("not begun")
            if should_stop is not None and should_stop():
                raise EvaluationStopped("stopped while waiting for the evaluation worker")
            self._pump(POLL_S)
        return result

    def _pump(self, timeout: float) -> None:
        """Read what the worker sent within ``timeout`` seconds and file every whole message."""
        if self.failure is not None:
            return
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        if not ready:
            return
        chunk = os.read(self.process.stdout.fileno(), 1 << 20)
        if not chunk:
            self._fail(f"the evaluation worker exited (code {self.process.wait()}: {self._last_error()})")
            return
        self.received += chunk
        while len(self.received) >= HEADER.size:
            (size,) = HEADER.unpack_from(self.received)
            if len(self.received) < HEADER.size + size:
                break
            message = pickle.loads(self.received[HEADER.size : HEADER.size + size])
            del self.received[: HEADER.size + size]  # before filing it: filing may read on (a send that fails)
            self._file(message)

    def _file(self, message: tuple) -> None:
        kind, *body = message
        if kind == "begun":
            self.begun = True
            self._send_unsent()
        elif kind == "references":
            self.references = body[0]
        elif kind == "policy":
            self.policies[body[0]] = body[1]
        else:  # "error"
            self._fail(f"the evaluation worker failed: {body[0].strip().splitlines()[-1]}")

    def _last_error(self) -> str:
        self.errors.seek(0)
        lines = self.errors.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no message"

    def _fail(self, why: str | None) -> None:
        """From now on the run computes what it owes; ``why`` printed (None: routine, silent)."""
        self.failure = why or "not begun"
        if why is not None:
            print(f"{why}; the run computes the rest of its evaluations itself")
        if self.process.poll() is None:
            self.process.kill()


# -- the worker's side ------------------------------------------------------------------------------
def read_requests(stream, requests: queue.Queue) -> None:
    """Every request on ``stream`` into ``requests``, then None (its end: the run is gone or done)."""
    while header := stream.read(HEADER.size):
        requests.put(pickle.loads(stream.read(HEADER.unpack(header)[0])))
    requests.put(None)


def serve(run: RunConfig, seeds: int, requests: queue.Queue, out, references_owed: bool = True) -> None:
    """Send ``("begun",)``; then the references (a policy at a time; when ``references_owed``), and
    every periodic evaluation as it is asked for (those first), until the requests end."""
    split = control_split(run.control, run.scenario)
    references_env, env = reference_env(run), periodic_env(run, seeds)
    actor = make_actor(run, env, seeds=seeds)
    send(out, ("begun",))
    owed, references = list(REFERENCE_POLICIES) if references_owed else [], {}
    while True:
        try:
            request = requests.get(block=not owed)
        except queue.Empty:
            name = owed.pop(0)
            references[name] = reference_evaluation(name, references_env, split, run.train.eval_seed)
            if not owed:
                send(out, ("references", references))
            continue
        if request is None:
            return
        _, key, state = request
        actor.load_state_dict(state)
        send(out, ("policy", key, periodic_evaluation(actor, env, run, seeds)))


def main() -> None:
    signal.signal(signal.SIGUSR2, signal.SIG_IGN)  # SLURM's warning is the run's to act on
    run, seeds, threads, references_owed = pickle.loads(base64.b64decode(sys.argv[1]))
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # whatever else prints goes to stderr
    torch.set_num_threads(threads)  # the run's threads: the same sums, the same numbers
    requests: queue.Queue = queue.Queue()
    threading.Thread(target=read_requests, args=(sys.stdin.buffer, requests), daemon=True).start()
    try:
        serve(run, seeds, requests, out, references_owed)
    except Exception as err:  # noqa: BLE001 - any failure goes back to the run, which computes the rest
        send(out, ("error", f"{type(err).__name__}: {err}"))
        raise


if __name__ == "__main__":
    main()
