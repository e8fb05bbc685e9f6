"""The algorithm's networks and loss, its optimizers, and one training update (SPEC 8)."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase

from uavvlc.env.actions import ControlSplit
from uavvlc.learn.config import AlgoConfig, TrainConfig
from uavvlc.learn.loss import MultiAgentDDPGLoss, SoftTargetUpdate
from uavvlc.learn.models import make_actor, make_global_critic, make_local_critic


class NonFiniteLoss(RuntimeError):
    """A loss is NaN or infinite; raised before the optimizer step it would poison."""


def build_loss(
    env, algo: AlgoConfig, hp: TrainConfig, split: ControlSplit | None = None, bc_weight: float = 0.0
) -> MultiAgentDDPGLoss:
    """The algorithm's actor and critics, wrapped in the one loss module.

    ``env``: the env the actors act in (under partial control [D15] a
    :class:`~uavvlc.learn.transforms.ControlledEnv`, whose action spec is the agents' part, and
    ``split`` says which part that is)."""
    actor = make_actor(env, hp.actor_hidden, joint=algo.critic == "joint")
    local_critic = make_local_critic(env, hp.local_critic_hidden, algo.critic)
    global_critic = make_global_critic(env, hp.global_critic_hidden) if algo.twin_global_critic else None
    twin = make_local_critic(env, hp.local_critic_hidden, algo.critic) if algo.twin_local_critic else None
    return MultiAgentDDPGLoss(
        actor,
        local_critic,
        global_critic,
        algo,
        gamma=hp.gamma,
        local_critic_twin=twin,
        saturation_penalty=hp.actor_saturation_penalty,
        split=split,
        bc_weight=bc_weight,
        n_step=hp.n_step,
    )


def make_optimizers(loss: MultiAgentDDPGLoss, hp: TrainConfig) -> tuple[torch.optim.Adam, torch.optim.Adam]:
    """Adam for the actors and one Adam for all critics (one backward, one step), fused kernels."""
    device = torch.device(hp.device)
    fused = device.type in ("cpu", "cuda")
    return (
        torch.optim.Adam(loss.actor_parameters(), lr=hp.lr_actor, fused=fused),
        torch.optim.Adam(loss.critic_parameters(), lr=hp.lr_critic, fused=fused),
    )


class Updater:
    """One critic update per call; every ``policy_delay``-th call also the actors and the targets."""

    def __init__(self, loss: MultiAgentDDPGLoss, algo: AlgoConfig, hp: TrainConfig, demonstrations=None):
        self.loss = loss
        self.demonstrations = demonstrations  # a replay buffer of demonstrations (behaviour cloning), or None
        self.policy_delay = algo.policy_delay
        self.batch_size = hp.batch_size
        self.actor_optim, self.critic_optim = make_optimizers(loss, hp)
        self.target_update = SoftTargetUpdate(loss, tau=hp.tau)
        self.updates = 0

    def run(self, buffer, num_updates: int, should_stop=None) -> tuple[TensorDict | None, int]:
        """Up to ``num_updates`` updates on batches of ``train.batch_size`` from ``buffer`` (a replay
        buffer built without a batch size); the last update's outputs (None if none) and the number
        done (fewer when ``should_stop()`` turns true: it is asked before each update).

        The batches are drawn in one ``buffer.sample`` of ``num_updates * batch_size`` and split:
        the buffer does not change between the updates, and its sampler draws indices
        independently and uniformly, so this is the same as one sample per update, at one
        sampling call's cost (about 0.2 ms, 5-10% of an update at the quick sizes).
        """
        if num_updates < 1:
            return None, 0
        critic_terms = actor_terms = None
        done = 0
        for batch in buffer.sample(num_updates * self.batch_size).split(self.batch_size):
            if should_stop is not None and should_stop():
                break
            critic_terms, stepped = self.update(batch)
            actor_terms = stepped if stepped is not None else actor_terms
            done += 1
        if critic_terms is None:
            return None, done
        return (critic_terms if actor_terms is None else critic_terms.update(actor_terms)), done

    def step(self, batch: TensorDictBase) -> TensorDict:
        """Update on ``batch``; returns the loss module's outputs (tensors, not synced: see
        :func:`summarize`): the critics' and, when the actors were stepped, the actors'."""
        critic_terms, actor_terms = self.update(batch)
        return critic_terms if actor_terms is None else critic_terms.update(actor_terms)

    def update(self, batch: TensorDictBase) -> tuple[TensorDict, TensorDict | None]:
        """:meth:`step`, its two outputs apart (the actors' None when they were not stepped)."""
        critic_terms = self.loss.critic_loss(batch)
        total = critic_terms["loss_local_critic"]
        if self.loss.has_global:
            total = total + critic_terms["loss_global_critic"]
        _check_finite(total, critic_terms)
        self.critic_optim.zero_grad(set_to_none=True)
        total.backward()
        self.critic_optim.step()
        self.updates += 1
        if self.updates % self.policy_delay:
            return critic_terms, None
        demonstrations = None if self.demonstrations is None else self.demonstrations.sample(self.batch_size)
        actor_terms = self.loss.actor_loss(batch, demonstrations)
        _check_finite(actor_terms["loss_actor"], actor_terms)
        self.actor_optim.zero_grad(set_to_none=True)
        actor_terms["loss_actor"].backward()
        self.actor_optim.step()
        self.target_update.step()
        return critic_terms, actor_terms

    def state_dict(self) -> dict:
        return {
            "actor_optim": self.actor_optim.state_dict(),
            "critic_optim": self.critic_optim.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.updates = int(state["updates"])


def summarize(terms: TensorDict) -> dict[str, float]:
    """Means of an update's outputs as floats (one sync per entry: for the logged updates)."""
    return {key: value.float().mean().item() for key, value in terms.items()}


def _check_finite(total: torch.Tensor, terms: TensorDict) -> None:
    """Raise naming the non-finite loss; one sync of the sum on the common path."""
    if math.isfinite(total.item()):
        return
    for key, value in terms.items():
        if key.startswith("loss_") and not bool(torch.isfinite(value)):
            raise NonFiniteLoss(f"{key} is {value.item()}")
