"""PPO's clipped losses as TorchRL's ``ClipPPOLoss`` computes them, for several seeds at once.

Why not ``ClipPPOLoss`` itself: a batched run (``train.seeds = S``) reads minibatches ``[S, n]``,
and ``ClipPPOLoss`` reduces its diagnostics (clip fraction, KL, ESS, ratios, entropy, explained
variance) over the whole batch, so a seed's logged numbers would mix the seeds', and its
Monte-Carlo entropy draws every seed's sample from torch's one generator. This module is the same
arithmetic (the clipped surrogate on the stored advantage, TorchRL's Monte-Carlo entropy of the
``TanhNormal``, the ``l2`` critic loss, advantage standardization when asked) with every mean
per seed and each seed's entropy sample from its own stream
(:mod:`uavvlc.learn.networks.seed_sampling`); GAE is TorchRL's (``make_value_estimator``).
``tests/learn/algorithms/test_ppo_loss.py`` checks it against ``ClipPPOLoss`` on the same minibatch: every
output and every gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch.nn import functional
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators
from torchrl.objectives.value import GAE

from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.networks.seed_sampling import rsample_and_log_prob
from uavvlc.learn.networks.stacked import seed_means

FLOAT32_RESOLUTION = torch.finfo(torch.float).resolution  # TorchRL's floor of the advantage's scale


class SeedClipPPOLoss(LossModule):
    """PPO's losses and diagnostics per seed; see the module docstring."""

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads a transition (``set_keys`` changes them)."""

        action: NestedKey = ("agents", "action")
        sample_log_prob: NestedKey = ("agents", "action_log_prob")
        advantage: NestedKey = ("agents", "advantage")
        value_target: NestedKey = ("agents", "value_target")
        value: NestedKey = ("agents", "state_value")
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = ("agents", "done")
        terminated: NestedKey = ("agents", "terminated")

    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.GAE

    def __init__(
        self,
        actor_network,
        critic_network,
        *,
        clip_epsilon: float,
        entropy_coeff: float,
        critic_coeff: float,
        normalize_advantage: bool = False,
        seeds: int = 1,
        streams: BlockGenerator | None = None,
    ):
        super().__init__()
        self.actor_network, self.critic_network = actor_network, critic_network
        self.seeds, self.streams = seeds, streams  # streams: each seed's entropy draws (None: torch's global)
        self.normalize_advantage = normalize_advantage
        # 0-dim buffers in the networks' dtype, as ClipPPOLoss keeps them
        self.register_buffer("clip_epsilon", torch.tensor(clip_epsilon))
        self.register_buffer("entropy_coeff", torch.tensor(entropy_coeff))
        self.register_buffer("critic_coeff", torch.tensor(critic_coeff))

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> SeedClipPPOLoss:
        """TorchRL's GAE on the critic (``gamma``, ``lmbda``), bootstrapping a truncation from it."""
        value_type = value_type or self.default_value_estimator
        if value_type != ValueEstimators.GAE:
            raise NotImplementedError(f"value_type={value_type}: this loss takes GAE advantages")
        self.value_type = value_type
        # LossModule's slot for its estimator (TorchRL's losses fill it so; its setter cannot take a module)
        self._value_estimator = GAE(value_network=self.critic_network, **hyperparams)
        self._forward_value_estimator_keys()
        return self

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        keys = self.tensor_keys
        self.value_estimator.set_keys(
            advantage=keys.advantage,
            value_target=keys.value_target,
            value=keys.value,
            reward=keys.reward,
            done=keys.done,
            terminated=keys.terminated,
        )

    def per_seed(self, value: torch.Tensor) -> torch.Tensor:
        """Each seed's mean ``[S]`` of a batch-first ``[S, ...]`` tensor."""
        return seed_means(value, self.seeds)

    def advantage(self, batch: TensorDictBase) -> torch.Tensor:
        """The stored advantage ``[S, n, F, 1]``, standardized per seed when asked."""
        advantage = batch.get(self.tensor_keys.advantage)
        if not self.normalize_advantage or advantage[0].numel() <= 1:
            return advantage
        dims = tuple(range(1, advantage.dim()))
        mean, std = advantage.mean(dims, keepdim=True), advantage.std(dims, keepdim=True)
        return (advantage - mean) / std.clamp_min(FLOAT32_RESOLUTION)

    def forward(self, batch: TensorDictBase) -> TensorDict:
        batch = batch if batch.batch_dims == 2 else batch.unsqueeze(0)  # [S, n]
        keys, out = self.tensor_keys, {}
        advantage = self.advantage(batch)
        dist = self.actor_network.get_dist(batch.select(*self.actor_network.in_keys))
        log_prob = dist.log_prob(batch.get(keys.action))
        previous = batch.get(keys.sample_log_prob)
        log_weight = (log_prob - previous).unsqueeze(-1)  # [S, n, F, 1]
        with torch.no_grad():  # effective sample size, per agent of each seed (the batch on dim 1)
            lw = log_weight.squeeze(-1)
            ess = (2 * lw.logsumexp(1) - (2 * lw).logsumexp(1)).exp() / log_weight.shape[1]
        clipped = log_weight.clamp((-self.clip_epsilon).log1p(), self.clip_epsilon.log1p())
        gain = torch.stack([log_weight.exp() * advantage, clipped.exp() * advantage], -1).min(dim=-1).values
        out["loss_objective"] = self.per_seed(-gain)
        out["clip_fraction"] = self.per_seed((clipped != log_weight).to(log_weight.dtype))
        out["kl_approx"] = self.per_seed((previous - log_prob).unsqueeze(-1).detach())
        _, sampled_log_prob = rsample_and_log_prob(dist, self.streams, (1,))  # TorchRL's Monte-Carlo entropy
        entropy = -sampled_log_prob.mean(0).unsqueeze(-1)
        out["entropy"] = self.per_seed(entropy.detach())
        out["loss_entropy"] = self.per_seed(-self.entropy_coeff * entropy)
        out.update(self.critic_terms(batch))
        out["ESS"] = self.per_seed(ess)
        with torch.no_grad():
            ratio = log_weight.exp()
            out["max_ratio"] = ratio.reshape(self.seeds, -1).amax(1)
            out["mean_ratio"] = self.per_seed(ratio)
        return TensorDict(out, batch_size=[])

    def critic_terms(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """``critic_coeff (V(o) - value_target)^2`` per seed, and the critic's explained variance."""
        keys = self.tensor_keys
        target = batch.get(keys.value_target)
        value = self.critic_network(batch.select(*self.critic_network.in_keys)).get(keys.value)
        loss = self.critic_coeff * functional.mse_loss(target, value, reduction="none")
        with torch.no_grad():  # per agent of each seed, over the batch (dim 1)
            eps = torch.finfo(target.dtype).eps
            residual = torch.var(target - value, correction=0, dim=1)
            total = torch.var(target, correction=0, dim=1)
            explained = 1.0 - residual / (total + eps)
        return {"loss_critic": self.per_seed(loss), "explained_variance": self.per_seed(explained)}
