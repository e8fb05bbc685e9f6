"""Jump-start reinforcement learning (Uchendu et al. 2022; SPEC 8b, revision 5), ``design.jump_start``.

In each training episode a guide (the heuristic, its decision in the agents' action space:
:class:`~uavvlc.learn.designs.demonstrations.Demonstrator`) acts for the episode's first ``h``
frames and the learner's collection policy for the rest, so the learner starts its part near where
the guide leads and its replay holds the guide's transitions. ``h`` starts at the whole episode and
shrinks in ``design.jump_start_stages`` equal steps to 0: after every training episode whose mean
reward (the combined policy's, training's own rows) is within ``design.jump_start_tolerance`` of
the reward of the first, all-guide, episode, the next stage begins. Each seed of a batched run has
its own stage. Only collection changes: every evaluation, checkpointed policy and summary is the
learner's alone.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from uavvlc.learn.designs.demonstrations import Demonstrator
from uavvlc.policies import ACTION


class JumpStart(TensorDictModuleBase):
    """The learner's collection policy with the guide acting for each episode's first frames."""

    def __init__(self, learner: TensorDictModuleBase, env, split, design, seeds: int = 1):
        super().__init__()
        self.learner = learner
        self.in_keys, self.out_keys = learner.in_keys, learner.out_keys
        self.guide = Demonstrator(env, split, design)
        self.cfg = getattr(env, "base_env", env).cfg
        self.stages, self.tolerance = int(design.jump_start_stages), float(design.jump_start_tolerance)
        self.seeds = seeds
        self.stage = [0] * seeds  # per seed: its guide acts for guide_frames(stage) frames
        self.reference: list[float | None] = [None] * seeds  # the all-guide episode's reward

    def guide_frames(self, stage: int) -> int:
        """Frames of an episode the guide flies at ``stage`` (the whole episode at 0, none at the last)."""
        episode = self.cfg.frames_per_episode
        return round(episode * (self.stages - stage) / self.stages)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.learner(tensordict)
        frames = torch.tensor([self.guide_frames(stage) for stage in self.stage], device=tensordict.device)
        if not bool(frames.any()):
            return tensordict
        frame = tensordict.get(("state", "slot")) // self.cfg.slots_per_frame  # [B, 1]: the episode's frame
        per_scenario = frames.repeat_interleave(tensordict.shape[0] // self.seeds).view(-1, 1)
        guided = (frame < per_scenario).unsqueeze(-1)  # [B, 1, 1]
        action = tensordict.get(ACTION)
        return tensordict.set(ACTION, torch.where(guided, self.guide.action(tensordict).to(action.dtype), action))

    def episode_done(self, rewards: list[float]) -> None:
        """After a training episode: each seed's mean training reward over it; a stage that holds
        (within the tolerance of the all-guide episode's) moves to the next."""
        for k, reward in enumerate(rewards):
            if self.reference[k] is None:
                self.reference[k] = reward
            elif self.stage[k] < self.stages and reward >= self.reference[k] - self.tolerance:
                self.stage[k] += 1

    def frames_now(self) -> list[int]:
        return [self.guide_frames(stage) for stage in self.stage]

    def stage_state(self, seed: int | None = None) -> dict:
        """The curriculum's state (a checkpoint's ``jump_start``): every seed's, or seed ``seed``'s
        alone (a batched run's seed checkpoint, a single run's)."""
        if seed is None:
            return {"stage": list(self.stage), "reference": list(self.reference)}
        return {"stage": [self.stage[seed]], "reference": [self.reference[seed]]}

    def load_stage_state(self, state: dict) -> None:
        self.stage, self.reference = [int(s) for s in state["stage"]], list(state["reference"])
