"""What keeps a run from giving wrong results silently: signals honoured, non-finite weights caught.

- :class:`StopSignals`: the first SIGINT, SIGTERM or SIGUSR2 (SLURM's warning before a time limit)
  asks the run to stop at the next safe point
  (within one update: the updater checks between updates; a checkpoint is then written); a
  second one exits at once (status ``128 + signal``).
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
    """A context in which SIGINT/SIGTERM ask the run to stop (the first) or exit it (the second)."""

    def __init__(self):
        self.received: str | None = None
        self.signum: int | None = None
        self.previous: dict = {}

    def __enter__(self) -> StopSignals:
        self.previous = {sig: signal.signal(sig, self._handle) for sig in SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, _frame) -> None:
        if self.received is not None:  # the second signal: no more waiting for a safe point
            self.__exit__()
            raise SystemExit(128 + signum)
        self.received, self.signum = signal.Signals(signum).name, signum

    @property
    def stop_requested(self) -> bool:
        return self.received is not None


def non_finite(named: Iterable[tuple[str, torch.Tensor]]) -> list[str]:
    """The names of the tensors with a NaN or an infinity (one sync per tensor: once per frame)."""
    return [name for name, tensor in named if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())]
