"""The off-policy loop's replay (``uavvlc/learn/run/replay.py``): RLPD's symmetric sampling (Ball et
al. 2023, ``design.symmetric_sampling``): half of every batch from the demonstrations' own replay,
which holds them alone and is checkpointed."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from runs import DEMOS, collected, loop_algorithm_env
from uavvlc.learn.run.replay import SymmetricReplay


def replay(value: float, size: int) -> TensorDictReplayBuffer:
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.extend(TensorDict({"source": torch.full((size, 1), value), "row": torch.arange(size)}, [size]))
    return buffer


def test_symmetric_sampling_draws_half_of_every_batch_from_each_replay():
    torch.manual_seed(0)
    learner, demos = replay(0.0, 50), replay(1.0, 7)
    sampled = SymmetricReplay(learner, demos, batch_size=8)
    assert len(sampled) == 50  # when updates may start: the learner's own replay
    sample = sampled.sample(5 * 8)  # a frame's five updates at once
    assert sample.batch_size == (40,) and "index" not in sample.keys()
    for batch in sample.split(8):
        torch.testing.assert_close(batch["source"].squeeze(-1), torch.tensor([0.0] * 4 + [1.0] * 4))
    assert set(sample["row"][sample["source"].squeeze(-1) == 1].tolist()) <= set(range(7))


def test_with_symmetric_sampling_the_demonstrations_fill_their_own_replay_only():
    loop, _, _ = loop_algorithm_env("design.symmetric_sampling=true", *DEMOS)
    loop.collect_demonstrations()
    assert len(loop.replay) == 0 and len(loop.replay.demonstrations) == 40
    assert "demonstration_replay" in loop.required_keys()
    state = loop.seed_state_dict(0)
    fresh, _, _ = loop_algorithm_env("design.symmetric_sampling=true", *DEMOS)
    fresh.load_state_dict(state)  # a checkpoint holds the demonstrations' replay
    torch.testing.assert_close(fresh.replay.demonstrations.storage[:40], loop.replay.demonstrations.storage[:40])


@pytest.mark.parametrize("algo", ["modified", "masac"])
def test_an_update_reads_half_its_batch_from_the_demonstrations(algo, monkeypatch):
    loop, algorithm, env = loop_algorithm_env(f"algo={algo}", "design.symmetric_sampling=true", *DEMOS)
    loop.collect_demonstrations()
    seen, sampled = [], loop.replay.sampled[0]
    original = sampled.sample
    monkeypatch.setattr(sampled, "sample", lambda size: seen.append(size) or original(size))
    loop.store(collected(algorithm, env, steps=10))
    _, done = loop.update(2)
    assert done == 2 and seen == [2 * algorithm.hp.batch_size]
