"""PPO on TorchRL's ``ClipPPOLoss`` with GAE: ``mappo`` (centralised critics ``V_f(o_1..F)``) and
``ippo`` (``V_f(o_f)``), as BenchMARL's mappo and ippo and TorchRL's
``sota-implementations/multiagent/mappo_ippo.py`` build them.

Per UAV a TanhNormal actor and a state-value critic on the agents' own reward ``r_f``. On-policy:
it collects with its own samples from the first frame (no uniform random decisions), keeps the
frames of one rollout (``algo.rollout_frames`` frames of every scenario, in time order), and once
it is in computes GAE (``train.gamma``, ``algo.lmbda``; an episode's truncation bootstraps from the
critic) on the whole rollout, then ``algo.epochs`` passes over it in shuffled minibatches of
``algo.minibatch_size`` decisions (TorchRL's losses summed, one backward, the gradient clipped to
``algo.max_grad_norm``, one Adam step with ``train.lr_actor`` and ``train.lr_critic``), and drops it.
A round is not split by a signal (it is short); a checkpoint holds the rollout collected so far.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from uavvlc.learn.algorithms.base import Algorithm
from uavvlc.learn.algorithms.summed_update import SummedLossUpdater, mean_action_norm
from uavvlc.learn.networks.ddpg import ACTION
from uavvlc.learn.networks.probabilistic import ACTION_LOG_PROB, STATE_VALUE, make_probabilistic_actor, make_v_critic
from uavvlc.learn.networks.stacked import scale_output_layer

REWARD, DONE, TERMINATED = ("agents", "reward"), ("agents", "done"), ("agents", "terminated")
ADVANTAGE, VALUE_TARGET = ("agents", "advantage"), ("agents", "value_target")
LOSSES = ("loss_objective", "loss_critic", "loss_entropy")


class PpoFamily(Algorithm):
    """mappo and ippo; see the module docstring."""

    on_policy = True
    checkpoint_keys = ("loss", "updater", "rollout")

    def __init__(self, run, env, anneal_frames: int, seeds: list[int] | None = None):
        super().__init__(run, env, anneal_frames, seeds)
        self.loss = self._make_loss()
        groups = [
            {"params": list(self.loss.actor_network_params.values(True, True)), "lr": self.hp.lr_actor},
            {"params": list(self.loss.critic_network_params.values(True, True)), "lr": self.hp.lr_critic},
        ]
        self.updater = SummedLossUpdater(groups, self.algo.max_grad_norm, env.device, [run.seed])
        self.rollout: list[TensorDictBase] = []  # this round's frames [B, K] each, in time order

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_probabilistic_actor(env, run.train.actor_hidden)

    def _make_loss(self) -> ClipPPOLoss:
        algo, hp = self.algo, self.hp
        actor = make_probabilistic_actor(self.env, hp.actor_hidden)
        if self.actor_scale != 1.0:  # a residual design's start near zero
            scale_output_layer(actor, self.actor_scale)
        critic = make_v_critic(self.env, hp.local_critic_hidden, algo.centralised_critic, self.critic_layer_norm)
        loss = ClipPPOLoss(
            actor_network=actor,
            critic_network=critic,
            clip_epsilon=algo.clip_epsilon,
            entropy_coeff=algo.entropy_coef,
            critic_coeff=algo.critic_coef,
            loss_critic_type="l2",
            normalize_advantage=algo.normalize_advantage,
        )
        loss.set_keys(
            reward=REWARD,
            action=ACTION,
            value=STATE_VALUE,
            sample_log_prob=ACTION_LOG_PROB,
            done=DONE,
            terminated=TERMINATED,
            advantage=ADVANTAGE,
            value_target=VALUE_TARGET,
        )
        loss.make_value_estimator(ValueEstimators.GAE, gamma=hp.gamma, lmbda=algo.lmbda)
        return loss

    # -- the policies ----------------------------------------------------------------------------
    @property
    def actor(self):
        return self.loss.actor_network

    def collection_policy(self):
        return self.loss.actor_network

    def random_decisions(self) -> int:
        return 0  # on-policy: every decision from the policy, with its log-probability

    # -- the rollout and its round of updates -----------------------------------------------------
    def extend(self, stored: TensorDictBase) -> None:
        self.rollout.append(stored)

    @property
    def minibatches(self) -> int:
        """Minibatches per epoch: a rollout's decisions over ``algo.minibatch_size`` (at least one)."""
        decisions = self.algo.rollout_frames * self.env.batch_size[0] * self.run.scenario.decisions_per_frame
        return max(1, decisions // self.algo.minibatch_size)

    def due_updates(self, progress, decisions_per_frame: int) -> int | None:
        """A round once the rollout is in: ``epochs`` passes of :attr:`minibatches` updates."""
        if len(self.rollout) < self.algo.rollout_frames:
            return None
        return self.algo.epochs * self.minibatches

    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """The round: GAE over the rollout ``[B, T]``, then the epochs (``due`` updates); the
        rollout is dropped (the next one comes from the updated policy)."""
        data = torch.cat(self.rollout, dim=1)
        with torch.no_grad():
            self.loss.value_estimator(
                data, params=self.loss.critic_network_params, target_params=self.loss.target_critic_network_params
            )
        flat = data.reshape(-1)
        size = min(self.algo.minibatch_size, flat.numel())
        terms = None
        for _ in range(self.algo.epochs):
            order = torch.randperm(flat.numel(), device=flat.device)
            for part in order[: self.minibatches * size].split(size):
                terms = self.step(flat[part])
        self.rollout = []
        return terms, due

    def step(self, batch: TensorDictBase) -> TensorDictBase:
        """One update on a minibatch; the loss's outputs (detached)."""
        out = self.loss(batch)
        total = sum(out[key] for key in LOSSES if key in out.keys())
        if self.action_penalty:
            out["loss_action"] = self.action_penalty * mean_action_norm(self.loss.actor_network, batch)
            total = total + out["loss_action"]
        self.updater.step(total, out)
        return out.detach()

    @property
    def updates(self) -> int:
        return self.updater.updates

    # -- checkpoints -----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        rollout = None if not self.rollout else torch.cat(self.rollout, dim=1).to_dict()
        return {"loss": self.loss.state_dict(), "updater": self.updater.state_dict(), "rollout": rollout}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.updater.load_state_dict(state["updater"])
        rollout, frames = state["rollout"], self.run.scenario.decisions_per_frame
        self.rollout = []
        if rollout is not None:
            data = TensorDict(rollout).auto_batch_size_(batch_dims=2)  # [B, frames K]
            self.rollout = list(data.split(frames, dim=1))
