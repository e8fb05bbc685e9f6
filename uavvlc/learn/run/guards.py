"""What keeps a run from giving wrong results silently: signals honoured, non-finite weights caught.

- :class:`StopSignals`: the first SIGINT, SIGTERM or SIGUSR2 (SLURM's warning before a time limit)
  asks the run to stop at the next safe point
  (within one update: the updater checks between updates; a checkpoint is then written; in the
  final evaluation: at its next step); a second one exits at once (status ``128 + signal``).
- :func:`non_finite`: the names of the tensors holding NaN or infinity; the trainer checks its
  weights after every frame's updates and before every checkpoint, so that no checkpoint holds
  poisoned weights and ``last_good.pt`` is the last state whose weights were finite.
"""

from __future__ import annotations

import signal
from collections.abc import Iterable

import torch

# SIGUSR2: what submitit (hydra/launcher=slurm) receives from SLURM hydra.launcher.signal_delay_s
# before a job's time limit; stopping there leaves a checkpoint that resume= continues
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2)


class NonFiniteWeights(RuntimeError):
    """The networks' weights hold NaN or infinity (the step before broke them)."""


class StopSignals:
    """A context in which SIGINT/SIGTERM ask the run to stop (the first) or exit it (the second).

    Re-entrant: entered again inside itself (the trainer's loop inside ``uavvlc.train.train``) it
    keeps its handlers and what it received; the outermost exit restores the previous handlers.
    """

    def __init__(self):
        self.received: str | None = None
        self.signum: int | None = None
        self.second: str | None = None  # the signal that exited at once, if one did
        self.previous: dict = {}
        self.depth = 0

    def __enter__(self) -> StopSignals:
        if self.depth == 0:
            self.previous = {sig: signal.signal(sig, self._handle) for sig in SIGNALS}
        self.depth += 1
        return self

    def __exit__(self, *exc) -> None:
        self.depth = max(0, self.depth - 1)
        if self.depth == 0:
            self.restore()

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous, self.depth = {}, 0

    def _handle(self, signum, _frame) -> None:
        if self.received is not None:  # the second signal: no more waiting for a safe point
            self.second = signal.Signals(signum).name
            self.restore()
            raise SystemExit(128 + signum)
        self.received, self.signum = signal.Signals(signum).name, signum

    @property
    def stop_requested(self) -> bool:
        return self.received is not None


def non_finite(named: Iterable[tuple[str, torch.Tensor]]) -> list[str]:
    """The names of the tensors with a NaN or an infinity (one sync per tensor: once per frame)."""
    return [name for name, tensor in named if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())]
