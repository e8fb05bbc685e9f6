"""The off-policy loop's data: one TorchRL replay buffer per seed, each seed's batches drawn in its own
random stream, n-step windows of what is stored (``train.n_step``), and RLPD's symmetric sampling of
the demonstrations (``design.symmetric_sampling``)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBufferEnsemble, TensorDictReplayBuffer

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.designs.nstep import NStepReturns
from uavvlc.learn.records import checkpoint


def replay_buffer(size: int, device) -> TensorDictReplayBuffer:
    """TorchRL's replay of ``size`` transitions, sampled uniformly (its batches drawn by the caller's size)."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=device))


class SeedReplay:
    """Seed k's transitions in replay k (a frame's seed-major blocks, ``[S B, ...]``), each sample
    drawn from its seed's stream (``streams``: torch's global generator for a run of one seed);
    ``keys``: what a transition keeps (the loss's ``in_keys``)."""

    def __init__(self, run, seeds: int, device, keys: list, streams: BlockGenerator):
        hp, design = run.train, run.design
        self.seeds, self.keys, self.streams, self.batch_size = seeds, list(keys), streams, hp.batch_size
        self.saves_buffer = hp.checkpoint_replay  # false: checkpoints leave the buffer out
        self.nstep = NStepReturns(hp.n_step, hp.gamma) if hp.n_step > 1 else None
        self.buffers = [replay_buffer(hp.buffer_size, device) for _ in range(seeds)]
        # RLPD's symmetric sampling: the demonstrations in a replay of their own, half of every batch
        # (a run of one seed's: demonstrations run their seeds one after another)
        self.demonstrations = (
            replay_buffer(max(1, design.demonstrations), device) if design.symmetric_sampling else None
        )
        self.sampled = self.buffers  # what each seed's batches are drawn from
        if self.demonstrations is not None:
            self.sampled = [SymmetricReplay(self.buffers[0], self.demonstrations, hp.batch_size)]

    def __len__(self) -> int:
        return len(self.buffers[0])  # every seed's fills alike

    def windows(self, data: TensorDictBase) -> TensorDictBase:
        """n-step windows of a frame ``[S B, K]``, ``n - 1`` decisions late (train.n_step > 1)."""
        return data if self.nstep is None else self.nstep(data)

    def extend(self, stored: TensorDictBase) -> None:
        """A frame's transitions, seed k's block into replay k."""
        if not stored.batch_size.numel():  # no window ended (a TensorDict's numel() of an empty batch is 1)
            return
        for buffer, part in zip(self.buffers, stored.chunk(self.seeds), strict=True):
            buffer.extend(part.select(*self.keys).reshape(-1))

    def add_demonstrations(self, data: TensorDictBase, n_step: int, gamma: float) -> None:
        """The heuristic's demonstrations (their own n-step windows) into the replay, or RLPD's own."""
        stored = data if n_step == 1 else NStepReturns(n_step, gamma)(data)
        target = self.buffers[0] if self.demonstrations is None else self.demonstrations
        target.extend(stored.select(*self.keys).reshape(-1))

    def sample(self, size: int) -> TensorDictBase:
        """``size`` transitions ``[size]``; a batched run's ``[S, size]``, seed k's from replay k in its stream."""
        parts = []
        for block, buffer in enumerate(self.sampled):
            with self.streams.as_global(block):
                parts.append(buffer.sample(size))
        return parts[0] if self.seeds == 1 else torch.stack(parts)

    # -- checkpoints -----------------------------------------------------------------------------
    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entries, a single run's: its replay (up to its filled length), its pending windows."""
        pending = None if self.nstep is None else self.nstep.pending
        demonstrations = self.demonstrations
        left_out = not self.saves_buffer
        return {
            "buffer": {"left_out": True} if left_out else checkpoint.buffer_state(self.buffers[k]),
            "nstep": None
            if self.nstep is None
            else {"pending": None if pending is None else pending.chunk(self.seeds)[k].to_dict()},
            "demonstration_replay": None if demonstrations is None else checkpoint.buffer_state(demonstrations),
        }

    def load_state_dict(self, state: dict) -> None:
        """A run of one seed's entries (a batched run resumes seed by seed); a checkpoint made with
        ``train.checkpoint_replay=false`` leaves the buffer empty (said once)."""
        if state["buffer"].get("left_out"):
            print(
                "resume: the checkpoint has no replay buffer (train.checkpoint_replay=false): training goes on "
                "from an empty one, not with the uninterrupted run's numbers"
            )
        else:
            checkpoint.load_buffer_state(self.buffers[0], state["buffer"])
        if self.nstep is not None:
            self.nstep.load_state_dict(state["nstep"])
        if self.demonstrations is not None:
            checkpoint.load_buffer_state(self.demonstrations, state["demonstration_replay"])

    def required_keys(self) -> list[str]:
        optional = {"nstep": self.nstep, "demonstration_replay": self.demonstrations}
        return ["buffer", *(key for key, part in optional.items() if part is not None)]


class SymmetricReplay:
    """RLPD's symmetric sampling (Ball et al. 2023): every batch of ``batch_size`` half from the
    learner's replay, half from the demonstrations'.

    TorchRL's ``ReplayBufferEnsemble`` with ``sample_from_all`` draws half of a sample from each
    buffer (``[2, size / 2]``); a sample of several batches at once (the updates of a frame) is
    interleaved so that each of its ``batch_size`` slices holds half of each.
    """

    def __init__(self, learner: TensorDictReplayBuffer, demonstrations: TensorDictReplayBuffer, batch_size: int):
        self.learner, self.batch_size = learner, batch_size
        self.ensemble = ReplayBufferEnsemble(learner, demonstrations, sample_from_all=True)

    def __len__(self) -> int:
        return len(self.learner)  # what the learner has collected: when updates may start

    def sample(self, size: int) -> TensorDictBase:
        """``size`` transitions (a multiple of ``batch_size``), each batch half demonstrations (its second half)."""
        batches = size // self.batch_size
        halves = self.ensemble.sample(size).exclude("index")  # [2, size / 2]
        halves = halves.reshape(2, batches, self.batch_size // 2)
        return torch.cat(halves.unbind(0), dim=-1).reshape(size)
