"""The seam between the training loop and an algorithm family (BenchMARL's ``Algorithm``, this
project's names).

The loop (:class:`uavvlc.learn.run.experiment.Experiment`) builds one :class:`Algorithm` from the
run's config and calls only the hooks below; it names no algorithm. A family says:

- what it trains and what it collects with: :attr:`actor` (the trained policy: deterministic under
  TorchRL's ``ExplorationType.DETERMINISTIC``, what every evaluation and checkpoint uses) and
  :meth:`collection_policy` (with its exploration); :meth:`random_decisions`, the uniform random
  decisions collected first (TorchRL's ``init_random_frames``);
- how a collected frame becomes training data: :meth:`process_batch` (n-step windows, say) and
  :meth:`extend` (into its replay buffer, or its rollout);
- when and how it learns: :meth:`due_updates` (off-policy: the updates a frame owes; on-policy:
  a round of epochs once a rollout is in) and :meth:`update`, which returns the last update's
  outputs (TorchRL's loss outputs, not synced) for :meth:`summarize`; :meth:`frame_done` at every
  frame's end (an exploration schedule);
- what its checkpoint holds: :meth:`state_dict` / :meth:`load_state_dict` (top-level entries of the
  run's checkpoint, :attr:`checkpoint_keys` required on resume) and :meth:`named_weights` (checked
  finite after every frame).

``seeds``: a batched run's seeds (``train.seeds > 1``, the seed as a batch dimension: one env of
``S B`` scenarios, networks stacked over seeds); a family that does not carry the seed dimension
is refused at start (``uavvlc.learn.config.checks.not_batched``).
"""

from __future__ import annotations

import math
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from uavvlc.learn.config import RunConfig, control_split


class NonFiniteLoss(RuntimeError):
    """A loss is NaN or infinite; raised before the optimizer step it would poison."""


class Algorithm:
    """One algorithm family's answers to what the loop asks; see the module docstring."""

    on_policy: ClassVar[bool] = False
    #: the entries it adds to a run's checkpoint, all needed by a resume
    checkpoint_keys: ClassVar[tuple[str, ...]] = ("loss", "updater")

    def __init__(self, run: RunConfig, env, anneal_frames: int, seeds: list[int] | None = None):
        self.run, self.env = run, env
        self.algo, self.hp = run.algo, run.train
        self.split = control_split(run.control, run.scenario)
        self.anneal_frames = anneal_frames
        self.seed_values = list(seeds) if seeds else None
        self.seeds = len(self.seed_values) if self.seed_values else 1
        # residual learning's safeguards (design.*): the actors' last layer scaled at the start (a
        # residual design's correction near 0), critic burn-in, the action penalty
        design = run.design
        self.actor_scale = design.residual_init if design.residual != "none" else 1.0
        self.burn_in, self.action_penalty = design.critic_burn_in, design.action_penalty
        self.critic_layer_norm = design.critic_layer_norm  # RLPD's critics

    @classmethod
    def make_actor(cls, run: RunConfig, env, seeds: int = 1) -> TensorDictModuleBase:
        """The trained policy's module alone, weights as built (its state dict loads into it): what
        an evaluation worker needs."""
        raise NotImplementedError

    # -- the policies ----------------------------------------------------------------------------
    @property
    def actor(self) -> TensorDictModuleBase:
        raise NotImplementedError

    def collection_policy(self) -> TensorDictModuleBase:
        raise NotImplementedError

    def random_decisions(self) -> int:
        """Uniform random decisions (per seed) collected before the policy acts."""
        return self.hp.init_random_decisions

    # -- the data --------------------------------------------------------------------------------
    def process_batch(self, data: TensorDictBase) -> TensorDictBase:
        return data

    def extend(self, stored: TensorDictBase) -> None:
        raise NotImplementedError

    def collect_demonstrations(self) -> None:
        """Before the first frame of a fresh run: anything collected before training (SPEC 8b's
        demonstrations); nothing by default."""

    # -- learning --------------------------------------------------------------------------------
    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        raise NotImplementedError

    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """Up to ``due`` updates; the last one's outputs (None: none done) and how many were done
        (fewer when ``should_stop()`` turns true between updates)."""
        raise NotImplementedError

    @property
    def updates(self) -> int:
        raise NotImplementedError

    def frame_done(self, frame: int) -> None:
        """At the end of every frame of training (after its updates)."""

    def frame_metrics(self) -> dict[str, float]:
        """The algorithm's own columns of a frame's metrics row (an exploration schedule's value)."""
        return {}

    def summarize(self, terms: TensorDictBase) -> list[dict[str, float]]:
        """An update's outputs as floats, one dict per seed (one sync per entry: the logged updates)."""
        return [{key: value.float().mean().item() for key, value in terms.items()}]

    # -- checkpoints -----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError

    def required_keys(self) -> list[str]:
        """The checkpoint entries a resume of this run needs (checked before anything is loaded)."""
        return list(self.checkpoint_keys)

    def named_weights(self) -> list[tuple[str, torch.Tensor]]:
        """The tensors whose finiteness every frame checks (the loss module's state)."""
        return [(f"loss.{k}", v) for k, v in self.loss.state_dict().items() if isinstance(v, torch.Tensor)]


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
