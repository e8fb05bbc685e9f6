"""The naive baseline of ``python -m uavvlc.bench train``: a straightforward per-agent loop.

One ``nn.Sequential`` per agent and critic, Python loops over agents, one optimizer per network,
targets as deep copies: what a first implementation of the same algorithm would look like.
"""

from __future__ import annotations

import copy

import torch
from torch import nn


class NaiveUpdate:
    """The straightforward baseline: one ``nn.Sequential`` per agent and critic, Python loops over
    agents, one optimizer per network, targets as deep copies. Same algorithm, same sizes."""

    def __init__(self, algo, hp, n_agents: int, obs_dim: int, act_dim: int):
        def mlp(inputs, outputs, hidden, tanh=False):
            layers, width = [], inputs
            for size in hidden:
                layers += [nn.Linear(width, size), nn.ReLU()]
                width = size
            layers.append(nn.Linear(width, outputs))
            return nn.Sequential(*layers, *([nn.Tanh()] if tanh else []))

        self.algo, self.hp, self.F = algo, hp, n_agents
        joint_in = n_agents * (obs_dim + act_dim)
        if algo.critic == "joint":
            self.actors = [mlp(n_agents * obs_dim, n_agents * act_dim, hp.actor_hidden, tanh=True)]
            self.critics = [mlp(joint_in, 1, hp.local_critic_hidden)]
        else:
            self.actors = [mlp(obs_dim, act_dim, hp.actor_hidden, tanh=True) for _ in range(n_agents)]
            critic_in = obs_dim + act_dim if algo.critic == "decentralized" else joint_in
            self.critics = [mlp(critic_in, 1, hp.local_critic_hidden) for _ in range(n_agents)]
        self.globals = [mlp(joint_in, 1, hp.global_critic_hidden) for _ in range(2)] if algo.twin_global_critic else []
        nets = self.actors + self.critics + self.globals
        self.targets = {id(net): copy.deepcopy(net) for net in nets}
        self.optims = {id(net): torch.optim.Adam(net.parameters(), lr=1e-3) for net in nets}
        self.updates = 0

    def _act(self, obs, target=False):
        pick = (lambda net: self.targets[id(net)]) if target else (lambda net: net)
        if self.algo.critic == "joint":
            return pick(self.actors[0])(obs.flatten(1)).view(obs.shape[0], self.F, -1)
        return torch.stack([pick(actor)(obs[:, f]) for f, actor in enumerate(self.actors)], 1)

    def _q(self, net, obs, action, f, local=True):
        if self.algo.critic == "decentralized" and local:
            return net(torch.cat([obs[:, f], action[:, f]], -1))
        return net(torch.cat([obs.flatten(1), action.flatten(1)], -1))

    def step(self, batch) -> None:
        obs, action = batch["agents", "observation"], batch["agents", "action"]
        next_obs, reward = batch["next", "agents", "observation"], batch["next", "agents", "reward"]
        gamma = self.hp.gamma
        with torch.no_grad():
            next_action = self._act(next_obs, target=True)
        for f, critic in enumerate(self.critics):
            with torch.no_grad():
                r = reward.sum(1) if self.algo.critic == "joint" else reward[:, f]
                y = r + gamma * self._q(self.targets[id(critic)], next_obs, next_action, f)
            loss = (self._q(critic, obs, action, f) - y).pow(2).mean()
            self.optims[id(critic)].zero_grad()
            loss.backward()
            self.optims[id(critic)].step()
        if self.globals:
            with torch.no_grad():
                noise = (torch.randn_like(next_action) * 0.2).clamp(-0.5, 0.5)
                smoothed = (next_action + noise).clamp(-1, 1)
                q_next = torch.minimum(
                    *(self._q(self.targets[id(g)], next_obs, smoothed, 0, local=False) for g in self.globals)
                )
                y = batch["next", "global_reward"] + gamma * q_next
            for g in self.globals:
                loss = (self._q(g, obs, action, 0, local=False) - y).pow(2).mean()
                self.optims[id(g)].zero_grad()
                loss.backward()
                self.optims[id(g)].step()
        self.updates += 1
        if self.updates % self.algo.policy_delay:
            return
        for f, actor in enumerate(self.actors):
            policy = self._act(obs) if self.algo.critic == "joint" else actor(obs[:, f])
            joint = policy.view_as(action) if self.algo.critic == "joint" else action.clone()
            if self.algo.critic != "joint":
                joint[:, f] = policy
            critic = self.critics[f]
            value = self._q(critic, obs, joint, f)
            if self.globals:
                value = value + self._q(self.globals[0], obs, joint, f, local=False)
            self.optims[id(actor)].zero_grad()
            (-value.mean()).backward()
            self.optims[id(actor)].step()
        with torch.no_grad():
            for net in self.actors + self.critics + self.globals:
                for p, tp in zip(net.parameters(), self.targets[id(net)].parameters(), strict=True):
                    tp.lerp_(p, self.hp.tau)
