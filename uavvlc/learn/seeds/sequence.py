"""Several seeds in one process for a run that is not batched (``train.seeds > 1`` with a setting of
``uavvlc.learn.config.checks.not_batched``: an algorithm family whose networks do not carry the seed
dimension, demonstrations, a non-csv logger): the seeds' single runs one after another.

It writes what a batched run writes (:mod:`uavvlc.learn.seeds.folders`: one single run's folder per
seed, ``batch.json``), so sweeps, the report and the ladder read it alike, and each seed's numbers
are exactly its single run's; it is only as fast as separate runs, one at a time. A stop (a signal,
an error) ends the sequence: the seeds not begun have their folder's config and ``not_started.txt``
saying why (the report lists them *not started*), and the batch's summary names them.
"""

from __future__ import annotations

from pathlib import Path

from uavvlc.learn.config import RunConfig
from uavvlc.learn.records.run_folder import write_text_atomic
from uavvlc.learn.records.summary import NOT_STARTED, batch_summary
from uavvlc.learn.run.experiment import Experiment
from uavvlc.learn.run.members import SeedRun


class SeedSequence:
    """``S`` single runs in turn, each into its seed folder; :meth:`fit` returns the batch's summary."""

    def __init__(self, runs: list[RunConfig], outs: list[Path], stop_after_frames=None, run_files=None, signals=None):
        files = run_files or [{} for _ in runs]
        self.members = [
            SeedRun(run, Path(out), None, dict(own)) for run, out, own in zip(runs, outs, files, strict=True)
        ]
        self.stop_after_frames, self.signals = stop_after_frames, signals

    def fit(self) -> dict:
        summaries = []
        for member in self.members:
            experiment = Experiment(
                member.run, member.out, self.stop_after_frames, run_files=member.run_files, signals=self.signals
            )
            summaries.append(experiment.fit())
            if summaries[-1]["stopped_by"] or summaries[-1]["error"]:
                break
        ended = summaries[-1]
        why = ended["stopped_by"] or "an error"
        for member in self.members[len(summaries) :]:  # said in each seed's folder, and by the batch
            write_text_atomic(
                member.out / NOT_STARTED,
                f"seed {member.run.seed} was not started: the seeds run one after another and seed "
                f"{self.members[len(summaries) - 1].run.seed} was ended by {why}\n",
            )
        summary = batch_summary(summaries, [member.run.seed for member in self.members[: len(summaries)]])
        return summary | {"not_started": [member.run.seed for member in self.members[len(summaries) :]]}
