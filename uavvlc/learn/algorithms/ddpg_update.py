"""The algorithm's networks and loss, its optimizers, and one training update (SPEC 8).

A batched run (``train.seeds = S``): one loss over the seeds' stacked networks, one fused Adam
over per-seed views of the stacked parameters (:class:`~uavvlc.learn.networks.seed_parameters.SeedParameters`:
each seed's parameters its own tensors, as a run of its own has them), and each seed's batch drawn
from its own replay buffer in its own random stream.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from uavvlc.env.actions import ControlSplit
from uavvlc.learn.algorithms.base import check_finite
from uavvlc.learn.algorithms.ddpg_loss import MultiAgentDDPGLoss, SoftTargetUpdate
from uavvlc.learn.config import DdpgConfig, TrainConfig
from uavvlc.learn.networks.ddpg import make_actor, make_global_critic, make_local_critic
from uavvlc.learn.networks.seed_parameters import SeedParameters
from uavvlc.learn.networks.stacked import scale_output_layer, seed_means


def build_loss(
    env,
    algo: DdpgConfig,
    hp: TrainConfig,
    split: ControlSplit | None = None,
    bc_weight: float = 0.0,
    seeds: int = 1,
    noise_generator=None,
    actor_scale: float = 1.0,
    action_penalty: float = 0.0,
    critic_layer_norm: bool = False,
    bc_alpha: float | None = None,
) -> MultiAgentDDPGLoss:
    """The algorithm's actor and critics, wrapped in the one loss module.

    ``env``: the env the actors act in (under partial control [D15] a
    :class:`~uavvlc.learn.designs.env.ControlledEnv`, whose action spec is the agents' part, and
    ``split`` says which part that is). ``seeds``: that many runs' networks stacked (their weights
    as initialized here are overwritten by the seeds' own, see ``uavvlc.learn.networks.seed_state``);
    ``noise_generator``: the seeds' streams for the target smoothing (None: torch's global).
    ``actor_scale``: the actor's last layer scaled by it (a residual design's start near zero);
    ``action_penalty``: lambda of the actor loss's ``lambda mean ||a||^2``; ``critic_layer_norm``:
    LayerNorm in every critic (RLPD); ``bc_alpha``: TD3+BC's normalised weight of the Q term."""
    actor = make_actor(env, hp.actor_hidden, joint=algo.critic == "joint", seeds=seeds)
    if actor_scale != 1.0:
        scale_output_layer(actor, actor_scale)
    norm = {"seeds": seeds, "layer_norm": critic_layer_norm}
    local_critic = make_local_critic(env, hp.local_critic_hidden, algo.critic, **norm)
    global_critic = make_global_critic(env, hp.global_critic_hidden, **norm) if algo.twin_global_critic else None
    twin = make_local_critic(env, hp.local_critic_hidden, algo.critic, **norm) if algo.twin_local_critic else None
    return MultiAgentDDPGLoss(
        actor,
        local_critic,
        global_critic,
        algo,
        gamma=hp.gamma,
        local_critic_twin=twin,
        saturation_penalty=hp.actor_saturation_penalty,
        action_penalty=action_penalty,
        split=split,
        bc_weight=bc_weight,
        bc_alpha=bc_alpha,
        n_step=hp.n_step,
        noise_generator=noise_generator,
    )


def make_optimizers(
    loss: MultiAgentDDPGLoss, hp: TrainConfig
) -> tuple[torch.optim.Adam, torch.optim.Adam, SeedParameters | None, SeedParameters | None]:
    """Adam for the actors and one Adam for all critics (one backward, one step), fused kernels.

    A batched run's optimizers step the seeds' views of the stacked parameters (the fused kernel
    then rounds every seed's numbers as it rounds a run of one seed's); they are returned too
    (None for one seed)."""
    device = torch.device(hp.device)
    fused = device.type in ("cpu", "cuda")
    actor, critic = loss.actor_parameters(), loss.critic_parameters()
    views = (None, None)
    if loss.seeds > 1:
        views = (SeedParameters(actor, loss.seeds), SeedParameters(critic, loss.seeds))
        actor, critic = views[0].parameters(), views[1].parameters()
    return (
        torch.optim.Adam(actor, lr=hp.lr_actor, fused=fused),
        torch.optim.Adam(critic, lr=hp.lr_critic, fused=fused),
        *views,
    )


class Updater:
    """One critic update per call; every ``policy_delay``-th call also the actors and the targets.

    ``streams``: a batched run's per-seed random streams (a
    :class:`~uavvlc.env.streams.BlockGenerator`), from which each seed's batches are drawn;
    ``names``: the seeds, to name one whose loss is not finite.
    """

    def __init__(
        self,
        loss: MultiAgentDDPGLoss,
        algo: DdpgConfig,
        hp: TrainConfig,
        demonstrations=None,
        streams=None,
        names=None,
        burn_in: int = 0,
    ):
        self.loss = loss
        self.seeds, self.streams = loss.seeds, streams
        self.names = list(names) if names is not None else list(range(loss.seeds))
        # a replay buffer of demonstrations (behaviour cloning; a batched run: one per seed), or None
        self.demonstrations = demonstrations
        self.policy_delay = algo.policy_delay
        self.burn_in = burn_in  # updates of the critics alone (the actors frozen) first
        self.batch_size = hp.batch_size
        self.actor_optim, self.critic_optim, self.actor_views, self.critic_views = make_optimizers(loss, hp)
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
        batches = self.sample(buffer, num_updates * self.batch_size)
        for batch in batches.split(self.batch_size, dim=batches.batch_dims - 1):
            if should_stop is not None and should_stop():
                break
            critic_terms, stepped = self.update(batch)
            actor_terms = stepped if stepped is not None else actor_terms
            done += 1
        if critic_terms is None:
            return None, done
        return (critic_terms if actor_terms is None else critic_terms.update(actor_terms)), done

    def sample(self, buffer, size: int) -> TensorDictBase:
        """``size`` transitions ``[size]`` of ``buffer``; of a batched run's buffers (a list, one
        per seed) ``[S, size]``, seed k's from its buffer in its stream."""
        if not isinstance(buffer, list | tuple):
            return buffer.sample(size)
        if self.streams is None:
            return torch.stack([one.sample(size) for one in buffer])
        parts = []
        for block, one in enumerate(buffer):
            with self.streams.as_global(block):
                parts.append(one.sample(size))
        return torch.stack(parts)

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
        self._check_finite(total, critic_terms)
        self._step(self.critic_optim, self.critic_views, total)
        self.updates += 1
        if self.updates % self.policy_delay:
            return critic_terms, None
        if self.updates <= self.burn_in:  # critic burn-in: the actors frozen, the targets follow the critics
            self.target_update.step()
            return critic_terms, None
        demonstrations = None if self.demonstrations is None else self.sample(self.demonstrations, self.batch_size)
        actor_terms = self.loss.actor_loss(batch, demonstrations)
        self._check_finite(actor_terms["loss_actor"], actor_terms)
        self._step(self.actor_optim, self.actor_views, actor_terms["loss_actor"])
        self.target_update.step()
        return critic_terms, actor_terms

    @staticmethod
    def _step(optimizer: torch.optim.Adam, views: SeedParameters | None, loss: torch.Tensor) -> None:
        """Backward through ``loss`` (a batched run's ``[S]``: their sum, so each seed's weights get
        exactly its own loss's gradient) and the optimizer's step."""
        if views is None:
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
        else:
            views.zero_grad()
            loss.sum().backward()
            views.share_grads()
        optimizer.step()

    def _check_finite(self, total: torch.Tensor, terms: TensorDict) -> None:
        """Raise naming the non-finite loss (and its seed, in a batched run)."""
        check_finite(total, terms, self.names)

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


def summarize_seeds(terms: TensorDict, seeds: int, expanded: tuple[str, ...] = ()) -> list[dict[str, float]]:
    """:func:`summarize` per seed of a batched run's update outputs (every entry seed-major on dim 0:
    losses ``[S]``, member-first ``[S F, ...]``, batch-first ``[S, ...]``), one sync per entry.

    ``expanded``: entries a single run holds as one value expanded to every agent (ddpg's joint
    critic, :attr:`~uavvlc.learn.algorithms.ddpg_loss.MultiAgentDDPGLoss.expanded_outputs`), which the stacked one
    holds copied: each seed's block is expanded again from its first row, so that its mean sums in
    a single run's order."""
    means = {}
    for key, value in terms.items():
        value = value.float()
        if key in expanded:
            blocks = [block[:1].expand_as(block) for block in value.chunk(seeds)]
            means[key] = torch.stack([block.mean() for block in blocks]).tolist()
        else:
            means[key] = seed_means(value, seeds).tolist()
    return [{key: values[k] for key, values in means.items()} for k in range(seeds)]
