"""What the off-policy families share (the paper's DDPG family, SAC): a replay buffer per seed, n-step
windows of what is stored (``train.n_step``), and the updates a frame owes
(``train.updates_per_decision`` of its decisions, once ``train.init_random_decisions`` and a batch's
worth are in)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBufferEnsemble, TensorDictReplayBuffer

from uavvlc.learn.algorithms.base import Algorithm
from uavvlc.learn.designs import demonstrations as demos
from uavvlc.learn.designs.nstep import NStepReturns
from uavvlc.learn.records import checkpoint


class OffPolicyAlgorithm(Algorithm):
    """Replay, n-step targets and the owed updates; a family adds its loss and its :meth:`update`."""

    checkpoint_keys = ("loss", "updater", "buffer")

    def _setup_data(self) -> None:
        """n-step windows (train.n_step > 1; the metrics stay the steps'), then one replay buffer
        per seed (batches of train.batch_size are drawn by the updates, a frame's at once)."""
        hp = self.hp
        self.nstep = NStepReturns(hp.n_step, hp.gamma) if hp.n_step > 1 else None
        self.buffers = [self._replay(hp.buffer_size) for _ in range(self.seeds)]
        self.buffer = self.buffers[0]  # a single run's
        # RLPD's symmetric sampling: the demonstrations in a replay of their own, half of every batch
        # (a single run's: demonstrations run their seeds one after another)
        self.demonstration_replay, self.sampled = None, self.buffer
        if self.run.design.symmetric_sampling:
            self.demonstration_replay = self._replay(max(1, self.run.design.demonstrations))
            self.sampled = SymmetricReplay(self.buffer, self.demonstration_replay, hp.batch_size)

    def _replay(self, size: int) -> TensorDictReplayBuffer:
        return TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=self.env.device))

    @property
    def in_keys(self) -> list:
        """What a stored transition keeps (what the loss reads)."""
        return self.loss.in_keys

    def process_batch(self, data: TensorDictBase) -> TensorDictBase:
        """n-step windows, ``n - 1`` decisions late (train.n_step > 1); else the frame as collected."""
        return data if self.nstep is None else self.nstep(data)

    def extend(self, stored: TensorDictBase) -> None:
        """A frame's transitions into the replay (a batched run's: seed k's block into seed k's)."""
        if not stored.numel():
            return
        if self.seeds == 1:
            self.buffer.extend(stored.select(*self.in_keys).reshape(-1))
            return
        for buffer, part in zip(self.buffers, stored.chunk(self.seeds), strict=True):
            buffer.extend(part.select(*self.in_keys).reshape(-1))

    def collect_demonstrations(self) -> TensorDictBase | None:
        """``design.demonstrations`` decisions of the heuristic (SPEC 8b), executed with Gaussian
        noise, into the replay (their own n-step windows); returns them (None: none asked for)."""
        design, hp = self.run.design, self.hp
        if not design.demonstrations:
            return None
        demonstrator = demos.Demonstrator(self.env, self.split, design)
        data = demos.collect(self.env, demonstrator, design.demonstrations, design.demonstration_noise)
        stored = data if hp.n_step == 1 else NStepReturns(hp.n_step, hp.gamma)(data)
        replay = self.buffer if self.demonstration_replay is None else self.demonstration_replay
        replay.extend(stored.select(*self.in_keys).reshape(-1))
        return data

    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        """The updates this frame owes (None before the random decisions and a batch's worth are
        in); every seed's alike (their buffers fill alike)."""
        hp = self.hp
        if progress.decisions < hp.init_random_decisions or len(self.buffer) < hp.batch_size:
            return None
        progress.owed_updates += hp.updates_per_decision * decisions_per_frame
        due = int(progress.owed_updates)
        progress.owed_updates -= due
        return due

    def replay_state(self) -> dict:
        """The checkpoint entries of the data: the replay (up to its filled length) and the n-step
        windows still pending."""
        demonstrations = self.demonstration_replay
        return {
            "buffer": checkpoint.buffer_state(self.buffer),
            "nstep": None if self.nstep is None else self.nstep.state_dict(),
            "demonstration_replay": None if demonstrations is None else checkpoint.buffer_state(demonstrations),
        }

    def load_replay_state(self, state: dict) -> None:
        checkpoint.load_buffer_state(self.buffer, state["buffer"])
        if self.nstep is not None:
            self.nstep.load_state_dict(state["nstep"])
        if self.demonstration_replay is not None:
            checkpoint.load_buffer_state(self.demonstration_replay, state["demonstration_replay"])

    def required_keys(self) -> list[str]:
        optional = {"nstep": self.nstep, "demonstration_replay": self.demonstration_replay}
        return [*super().required_keys(), *(key for key, part in optional.items() if part is not None)]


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
