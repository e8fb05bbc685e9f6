"""How far a run's final evaluation [D14] has come: a bar over its steps (policies x decisions of
one episode, every held-out scenario stepped together) with tqdm's estimate of what is left, or
with ``progress=false`` one line at its start. It counts the steps through the evaluation's
``should_stop`` question, asked once before every step."""

from __future__ import annotations

from collections.abc import Callable

from uavvlc.learn.config import RunConfig


class FinalProgress:
    """The progress of evaluating ``policies`` policies (``label``) one whole episode each."""

    def __init__(self, run: RunConfig, label: str, policies: int):
        self.enabled, self.bar, self.short = run.progress, None, label.split(" (")[0]
        self.steps = policies * run.scenario.decisions_per_episode
        scenarios = run.train.final_eval_envs
        episode = f"one {run.scenario.frames_per_episode}-frame episode on each of {scenarios} held-out scenarios"
        self.label = f"final evaluation of {label}: {episode}"

    def __enter__(self) -> FinalProgress:
        print(f"{self.label} ({self.steps} steps)", flush=True)  # once; the bar's own label is short
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=self.steps, desc=self.short, unit="step", dynamic_ncols=True)
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()

    def ticking(self, should_stop: Callable[[], bool] | None) -> Callable[[], bool]:
        """``should_stop``, counting a step each time it is asked."""

        def ask() -> bool:
            if self.bar is not None:
                self.bar.update(1)
            return bool(should_stop and should_stop())

        return ask
