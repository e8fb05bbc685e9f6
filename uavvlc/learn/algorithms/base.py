"""The seam between the training loops and an algorithm family (BenchMARL's ``Algorithm``, this
project's names).

The loops (``uavvlc/learn/run/``) build one :class:`Algorithm` from the run's config and call only
what is declared here; they name no algorithm, and own the update: the replay or the rollout, the
optimizers, the critic burn-in and the action penalty (SPEC 8b's safeguards), every seed's random
draws. A family supplies five things (abstract below):

- :meth:`make_actor`: the policy it trains, deterministic under TorchRL's
  ``ExplorationType.DETERMINISTIC`` (what every evaluation and checkpoint uses; BenchMARL's
  ``_get_policy_for_loss``);
- :meth:`make_loss`: its ``LossModule`` over that actor (``_get_loss``);
- :meth:`update_stages`: its parameters, as the optimizer steps of one update
  (:class:`UpdateStage`: which loss terms, which parameters and learning rates; ``_get_parameters``);
- :meth:`collection_policy`: what the collector acts with (``_get_policy_for_collection``);
- :meth:`process_batch`: a collected batch into training data (GAE's advantages; identity by default).

What a family does per seed is declared here too, with the defaults every family gets: a
batched run (``train.seeds = S``, when the family's config says ``batches_seeds``) builds each
seed's actor and loss as its single run would (from ``torch.manual_seed(seed)``), stacks them
(one :meth:`make_loss` over ``seeds=S``), and gives each seed a random stream that continues
where that seed's single run's global generator stands (:attr:`streams`); :meth:`seed_state_dict`
and :meth:`seed_actor_state` cut one seed's part out, in a single run's format. A run of one seed
is the same code with ``S = 1`` (its stream: torch's global generator).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import LossModule

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.config import RunConfig, control_split
from uavvlc.learn.networks.seed_state import load_seed_loss_states, seed_loss_state
from uavvlc.learn.networks.stacked import scale_output_layer, seed_means


class NonFiniteLoss(RuntimeError):
    """A loss is NaN or infinite; raised before the optimizer step it would poison."""


@dataclass
class UpdateStage:
    """One optimizer step of an update (the loops' ``uavvlc.learn.run.update.Updater``).

    ``loss(batch)`` returns the loss module's outputs (losses ``[S]``, or scalars for one seed's
    batch ``[n]``); the step sums ``terms`` of them, one backward, each seed's gradient clipped to
    ``max_grad_norm`` (None: not clipped), one fused Adam step over ``groups`` (``{"params": [...],
    "lr": ...}``, each its own learning rate). ``policy_terms``: those of ``terms`` that train the
    policy, left out during the critic burn-in, joined by the action penalty; a stage of policy
    terms only is skipped then. ``every``: the stage runs at every ``every``-th update (TD3's policy
    delay), and the family's target update follows the policy's stage.
    """

    name: str
    loss: Callable[[TensorDictBase], TensorDictBase]
    terms: tuple[str, ...]
    groups: list[dict]
    policy_terms: tuple[str, ...] = ()
    every: int = 1
    max_grad_norm: float | None = None


class Algorithm(ABC):
    """One algorithm family's answers to what the loops ask; see the module docstring.

    Beside the methods below, the loops read only these attributes (set here, before the hooks run):
    """

    run: RunConfig  #: the run's checked config
    env: object  #: the env the agents act in (``uavvlc.learn.designs.env.make_env``)
    algo: object  #: ``run.algo``: the family's config, its capabilities
    hp: object  #: ``run.train``
    split: object  #: which part of the action the agents choose [D15]
    seeds: int  #: the seeds trained as one batch (1: a single run)
    seed_values: list[int]  #: their values
    actor: TensorDictModuleBase  #: the trained policy (:meth:`make_actor`'s), the seeds stacked
    loss: LossModule  #: :meth:`make_loss`'s over :attr:`actor`; its ``in_keys``: what a replay keeps
    streams: BlockGenerator  #: each seed's CPU random stream (one seed: torch's global generator)
    device_streams: BlockGenerator | None  #: each seed's stream on the env's device (None: the global one)

    #: the checkpoint entries of the family's own (the loops add theirs), all needed by a resume
    checkpoint_keys: tuple[str, ...] = ("loss",)

    def __init__(self, run: RunConfig, env, anneal_frames: int, seeds: list[int] | None = None):
        self.run, self.env = run, env
        self.algo, self.hp = run.algo, run.train
        self.split = control_split(run.control, run.scenario)
        self.anneal_frames = anneal_frames
        self.seed_values = list(seeds) if seeds else [run.seed]
        self.seeds = len(self.seed_values)
        # residual learning's safeguards (design.*) the family reads: the actor's last layer scaled
        # at the start (a residual design's correction near 0), LayerNorm in the critics (RLPD)
        design = run.design
        self.actor_scale = design.residual_init if design.residual != "none" else 1.0
        self.critic_layer_norm = design.critic_layer_norm
        self.actor, self.loss = self._seeded_networks()

    # -- the five hooks a family supplies ---------------------------------------------------------
    @classmethod
    @abstractmethod
    def make_actor(cls, run: RunConfig, env, seeds: int = 1) -> TensorDictModuleBase:
        """The trained policy's module (``seeds`` stacked), weights as built: also what an evaluation
        worker loads a state dict into."""

    @abstractmethod
    def make_loss(self, actor: TensorDictModuleBase, seeds: int, streams: BlockGenerator | None) -> LossModule:
        """The loss over ``actor`` and the family's critics (``seeds`` stacked); ``streams``: where the
        loss's own draws on the device come from, seed by seed (None: torch's global generator)."""

    @abstractmethod
    def update_stages(self) -> list[UpdateStage]:
        """The optimizer steps of one update, in order, over :attr:`loss`'s parameters."""

    @abstractmethod
    def collection_policy(self) -> TensorDictModuleBase:
        """What the collector acts with: :attr:`actor` with its exploration."""

    def process_batch(self, data: TensorDictBase) -> TensorDictBase:
        """A collected batch as training data (off-policy: a frame; on-policy: the round's rollout)."""
        return data

    # -- optional hooks, with the defaults every family gets ------------------------------------
    def target_update(self):
        """What moves the target networks after the policy's stage (an object with ``step()``), or None."""
        return None

    def demonstrations_collected(self, data: TensorDictBase) -> None:
        """The heuristic's demonstrations (SPEC 8b), collected before training, after the loop stored
        them in its replay: a family with a behaviour-cloning term keeps their clean actions."""
        return None

    def frame_done(self, frame: int) -> None:
        """At the end of every frame of training (after its updates): an exploration schedule."""
        return None

    def frame_metrics(self) -> dict[str, float]:
        """The family's own columns of a frame's metrics row (an exploration schedule's value)."""
        return {}

    def summarize(self, terms: TensorDictBase) -> list[dict[str, float]]:
        """An update's outputs as floats, one dict per seed (one sync per entry: the logged updates)."""
        means = {
            key: seed_means(value.float().reshape(self.seeds, -1), self.seeds).tolist() for key, value in terms.items()
        }
        return [{key: values[k] for key, values in means.items()} for k in range(self.seeds)]

    # -- checkpoints, per seed -------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The family's entries of a run's checkpoint (a batched run's: every seed's, stacked)."""
        return {"loss": self.loss.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])

    def required_keys(self) -> list[str]:
        """The checkpoint entries a resume of this run needs (checked before anything is loaded)."""
        return list(self.checkpoint_keys)

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entries, exactly its single run's: the stacked tensors cut to its part, the rest shared."""
        return {**self.state_dict(), "loss": seed_loss_state(self.loss.state_dict(), self.loss_template, self.seeds, k)}

    def seed_actor_state(self, actor_state: dict, k: int) -> dict:
        """Seed k's part of the stacked actor's weights ``actor_state``, as its single run's actor holds them."""
        return seed_loss_state(actor_state, self.actor_template, self.seeds, k)

    def named_weights(self) -> list[tuple[str, torch.Tensor]]:
        """The tensors whose finiteness every frame checks (the loss module's state)."""
        return [(f"loss.{k}", v) for k, v in self.loss.state_dict().items() if isinstance(v, torch.Tensor)]

    # -- seeds ---------------------------------------------------------------------------------
    def _seeded_networks(self):
        """Each seed's actor and loss as its single run builds them (from the generator seeded with its
        seed), stacked; each seed's stream then continues where that generator is. One seed: built
        from torch's generator as it stands (the run seeded it), its stream that generator."""
        if self.seeds == 1:
            self.streams, self.device_streams = BlockGenerator.global_stream(), None
            actor = self._scaled(self.make_actor(self.run, self.env))
            loss = self.make_loss(actor, 1, None)
            self.loss_template, self.actor_template = None, None
            return actor, loss
        saved, singles, generators = torch.get_rng_state(), [], []
        for seed in self.seed_values:
            torch.manual_seed(seed)
            actor = self._scaled(self.make_actor(self.run, self.env))
            singles.append((actor.state_dict(), self.make_loss(actor, 1, None).state_dict()))
            generators.append(torch.Generator().set_state(torch.get_rng_state()))
        torch.set_rng_state(saved)
        self.streams = BlockGenerator(generators)
        # draws on the device's tensors: these streams on CPU; elsewhere generators of the device's
        # own, seeded by the seeds (independent, not a single run's numbers)
        on_cpu = torch.device(self.env.device).type == "cpu"
        self.device_streams = self.streams if on_cpu else BlockGenerator.seeded(self.seed_values, self.env.device)
        getattr(self.env, "base_env", self.env).action_generator = self.device_streams  # the random first actions
        actor = self.make_actor(self.run, self.env, seeds=self.seeds)
        loss = self.make_loss(actor, self.seeds, self.device_streams)
        load_seed_loss_states(loss, [single for _, single in singles])
        self.actor_template, self.loss_template = singles[0]
        return actor, loss

    def _scaled(self, actor: TensorDictModuleBase) -> TensorDictModuleBase:
        """A residual design's start near zero: the actor's last layer scaled by ``design.residual_init``."""
        if self.actor_scale != 1.0:
            scale_output_layer(actor, self.actor_scale)
        return actor


def check_finite(total: torch.Tensor, terms, names: list) -> None:
    """Raise :class:`NonFiniteLoss` naming the non-finite loss (and its seed, ``names[k]``, in a
    batched run); one sync of ``total`` on the common path."""

    if math.isfinite((total if total.dim() == 0 else total.sum()).item()):
        return
    for key, value in terms.items():
        if not key.startswith("loss_"):
            continue
        if value.dim() == 0 and not bool(torch.isfinite(value)):
            raise NonFiniteLoss(f"{key} is {value.item()}")
        for index, seed_value in enumerate(value.reshape(-1).tolist()):
            if not math.isfinite(seed_value):
                raise NonFiniteLoss(f"{key} is {seed_value} (seed {names[index]})")
    raise NonFiniteLoss(f"the loss is {total}")
