"""The paper's family (SPEC 8): ``modified``, ``modified_team``, ``maddpg``, ``dec_maddpg``, ``ddpg``.

One loss module for the five (:class:`~uavvlc.learn.algorithms.ddpg_loss.MultiAgentDDPGLoss`, what
tells them apart is which critics exist: ``conf/algo/<name>.yaml``), its updates
(:class:`~uavvlc.learn.algorithms.ddpg_update.Updater`: critics every update, actors and soft
targets every ``policy_delay``-th), TorchRL's Gaussian exploration annealed over the run, the
replay and n-step windows of :mod:`.off_policy`, and the SPEC 8b demonstrations with their
behaviour-cloning term. It carries the seed dimension: with ``seeds`` (a batched run) its networks
stack the seeds, each seed's initial weights those of its single run, each seed's random draws from
its own stream.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.algorithms.ddpg_update import Updater, build_loss, summarize, summarize_seeds
from uavvlc.learn.algorithms.exploration import make_exploration
from uavvlc.learn.algorithms.off_policy import OffPolicyAlgorithm
from uavvlc.learn.networks.ddpg import make_actor
from uavvlc.learn.networks.seed_state import load_seed_loss_states, seed_loss_state, seed_optimizer_state
from uavvlc.learn.records import checkpoint


class DdpgFamily(OffPolicyAlgorithm):
    """The paper's five algorithms; see the module docstring."""

    checkpoint_keys = ("loss", "updater", "buffer", "noise")

    def __init__(self, run, env, anneal_frames: int, seeds: list[int] | None = None):
        super().__init__(run, env, anneal_frames, seeds)
        self.demonstrations = None  # the behaviour-cloning term's replay of demonstrations (a single run's)
        self.streams = self.device_streams = None  # a batched run's per-seed streams
        if self.seeds == 1:
            self._setup_single()
        else:
            self._setup_batched()
        self._setup_data()

    @property
    def actor_options(self) -> dict:
        return {
            "actor_scale": self.actor_scale,
            "action_penalty": self.action_penalty,
            "critic_layer_norm": self.critic_layer_norm,
            "bc_alpha": self.run.design.bc_alpha,
        }

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_actor(env, run.train.actor_hidden, joint=run.algo.critic == "joint", seeds=seeds)

    def _setup_single(self) -> None:
        """The networks from torch's global generator (seeded with the run's seed), as SPEC 8's run."""
        env, design = self.env, self.run.design
        self.loss = build_loss(env, self.algo, self.hp, self.split, bc_weight=design.bc_weight, **self.actor_options)
        if design.demonstrations and design.bc_weight:
            self.demonstrations = self._replay(max(1, design.demonstrations))
        self.updater = Updater(self.loss, self.algo, self.hp, self.demonstrations, burn_in=self.burn_in)
        self.noise = make_exploration(self.hp, env.full_action_spec_unbatched, self.anneal_frames)

    def _setup_batched(self) -> None:
        """Seed k's networks as its single run builds them (from torch's generator seeded k), stacked;
        seed k's stream then continues where that generator is: what torch's global generator is to
        its single run (the random first actions, the exploration noise, the replay's batches, TD3's
        target smoothing)."""
        env, singles, streams = self.env, [], []
        saved = torch.get_rng_state()
        for seed in self.seed_values:
            torch.manual_seed(seed)
            singles.append(build_loss(env, self.algo, self.hp, self.split, **self.actor_options))
            stream = torch.Generator(device=env.device)
            stream.set_state(torch.get_rng_state())
            streams.append(stream)
        torch.set_rng_state(saved)
        self.streams = BlockGenerator(streams)
        # where draws on the device's tensors come from: these streams on CPU; on another device
        # generators of its own, seeded by the seeds (independent, not a single run's numbers)
        on_cpu = torch.device(env.device).type == "cpu"
        self.device_streams = self.streams if on_cpu else BlockGenerator.seeded(self.seed_values, env.device)
        self.template = singles[0].state_dict()  # the format of a seed's loss state
        self.actor_template = singles[0].actor_network.state_dict()  # and of its actor's
        self.loss = build_loss(
            env,
            self.algo,
            self.hp,
            self.split,
            seeds=self.seeds,
            noise_generator=self.device_streams,
            **self.actor_options,
        )
        load_seed_loss_states(self.loss, [single.state_dict() for single in singles])
        self.updater = Updater(
            self.loss, self.algo, self.hp, streams=self.streams, names=self.seed_values, burn_in=self.burn_in
        )
        getattr(env, "base_env", env).action_generator = self.device_streams  # the random first actions
        spec = env.full_action_spec_unbatched
        self.noise = make_exploration(self.hp, spec, self.anneal_frames, generator=self.device_streams)

    # -- the policies ----------------------------------------------------------------------------
    @property
    def actor(self):
        return self.loss.actor_network

    def collection_policy(self):
        return TensorDictSequential(self.loss.actor_network, self.noise)

    # -- the data and the updates ----------------------------------------------------------------
    def collect_demonstrations(self) -> None:
        """The heuristic's demonstrations into the replay (noisy) and, for the behaviour-cloning
        term, their clean actions into a buffer of their own."""
        data = super().collect_demonstrations()
        if data is not None and self.demonstrations is not None:
            keys = self.loss.tensor_keys
            self.demonstrations.extend(data.select(keys.observation, keys.demonstration_action).reshape(-1))

    def update(self, due: int, should_stop=None):
        return self.updater.run(self.sampled if self.seeds == 1 else self.buffers, due, should_stop=should_stop)

    @property
    def updates(self) -> int:
        return self.updater.updates

    def frame_done(self, frame: int) -> None:
        """The exploration's sigma, annealed linearly over ``anneal_frames`` frames."""
        hp = self.hp
        done = min(1.0, frame / self.anneal_frames)
        self.noise.sigma.fill_(
            hp.exploration_sigma_init + (hp.exploration_sigma_end - hp.exploration_sigma_init) * done
        )

    def frame_metrics(self) -> dict[str, float]:
        return {"exploration_sigma": float(self.noise.sigma)}

    def summarize(self, terms: TensorDictBase) -> list[dict[str, float]]:
        if self.seeds == 1:
            return [summarize(terms)]
        return summarize_seeds(terms, self.seeds, self.loss.expanded_outputs)

    # -- checkpoints -----------------------------------------------------------------------------
    def required_keys(self) -> list[str]:
        return [*super().required_keys(), *(["demonstrations"] if self.demonstrations is not None else [])]

    def state_dict(self) -> dict:
        """A single run's entries (a batched run's seed k: :meth:`seed_state_dict`)."""
        demonstrations = self.demonstrations
        return {
            "loss": self.loss.state_dict(),
            "updater": self.updater.state_dict(),
            **self.replay_state(),
            "demonstrations": None if demonstrations is None else checkpoint.buffer_state(demonstrations),
            "noise": self.noise.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.updater.load_state_dict(state["updater"])
        self.load_replay_state(state)
        if self.demonstrations is not None:
            checkpoint.load_buffer_state(self.demonstrations, state["demonstrations"])
        self.noise.load_state_dict(state["noise"])

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entries of a batched run, exactly a single run's."""
        optimizers = {
            name: seed_optimizer_state(getattr(self.updater, name).state_dict(), self.seeds, k)
            for name in ("actor_optim", "critic_optim")
        }
        pending = None if self.nstep is None else self.nstep.pending
        return {
            "loss": seed_loss_state(self.loss.state_dict(), self.template, self.seeds, k),
            "updater": optimizers | {"updates": self.updater.updates},
            "buffer": checkpoint.buffer_state(self.buffers[k]),
            "demonstrations": None,
            "demonstration_replay": None,
            "nstep": None
            if self.nstep is None
            else {"pending": None if pending is None else pending.chunk(self.seeds)[k].to_dict()},
            "noise": self.noise.state_dict(),
        }

    def seed_actor_state(self, actor_state: dict, k: int) -> dict:
        """Seed k's part of the stacked actor's weights ``actor_state``, as its single run's actor holds them."""
        return seed_loss_state(actor_state, self.actor_template, self.seeds, k)
