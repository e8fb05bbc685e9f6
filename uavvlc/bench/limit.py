"""The eager limit: each algorithm's update in plain torch, with stacked weights.

The same computation as the project's update (``uavvlc.learn``), written with nothing between
the arithmetic and torch: weights are lists of raw ``[G, in, out]`` tensors run with
``torch.baddbmm``, batches are raw tensors indexed at random, targets are ``lerp_``-ed lists, one
fused Adam per side. No module calls, no TensorDicts, no value estimator. What the project's
update costs above this is its overhead; ``python -m uavvlc.bench train`` prints the ratio.

:meth:`EagerLimit.from_loss` copies a project loss's weights (shared initialization), so that
``tests/bench/test_limit.py`` can check both give the same losses and weights on the same
batches.
"""

from __future__ import annotations

import itertools

import torch

from uavvlc.learn.algorithms.ddpg import DdpgConfig
from uavvlc.learn.config import TrainConfig

BATCH_KEYS = {
    "obs": ("agents", "observation"),
    "action": ("agents", "action"),
    "next_obs": ("next", "agents", "observation"),
    "reward": ("next", "agents", "reward"),
    "global_reward": ("next", "global_reward"),
    "agent_terminated": ("next", "agents", "terminated"),
    "terminated": ("next", "terminated"),
}


def mlp(x: torch.Tensor, weights: list[torch.Tensor], biases: list[torch.Tensor]) -> torch.Tensor:
    """``[G, N, in] -> [G, N, out]``, ReLU between layers."""
    for i, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
        x = torch.baddbmm(bias, x, weight)
        if i < len(weights) - 1:
            x = x.relu()
    return x


def mlp_first_member(x: torch.Tensor, weights: list[torch.Tensor], biases: list[torch.Tensor]) -> torch.Tensor:
    """Member 0 alone on ``[..., in]``, its weights detached."""
    shape = x.shape[:-1]
    x = x.reshape(-1, x.shape[-1])
    for i, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
        x = torch.addmm(bias[0, 0].detach(), x, weight[0].detach())
        if i < len(weights) - 1:
            x = x.relu()
    return x.view(*shape, -1)


class Net:
    """Raw weights of ``G`` stacked MLPs, online and target."""

    def __init__(self, weights: list[torch.Tensor], biases: list[torch.Tensor]):
        self.weights = [w.detach().clone().requires_grad_(True) for w in weights]
        self.biases = [b.detach().clone().requires_grad_(True) for b in biases]
        self.target_weights = [w.detach().clone() for w in weights]
        self.target_biases = [b.detach().clone() for b in biases]

    @classmethod
    def random(cls, sizes: list[int], members: int) -> Net:
        weights, biases = [], []
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = fan_in**-0.5
            weights.append(torch.empty(members, fan_in, fan_out).uniform_(-bound, bound))
            biases.append(torch.empty(members, 1, fan_out).uniform_(-bound, bound))
        return cls(weights, biases)

    def params(self) -> list[torch.Tensor]:
        return self.weights + self.biases

    def pairs(self):
        return zip(self.target_weights + self.target_biases, self.weights + self.biases, strict=True)

    def __call__(self, x, target=False, detach=False):
        if target:
            return mlp(x, self.target_weights, self.target_biases)
        if detach:
            return mlp(x, [w.detach() for w in self.weights], [b.detach() for b in self.biases])
        return mlp(x, self.weights, self.biases)


class EagerLimit:
    """One algorithm's update (critic every call, actor and targets every ``policy_delay``)."""

    def __init__(self, algo: DdpgConfig, hp: TrainConfig, n_agents: int, obs_dim: int, act_dim: int, nets=None):
        self.algo, self.hp, self.F = algo, hp, n_agents
        self.obs_dim, self.act_dim = obs_dim, act_dim
        if nets is None:
            nets = self._random_nets()
        self.actor, self.local, self.global_ = nets
        self.actor_optim = torch.optim.Adam(self.actor.params(), lr=hp.lr_actor, fused=True)
        critic_params = self.local.params() + (self.global_.params() if self.global_ else [])
        self.critic_optim = torch.optim.Adam(critic_params, lr=hp.lr_critic, fused=True)
        self.updates = 0

    def _random_nets(self):
        F, O, A, hp = self.F, self.obs_dim, self.act_dim, self.hp
        joint_in = F * (O + A)
        if self.algo.critic == "joint":
            actor = Net.random([F * O, *hp.actor_hidden, F * A], 1)
            local = Net.random([joint_in, *hp.local_critic_hidden, 1], 1)
        else:
            actor = Net.random([O, *hp.actor_hidden, A], F)
            critic_in = O + A if self.algo.critic == "decentralized" else joint_in
            local = Net.random([critic_in, *hp.local_critic_hidden, 1], F)
        global_ = Net.random([joint_in, *hp.global_critic_hidden, 1], 2) if self.algo.twin_global_critic else None
        return actor, local, global_

    @classmethod
    def from_loss(cls, loss, hp: TrainConfig) -> EagerLimit:
        """The same weights (online and target) as a project loss module."""

        def net(online, target):
            weights, biases = zip(*online.layers(), strict=True)
            copied = Net(list(weights), list(biases))
            copied.target_weights = [w.detach().clone() for w, _ in target.layers()]
            copied.target_biases = [b.detach().clone() for _, b in target.layers()]
            return copied

        online, targets = loss.online_networks(), loss.target_networks()
        nets = [net(online[name].net, targets[name].net) for name in ("actor", "local_critic")]
        nets.append(net(online["global_critic"].net, targets["global_critic"].net) if loss.has_global else None)
        obs_dim = online["actor"].net.weight0.shape[1]
        act_dim = online["actor"].net.layers()[-1][0].shape[-1]
        n_agents = online["local_critic"].n_agents
        if loss.algo.critic == "joint":
            obs_dim, act_dim = obs_dim // n_agents, act_dim // n_agents
        return cls(loss.algo, hp, n_agents, obs_dim, act_dim, nets)

    # the networks --------------------------------------------------------------------------------
    def policy(self, obs, target=False):
        """``[n, F, O]`` -> member-first actions ``[F, n, A]``."""
        if self.algo.critic == "joint":
            out = self.actor(obs.reshape(1, obs.shape[0], -1), target)[0]
            return out.tanh().view(obs.shape[0], self.F, -1).transpose(0, 1)
        return self.actor(obs.transpose(0, 1).contiguous(), target).tanh()

    def local_q(self, obs, action_mf, target=False, detach=False):
        if self.algo.critic == "decentralized":
            return self.local(torch.cat([obs.transpose(0, 1), action_mf], -1), target, detach)
        joint = torch.cat([obs, action_mf.transpose(0, 1)], -1).flatten(1)
        q = self.local(joint.expand(self.local.weights[0].shape[0], *joint.shape), target, detach)
        return q.expand(self.F, *q.shape[1:])

    def substituted(self, obs, action, own_mf):
        eye = torch.eye(self.F, dtype=torch.bool).view(self.F, 1, self.F, 1)
        own = torch.cat([obs.transpose(0, 1), own_mf], -1).unsqueeze(2)
        return torch.where(eye, own, torch.cat([obs, action], -1).unsqueeze(0)).flatten(-2)

    # the update ------------------------------------------------------------------------------------
    def sample(self, storage: dict[str, torch.Tensor], num_batches: int = 1) -> list[dict[str, torch.Tensor]]:
        """``num_batches`` batches drawn uniformly with replacement, in one draw."""
        index = torch.randint(storage["obs"].shape[0], (num_batches * self.hp.batch_size,))
        drawn = {key: value[index].split(self.hp.batch_size) for key, value in storage.items()}
        return [{key: parts[i] for key, parts in drawn.items()} for i in range(num_batches)]

    def run(self, storage: dict[str, torch.Tensor], num_updates: int) -> None:
        for batch in self.sample(storage, num_updates):
            self.step(batch)

    def critic_losses(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        gamma = self.hp.gamma
        with torch.no_grad():
            next_action = self.policy(b["next_obs"], target=True)
            reward = b["reward"].transpose(0, 1)  # [F, n, 1]
            if self.algo.critic == "joint":
                reward = reward.sum(0, keepdim=True).expand_as(reward)
            not_done = (~b["agent_terminated"]).float().transpose(0, 1)  # [F, n, 1]
            y_local = reward + gamma * not_done * self.local_q(b["next_obs"], next_action, target=True)
            if self.global_:
                not_done = (~b["terminated"]).float()  # [n, 1]
                next_action = next_action.transpose(0, 1)
                noise = (torch.randn_like(next_action) * self.algo.target_noise).clamp(
                    -self.algo.target_noise_clip, self.algo.target_noise_clip
                )
                smoothed = (next_action + noise).clamp(-1, 1)
                q_next = self.global_(torch.cat([b["next_obs"], smoothed], -1).flatten(1).expand(2, -1, -1), True)
                y_global = b["global_reward"] + gamma * not_done * q_next.amin(0)
        losses = {"loss_local_critic": (self.local_q(b["obs"], b["action"].transpose(0, 1)) - y_local).pow(2).mean()}
        if self.global_:
            q = self.global_(torch.cat([b["obs"], b["action"]], -1).flatten(1).expand(2, -1, -1))
            losses["loss_global_critic"] = (q - y_global).pow(2).mean((1, 2)).sum()
        return losses

    def actor_loss(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        own = self.policy(b["obs"])
        if self.algo.critic == "centralized" or self.global_:
            rows = self.substituted(b["obs"], b["action"], own)
        if self.algo.critic == "centralized":
            value = self.local(rows, detach=True)
        else:
            value = self.local_q(b["obs"], own, detach=True)
        if self.global_:
            value = value + mlp_first_member(rows, self.global_.weights, self.global_.biases)
        return -value.mean()

    def step(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        losses = self.critic_losses(b)
        self.critic_optim.zero_grad(set_to_none=True)
        sum(losses.values()).backward()
        self.critic_optim.step()
        self.updates += 1
        if self.updates % self.algo.policy_delay:
            return losses
        losses["loss_actor"] = self.actor_loss(b)
        self.actor_optim.zero_grad(set_to_none=True)
        losses["loss_actor"].backward()
        self.actor_optim.step()
        with torch.no_grad():
            for net in (self.actor, self.local, self.global_):
                for target, online in net.pairs() if net else ():
                    target.lerp_(online, self.hp.tau)
        return losses


def storage_from(data) -> dict[str, torch.Tensor]:
    """The transitions of a tensordict ``[n]`` as raw contiguous tensors, for :meth:`EagerLimit.sample`."""
    return {name: data.get(key).contiguous() for name, key in BATCH_KEYS.items() if key in data.keys(True)}
