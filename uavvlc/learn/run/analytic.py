"""The analytic-gradient loop (SPEC 8c; the SHAC family): it collects and learns in one pass.

Its collector (:class:`WindowCollector`) steps the differentiable env with the actor in the
graph, one frame per iteration as TorchRL's ``Collector`` hands them (the loop's rows, evaluations
and checkpoints stay the others'), and keeps the window's frames with their graph. Windows end
at frames that are multiples of ``algo.window_frames`` (so they end where episodes do); there the
loop steps the actor once on the window's return (its backward through every step of the window),
computes the critic's TD(lambda) targets on the window's detached transitions, regresses the critic
``algo.critic_iterations`` passes of ``algo.critic_minibatches`` minibatches, moves the target
critic once, and detaches the carried state: the next window starts there, outside any graph.

A checkpoint holds no window's graph: a run resumed from a checkpoint written within a window
starts its next window there (shorter, up to the next multiple of ``algo.window_frames``); from one
written where a window ends, it continues as if uninterrupted.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from uavvlc.learn.run.loop import TrainingLoop, merged_outputs
from uavvlc.learn.run.update import Updater


class WindowCollector:
    """Frames ``[B, K]`` of the env stepped by ``policy`` within autograd's graph, one per iteration.

    The yielded frames are detached copies (the loop's rows read them); the frames with their graph
    are kept until :meth:`window_done`, which also detaches the carried state.
    """

    def __init__(self, env, policy, frames: int, decisions_per_frame: int, postproc):
        self.env, self.policy, self.frames, self.postproc = env, policy, frames, postproc
        self.decisions_per_frame = decisions_per_frame
        self.carrier = env.reset()
        self.window_frames: list[TensorDictBase] = []

    def __iter__(self):
        for _ in range(self.frames):
            with torch.enable_grad():
                frame = self.roll()
            self.window_frames.append(frame)
            yield self.postproc(frame.detach())

    def roll(self) -> TensorDictBase:
        """One frame from the carried state (TorchRL's ``step_and_maybe_reset`` at each decision)."""
        td, steps = self.carrier, []
        for _ in range(self.decisions_per_frame):
            step, td = self.env.step_and_maybe_reset(self.policy(td))
            steps.append(step)
        self.carrier = td
        return torch.stack(steps, dim=1)

    def window(self) -> TensorDictBase:
        """The window's frames ``[B, frames K]``, in the graph."""
        return self.postproc(torch.cat(self.window_frames, dim=1))

    def window_done(self) -> None:
        self.window_frames = []
        self.carrier = self.carrier.detach()

    def update_policy_weights_(self) -> None:
        """The policy is the actor itself: nothing to copy (TorchRL's ``Collector`` API)."""

    def shutdown(self) -> None:
        self.window_frames = []


class AnalyticLoop(TrainingLoop):
    """A window's actor step, then its critic's passes; see the module docstring."""

    def __init__(self, algorithm, env):
        super().__init__(algorithm, env)
        actor_stage, critic_stage = algorithm.update_stages()
        common = {"actor": algorithm.actor, "seeds": algorithm.seeds, "names": algorithm.seed_values}
        self.updater = Updater([actor_stage], None, device=env.device, **common)  # its updates: the windows
        self.critic_updater = Updater([critic_stage], None, device=env.device, **common)
        self.target = algorithm.target_update()
        self.collector: WindowCollector | None = None

    @property
    def random_decisions(self) -> int:
        return 0

    def make_collector(self, policy, frames_per_batch: int, total_frames: int, init_random_frames: int, postproc):
        frames = total_frames // frames_per_batch
        self.collector = WindowCollector(self.env, policy, frames, self.run.scenario.decisions_per_frame, postproc)
        return self.collector

    def store(self, data: TensorDictBase) -> None:
        return None  # the collector keeps the window, with its graph

    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        window = self.run.algo.window(self.run.scenario.frames_per_episode)
        return 1 if progress.frame % window == 0 else None

    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """The window's actor step, then the critic's passes over its transitions."""
        algo, collector = self.run.algo, self.collector
        window = collector.window()
        last = self.updater.update(window)
        data = self.algorithm.process_batch(window.detach()).reshape(-1)
        collector.window_done()
        for _ in range(algo.critic_iterations):
            order = torch.randperm(data.shape[0], device=data.device)
            for part in order.chunk(algo.critic_minibatches):
                last |= self.critic_updater.update(data[part])
        self.target.step()
        return merged_outputs(last, ["actor", "critic"]), due

    # -- checkpoints -----------------------------------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        return {**super().seed_state_dict(k), "critic_updater": self.critic_updater.seed_state_dict(k)}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.critic_updater.load_state_dict(state["critic_updater"])

    def required_keys(self) -> list[str]:
        return [*super().required_keys(), "critic_updater"]
