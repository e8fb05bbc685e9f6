"""Soft actor-critic's losses as TorchRL's ``SACLoss`` computes them, for several seeds at once.

Why not ``SACLoss`` itself: a batched run (``train.seeds = S``) stacks ``S`` runs' networks and
reads batches ``[S, n]``, and each seed needs its own temperature; ``SACLoss`` holds one scalar
``log_alpha``, multiplied into the actor's term ``[..., F]`` and the value target ``[Q, ..., F,
1]``, which no one shape of a per-seed temperature broadcasts into both. This module is the same
arithmetic (``SACLoss`` version 2: no value network, TD(0) targets from the target critics, the
clipped double-Q minimum, ``l2`` on every critic) with every mean taken per seed, a temperature
per seed (``log_alpha [S]``), each seed's samples from its own stream
(:mod:`uavvlc.learn.networks.seed_sampling`), and the critics of every seed and copy in one
stacked matmul (:class:`~uavvlc.learn.networks.probabilistic.QEnsemble`) where ``SACLoss`` maps
one critic over its copies with ``vmap``. ``tests/learn/algorithms/test_sac_loss.py`` checks it against
``SACLoss`` on the same batch and weights: every output and every gradient.

Outputs (per seed ``[S]``, a batch ``[n]`` counting as one seed): ``loss_actor``, ``loss_qvalue``
(summed over the critics), ``loss_alpha``, ``alpha``, ``entropy``, as ``SACLoss`` names them.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch.nn import functional
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators
from torchrl.objectives.value import TD0Estimator

from uavvlc.env.actions import ControlSplit
from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.networks.probabilistic import QEnsemble
from uavvlc.learn.networks.seed_sampling import rsample_and_log_prob
from uavvlc.learn.networks.stacked import seed_means


class SeedSACLoss(LossModule):
    """SAC's three losses per seed; see the module docstring."""

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads a transition (``set_keys`` changes them)."""

        observation: NestedKey = ("agents", "observation")
        action: NestedKey = ("agents", "action")
        # under "next": the agents' rewards and episode ends [n, F, 1]
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = ("agents", "done")
        terminated: NestedKey = ("agents", "terminated")
        # under partial control [D15]: the heuristic's whole action, completing the agents' part
        heuristic_action: NestedKey = ("agents", "heuristic_action")
        # n-step windows: the decisions to the bootstrapped state [n, F, 1]
        steps_to_next_obs: NestedKey = ("agents", "steps_to_next_obs")

    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0

    def __init__(
        self,
        actor_network,
        qvalue_network: QEnsemble,
        *,
        target_entropy: float,
        gamma: float,
        alpha_init: float = 1.0,
        fixed_alpha: bool = False,
        split: ControlSplit | None = None,
        n_step: int = 1,
        streams: BlockGenerator | None = None,
    ):
        super().__init__()
        self.actor_network, self.qvalue_network = actor_network, qvalue_network
        self.seeds = qvalue_network.seeds
        self.split = None if split is None or split.full else split
        self.n_step, self.streams = int(n_step), streams  # streams: each seed's draws (None: torch's global)
        self.target_qvalue_network = copy.deepcopy(qvalue_network).requires_grad_(False)
        log_alpha = torch.full((self.seeds,), math.log(alpha_init))
        if fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.log_alpha = torch.nn.Parameter(log_alpha)
        self.register_buffer("target_entropy", torch.tensor(float(target_entropy)))
        self.make_value_estimator(gamma=gamma)

    @property
    def in_keys(self) -> list[NestedKey]:
        """What a stored transition keeps: what the loss reads."""
        keys = self.tensor_keys
        now, nxt = [keys.observation, keys.action], [keys.observation, keys.reward, keys.done, keys.terminated]
        if self.split is not None:
            now.append(keys.heuristic_action)
            nxt.append(keys.heuristic_action)
        if self.n_step > 1:
            now.append(keys.steps_to_next_obs)
        return [*now, *(("next", key) for key in nxt)]

    def online_networks(self) -> dict[str, torch.nn.Module]:
        return {"qvalue_network": self.qvalue_network}

    def target_networks(self) -> dict[str, torch.nn.Module]:
        return {"qvalue_network": self.target_qvalue_network}

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> SeedSACLoss:
        """TD(0) (SAC's): ``r + gamma (1 - terminated) V(o')`` (``gamma ** steps`` over n-step windows)."""
        value_type = value_type or self.default_value_estimator
        if value_type != ValueEstimators.TD0:
            raise NotImplementedError(f"value_type={value_type}: this loss bootstraps one step (TD0) only")
        self.value_type, self.gamma = value_type, hyperparams.get("gamma", getattr(self, "gamma", None))
        # LossModule's slot for its estimator (TorchRL's losses fill it so; its setter cannot take a module)
        self._value_estimator = TD0Estimator(gamma=self.gamma, value_network=None)
        self._forward_value_estimator_keys()
        return self

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        keys = self.tensor_keys
        self.value_estimator.set_keys(
            reward=keys.reward, done=keys.done, terminated=keys.terminated, steps_to_next_obs=keys.steps_to_next_obs
        )

    # -- the pieces --------------------------------------------------------------------------------
    @property
    def alpha(self) -> torch.Tensor:
        """Each seed's temperature ``[S]`` (no gradient)."""
        with torch.no_grad():
            return self.log_alpha.exp()

    def executed(self, batch: TensorDictBase, agents: torch.Tensor, nested: tuple = ()) -> torch.Tensor:
        """The agents' part completed by the heuristic's action stored beside it (partial control)."""
        if self.split is None:
            return agents
        return self.split.merge(batch.get((*nested, self.tensor_keys.heuristic_action)), agents)

    def sampled(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterized action ``[S, n, F, A]`` and its log-probability ``[S, n, F]`` at ``data``'s
        observations, each seed's from its stream."""
        with set_exploration_type(ExplorationType.RANDOM):
            dist = self.actor_network.get_dist(data.select(*self.actor_network.in_keys))
        return rsample_and_log_prob(dist, self.streams)

    def per_seed_mean(self, value: torch.Tensor) -> torch.Tensor:
        """Each seed's mean ``[S]`` of a batch-first ``[S, ...]`` tensor."""
        return seed_means(value, self.seeds)

    @torch.no_grad()
    def value_target(self, batch: TensorDictBase) -> torch.Tensor:
        """``r + gamma (min_q Q'_q(o', a') - alpha log pi(a' | o'))``, ``a'`` sampled: ``[S, n, F]``."""
        keys = self.tensor_keys
        nxt = batch.get("next")
        next_action, next_log_prob = self.sampled(nxt)
        next_q = self.target_qvalue_network(nxt.get(keys.observation), self.executed(batch, next_action, ("next",)))
        alpha = self.alpha.view(-1, *[1] * (next_log_prob.dim()))  # [S, 1, 1, 1]
        next_value = (next_q - alpha * next_log_prob.unsqueeze(-1)).min(0)[0]  # [S, n, F, 1]
        return self.value_estimator.value_estimate(batch, next_value=next_value).squeeze(-1)

    def qvalue_loss(self, batch: TensorDictBase) -> torch.Tensor:
        """``sum_q (Q_q(o, a) - target)^2`` per seed's mean ``[S]``."""
        keys = self.tensor_keys
        target = self.value_target(batch)
        action = self.executed(batch, batch.get(keys.action))
        predicted = self.qvalue_network(batch.get(keys.observation), action).squeeze(-1)  # [Q, S, n, F]
        return self.per_seed_mean(functional.mse_loss(predicted, target.expand_as(predicted), reduction="none").sum(0))

    def actor_loss(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``alpha log pi(a | o) - min_q Q_q(o, a)`` (critics' weights detached) per seed's mean, and the
        sample's log-probability (detached)."""
        action, log_prob = self.sampled(batch)
        executed = self.executed(batch, action)
        obs = batch.get(self.tensor_keys.observation)
        min_q = self.qvalue_network(obs, executed, detach=True).min(0)[0].squeeze(-1)  # [S, n, F]
        alpha = self.alpha.view(-1, *[1] * (log_prob.dim() - 1))
        return self.per_seed_mean(alpha * log_prob - min_q), log_prob.detach()

    def forward(self, batch: TensorDictBase) -> TensorDict:
        batch = batch if batch.batch_dims == 2 else batch.unsqueeze(0)  # [S, n]
        loss_qvalue = self.qvalue_loss(batch)  # first, as SACLoss: the target's draws come first
        loss_actor, log_prob = self.actor_loss(batch)
        log_alpha = self.log_alpha.view(-1, *[1] * (log_prob.dim() - 1))
        loss_alpha = self.per_seed_mean(-log_alpha * (log_prob + self.target_entropy))
        out = {"loss_actor": loss_actor, "loss_qvalue": loss_qvalue, "loss_alpha": loss_alpha}
        out |= {"alpha": self.alpha, "entropy": self.per_seed_mean(-log_prob)}
        return TensorDict(out, batch_size=[])
