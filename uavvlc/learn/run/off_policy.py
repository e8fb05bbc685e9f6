"""The off-policy loop (the DDPG, SAC and TD3 families): every frame into each seed's replay (n-step
windows with ``train.n_step``), and once ``train.init_random_decisions`` and a batch's worth are in,
``train.updates_per_decision`` updates per decision collected, on batches of ``train.batch_size``
drawn from each seed's replay in its own stream. The heuristic's demonstrations (SPEC 8b) go into
the replay before the first frame."""

from __future__ import annotations

from tensordict import TensorDictBase

from uavvlc.learn.designs import demonstrations as demos
from uavvlc.learn.run.loop import TrainingLoop, merged_outputs
from uavvlc.learn.run.replay import SeedReplay


class OffPolicyLoop(TrainingLoop):
    """Replay, owed updates, demonstrations; see the module docstring."""

    def __init__(self, algorithm, env):
        super().__init__(algorithm, env)
        self.replay = SeedReplay(self.run, algorithm.seeds, env.device, algorithm.loss.in_keys, algorithm.streams)

    @property
    def random_decisions(self) -> int:
        return self.run.train.init_random_decisions

    def collect_demonstrations(self) -> None:
        """``design.demonstrations`` decisions of the heuristic, executed with Gaussian noise, into the
        replay; their clean actions to the family (a behaviour-cloning term's)."""
        design, hp = self.run.design, self.run.train
        if not design.demonstrations:
            return
        demonstrator = demos.Demonstrator(self.env, self.algorithm.split, design)
        data = demos.collect(self.env, demonstrator, design.demonstrations, design.demonstration_noise)
        self.replay.add_demonstrations(data, hp.n_step, hp.gamma)
        self.algorithm.demonstrations_collected(data)

    def store(self, data: TensorDictBase) -> None:
        self.replay.extend(self.replay.windows(self.algorithm.process_batch(data)))

    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        """The updates this frame owes (None before the random decisions and a batch's worth are
        in); every seed's alike (their replays fill alike)."""
        hp = self.run.train
        if progress.decisions < hp.init_random_decisions or len(self.replay) < hp.batch_size:
            return None
        progress.owed_updates += hp.updates_per_decision * decisions_per_frame
        due = int(progress.owed_updates)
        progress.owed_updates -= due
        return due

    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """``due`` updates on batches drawn in one sample of ``due x train.batch_size`` and split:
        the replay does not change between them, and its sampler draws indices independently and
        uniformly, so this is one sample per update at one sampling call's cost."""
        if due < 1:
            return None, 0
        size, last, done = self.run.train.batch_size, {}, 0
        batches = self.replay.sample(due * size)
        for batch in batches.split(size, dim=batches.batch_dims - 1):
            if should_stop is not None and should_stop():
                break
            last |= self.updater.update(batch)
            done += 1
        return merged_outputs(last, [stage.name for stage in self.updater.stages]), done

    def seed_state_dict(self, k: int) -> dict:
        return {**super().seed_state_dict(k), **self.replay.seed_state_dict(k)}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.replay.load_state_dict(state)

    def required_keys(self) -> list[str]:
        return [*super().required_keys(), *self.replay.required_keys()]
