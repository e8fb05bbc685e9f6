"""One loss module for the four algorithms of SPEC 8.

What differs between ``modified``, ``maddpg``, ``dec_maddpg`` and ``ddpg`` is only which critics
exist and what each learns (``DdpgConfig``):

- the per-agent critic ``Q_f`` (``local_critic``): decentralized ``Q_f(o_f, a_f)`` or centralized
  ``Q_f(o, a)`` learning ``r_f``, or ddpg's joint ``Q(o, a)`` learning the team sum; DDPG targets
  ``r + gamma Q'(o', pi'(o'))``;
- optionally the twin global critics ``Q_G1, Q_G2(o, a)`` learning ``r_G`` with TD3 targets: the
  min of the twin targets, the target policy smoothed by clipped Gaussian noise;
- optionally (``twin_local_critic``, an extension beyond SPEC 8, off in every algorithm of the
  paper) a twin ``Q_f2`` of each per-agent critic, with the same TD3 targets for both
  (``r + gamma min_k Q_fk'(o', pi'(o') + clipped noise)``), a test of the per-agent critics'
  overestimation (docs/results/tuning/);
- optionally (``train.actor_saturation_penalty = c > 0``, also beyond SPEC 8, for any algorithm)
  an actor term: ``c mean(x^2)`` of the actors' pre-tanh outputs ``x``, whose tanh passes almost
  no gradient once saturated;

The actor of agent f maximizes its critics at its own policy action, the other agents' actions
coming from the batch (MADDPG): ``-(Q_G1(o, a_-f, pi_f(o_f)) + Q_f(o_f, pi_f(o_f)))`` for
``modified``. Both terms pass gradient to the actor (the one public implementation of this
design detaches the global term); critic parameters are detached in the actor loss.

The hot path works on plain tensors in the networks' member-first layout ``[F, n, ...]``
(:mod:`uavvlc.learn.networks.stacked`): no TensorDict is built per network call and no parameters are
swapped. A batched run's loss (``train.seeds = S``, networks of ``S`` stacked seeds) reads batches
``[S, n]``, seed k's transitions in row k: member-first tensors are ``[S F, n, ...]``, every mean is
taken per seed, and the losses are ``[S]`` (their sum is what is differentiated: seed k's weights
get exactly seed k's gradient). A batch ``[n]`` is one seed's, and its losses are scalars.

Target networks are copies of the online networks (``_target_*``, hidden from ``parameters()`` as
TorchRL hides its target parameters), moved by ``uavvlc.learn.algorithms.soft_update.SoftTargetUpdate``;
the TD(0) return comes from TorchRL's value estimator (``make_value_estimator``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators
from torchrl.objectives.value import TD0Estimator

from uavvlc.env.actions import ControlSplit
from uavvlc.learn.networks.stacked import (
    batch_first,
    joint_input,
    per_agent_input,
    seed_input,
    seed_means,
    substituted_joint_input,
)
from uavvlc.learn.networks.stacked import member_first as to_member_first

#: the actor objective's terms that are penalties, not critics' values (TD3+BC's scale leaves them)
PENALTY_TERMS = ("saturation",)


class MultiAgentDDPGLoss(LossModule):
    """The critics' and the actors' losses of one algorithm; see the module docstring."""

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads a transition (``set_keys`` changes them)."""

        observation: NestedKey = ("agents", "observation")
        action: NestedKey = ("agents", "action")
        # under "next": the per-agent critics' reward and episode ends [n, F, 1] (the env has the
        # episode end at the root; uavvlc.learn.designs.agent_done.AgentDone writes it per agent) ...
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = ("agents", "done")
        terminated: NestedKey = ("agents", "terminated")
        # ... and the global critics' [n, 1]
        global_reward: NestedKey = "global_reward"
        global_done: NestedKey = "done"
        global_terminated: NestedKey = "terminated"
        # under partial control [D15]: the heuristic's whole action for the state (and under "next"
        # for the next state), whose other part completes the agents' into the executed action
        heuristic_action: NestedKey = ("agents", "heuristic_action")
        # in a demonstration replay: the demonstrator's clean action in the agents' action space
        demonstration_action: NestedKey = ("agents", "demonstration_action")
        # n-step targets: the decisions to the bootstrapped state, per agent [n, F, 1] and global [n, 1]
        steps_to_next_obs: NestedKey = ("agents", "steps_to_next_obs")
        global_steps_to_next_obs: NestedKey = "steps_to_next_obs"

    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0

    def __init__(
        self,
        actor: TensorDictSequential,
        local_critic: TensorDictModule,
        global_critic: TensorDictModule | None,
        algo,
        gamma: float,
        local_critic_twin: TensorDictModule | None = None,
        saturation_penalty: float = 0.0,
        split: ControlSplit | None = None,
        bc_weight: float = 0.0,
        n_step: int = 1,
        noise_generator=None,
        bc_alpha: float | None = None,
    ):
        super().__init__()
        self.algo = algo
        self.seeds = actor[0].module.seeds  # independent runs stacked in the networks (train.seeds)
        # where TD3's target smoothing draws: torch's global generator (None), or per seed (a
        # uavvlc.env.streams.BlockGenerator of the seeds' streams, blocks on dim 0)
        self.noise_generator = noise_generator
        self.bc_weight = float(bc_weight)
        self.bc_alpha = None if bc_alpha is None else float(bc_alpha)  # TD3+BC's alpha of alpha / mean|Q|
        self.n_step = int(n_step)  # > 1: the batch holds n-step rewards and steps_to_next_obs (learn/nstep.py)
        # which part of the executed action the actors choose [D15]; None: all of it
        self.split = None if split is None or split.full else split
        self.gamma = gamma
        self.saturation_penalty = float(saturation_penalty)
        self.actor_network = actor
        self.local_critic = local_critic
        self.global_critic = global_critic
        self.has_global = global_critic is not None
        self.local_critic_twin = local_critic_twin
        self.has_local_twin = local_critic_twin is not None
        # the bare networks the hot path calls (in a plain dict: registered once, above, and
        # reached without nn.Module's attribute lookup) and their target copies
        online = {"actor": actor[0].module, "local_critic": local_critic.module}
        if self.has_global:
            online["global_critic"] = global_critic.module
        if self.has_local_twin:
            online["local_critic_twin"] = local_critic_twin.module
        self.nets = online
        self._target = torch.nn.ModuleDict(
            {name: copy.deepcopy(net).requires_grad_(False) for name, net in online.items()}
        )
        self.target_nets = dict(self._target.items())
        self.make_value_estimator(gamma=gamma)

    @property
    def in_keys(self) -> list[NestedKey]:
        """What the loss reads of a transition (what a replay buffer needs to keep)."""
        keys = self.tensor_keys
        now = [keys.observation, keys.action]
        nxt = [keys.observation, keys.reward, keys.done, keys.terminated]
        if self.has_global:
            nxt += [keys.global_reward, keys.global_done, keys.global_terminated]
        if self.split is not None:
            now.append(keys.heuristic_action)
            nxt.append(keys.heuristic_action)
        if self.n_step > 1:
            now.append(keys.steps_to_next_obs)
            if self.has_global:
                now.append(keys.global_steps_to_next_obs)
        return [*now, *(("next", key) for key in dict.fromkeys(nxt))]

    @property
    def expanded_outputs(self) -> tuple[str, ...]:
        """Outputs that hold one value per scenario expanded to every agent (ddpg's joint critic)."""
        return ("local_q", "actor_local_q") if self.algo.critic == "joint" else ()

    def online_networks(self) -> dict[str, torch.nn.Module]:
        return dict(self.nets)

    def target_networks(self) -> dict[str, torch.nn.Module]:
        return dict(self.target_nets)

    def actor_parameters(self) -> list[torch.nn.Parameter]:
        return list(self.nets["actor"].parameters())

    def critic_parameters(self) -> list[torch.nn.Parameter]:
        return [p for name, net in self.nets.items() if name != "actor" for p in net.parameters()]

    # -- value estimator (TorchRL's convention) ---------------------------------------------------
    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> MultiAgentDDPGLoss:
        """TD(0) estimators (the only kind this loss supports): one for the per-agent critics,
        one for the global critics, each reading its reward and episode end from the batch."""
        value_type = value_type or self.default_value_estimator
        if value_type != ValueEstimators.TD0:
            raise NotImplementedError(f"value_type={value_type}: this loss bootstraps one step (TD0) only")
        self.value_type = value_type
        self.gamma = hyperparams.get("gamma", self.gamma)
        # the next values are computed here (targets of several critics), so no value network
        self._value_estimator = TD0Estimator(gamma=self.gamma, value_network=None)
        self.global_value_estimator = TD0Estimator(gamma=self.gamma, value_network=None)
        self._forward_value_estimator_keys()
        return self

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        keys = self.tensor_keys
        self.value_estimator.set_keys(
            reward=keys.reward, done=keys.done, terminated=keys.terminated, steps_to_next_obs=keys.steps_to_next_obs
        )
        self.global_value_estimator.set_keys(
            reward=keys.global_reward,
            done=keys.global_done,
            terminated=keys.global_terminated,
            steps_to_next_obs=keys.global_steps_to_next_obs,
        )

    # -- the networks on tensors (member-first outputs [F, n, ...]) --------------------------------
    def seeded(self, batch: TensorDictBase, key: NestedKey) -> torch.Tensor:
        """``batch[key]`` with the seed dim first: ``[S, n, ...]`` (a batch ``[n]`` is one seed's)."""
        value = batch.get(key)
        return value if batch.batch_dims == 2 else value.unsqueeze(0)

    def policy(self, obs: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Actions ``[S F, n, A]`` of the (target) actors for observations ``[S, n, F, O]``."""
        return (self.target_nets if target else self.nets)["actor"].forward_member_first(obs).tanh()

    def executed(self, batch: TensorDictBase, agents: torch.Tensor, nested: tuple = (), member_first=False):
        """The executed action: the agents' part ``agents`` completed by the heuristic's action
        stored at ``(*nested, heuristic_action)`` (``[S, n, F, A]``; ``member_first``: ``[S F, n, A]``
        as ``agents`` is). Under full control, ``agents`` itself."""
        if self.split is None:
            return agents
        heuristic = self.seeded(batch, (*nested, self.tensor_keys.heuristic_action))  # [S, n, F, A]
        if member_first:
            heuristic = to_member_first(heuristic)
        elif agents.dim() == 3:  # one seed's [n, F, A], without the seed dim
            heuristic = heuristic[0]
        return self.split.merge(heuristic, agents)

    def local_value(
        self, obs, action_mf, target: bool = False, detach: bool = False, twin: bool = False
    ) -> torch.Tensor:
        """``Q_f`` ``[S F, n, 1]`` (``twin``: ``Q_f2``) at observations ``[S, n, F, O]`` and
        member-first actions ``[S F, n, A]``."""
        net = (self.target_nets if target else self.nets)["local_critic_twin" if twin else "local_critic"]
        obs = obs if obs.dim() == 4 else obs.unsqueeze(0)
        if self.algo.critic == "decentralized":
            return net.net(per_agent_input(obs, action_mf), detach=detach)
        per_seed = net.net.members // self.seeds  # F (centralized) or 1 (ddpg's joint critic)
        joint = joint_input(obs, batch_first(action_mf, self.seeds))  # [S, n, F (O + A)]
        value = net.net(seed_input(joint, per_seed), detach=detach)  # [S per_seed, n, 1]
        if per_seed == obs.shape[-2]:
            return value
        return value.unsqueeze(1).expand(self.seeds, obs.shape[-2], *value.shape[1:]).flatten(0, 1)

    def global_value(self, obs, action, target: bool = False) -> torch.Tensor:
        """Both twins ``[S, 2, n, 1]`` at observations and batch-first actions ``[S, n, F, A]``
        (one seed's ``[n, F, *]``: ``[2, n, 1]``)."""
        net = (self.target_nets if target else self.nets)["global_critic"].net
        if obs.dim() == 3:
            return net(joint_input(obs, action))
        return net(seed_input(joint_input(obs, action), 2)).unflatten(0, (self.seeds, 2))

    # -- losses -----------------------------------------------------------------------------------
    @torch.no_grad()
    def critic_targets(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """TD(0) targets, shaped as the batch's rewards: ``local`` ``[(S,) n, F, 1]`` (DDPG) and
        ``global`` ``[(S,) n, 1]`` (TD3)."""
        keys = self.tensor_keys
        next_obs = self.seeded(batch, ("next", keys.observation))
        next_action = self.policy(next_obs, target=True)  # [S F, n, A] (the agents' part)
        if self.has_local_twin:  # TD3's target for the per-agent twins (the noise on the agents' part)
            smoothed = self.executed(batch, self.smoothed(next_action), ("next",), member_first=True)
            local_next = torch.minimum(
                self.local_value(next_obs, smoothed, target=True),
                self.local_value(next_obs, smoothed, target=True, twin=True),
            )
        else:
            executed = self.executed(batch, next_action, ("next",), member_first=True)
            local_next = self.local_value(next_obs, executed, target=True)
        local_next = self._as_batch(batch, batch_first(local_next, self.seeds))  # [(S,) n, F, 1]
        targets = {
            "local": self.value_estimator.value_estimate(self._local_reward_source(batch), next_value=local_next)
        }
        if self.has_global:
            # the noise is drawn batch-first, as the actions are stored
            smoothed = self.executed(batch, self.smoothed(batch_first(next_action, self.seeds)), ("next",))
            global_next = self.global_value(next_obs, smoothed, target=True).amin(1)  # [S, n, 1]
            targets["global"] = self.global_value_estimator.value_estimate(
                batch, next_value=self._as_batch(batch, global_next)
            )
        return targets

    @staticmethod
    def _as_batch(batch: TensorDictBase, value: torch.Tensor) -> torch.Tensor:
        """A ``[S, n, ...]`` value in the batch's own layout (a batch ``[n]``: the seed dim dropped)."""
        return value if batch.batch_dims == 2 else value[0]

    def smoothed(self, action: torch.Tensor) -> torch.Tensor:
        """TD3's target-policy smoothing: ``clip(a + clip(N(0, target_noise), +-clip), -1, 1)``
        (the noise of seed k from seed k's stream: ``action``'s dim 0 is seed-major)."""
        draw = torch.randn_like(action) if self.noise_generator is None else self.noise_generator.randn_like(action)
        noise = (draw * self.algo.target_noise).clamp(-self.algo.target_noise_clip, self.algo.target_noise_clip)
        return (action + noise).clamp(-1.0, 1.0)

    def _local_reward_source(self, batch: TensorDictBase) -> TensorDictBase:
        """Where the per-agent estimator reads its reward: the batch, or for ddpg (one agent on
        the team's reward) a tensordict with the agents' reward summed."""
        if self.algo.critic != "joint":
            return batch
        keys = self.tensor_keys
        reward = batch.get(("next", keys.reward))
        team = reward.sum(-2, keepdim=True).expand_as(reward)
        step = {("next", keys.reward): team}
        step |= {("next", key): batch.get(("next", key)) for key in (keys.done, keys.terminated)}
        if self.n_step > 1:
            step[keys.steps_to_next_obs] = batch.get(keys.steps_to_next_obs)
        return TensorDict(step, batch_size=[])

    def critic_loss(self, batch: TensorDictBase) -> TensorDict:
        """``loss_local_critic`` (and ``loss_global_critic``, summed over the twins), per seed.

        Beside the losses, the detached predictions ``local_q`` ``[S F, n, 1]`` and ``global_q``
        (``Q_G1``, ``[(S,) n, 1]``), unreduced as TorchRL's losses return theirs: a mean costs a
        kernel call per update, and only the logged updates need one.
        """
        keys = self.tensor_keys
        obs = self.seeded(batch, keys.observation)
        action = self.executed(batch, self.seeded(batch, keys.action))  # [S, n, F, A]
        targets = self.critic_targets(batch)
        local_target = self._with_seeds(batch, targets["local"])  # [S, n, F, 1]
        local_pred = self.local_value(obs, to_member_first(action))  # [S F, n, 1]
        local_loss = self.squared_error(local_pred, local_target)
        if self.has_local_twin:  # both twins regress on the one target (summed, as the global twins)
            twin_pred = self.local_value(obs, to_member_first(action), twin=True)
            local_loss = local_loss + self.squared_error(twin_pred, local_target)
        out = {"loss_local_critic": local_loss, "local_q": local_pred.detach()}
        if self.has_global:
            global_pred = self.global_value(obs, action)  # [S, 2, n, 1]
            global_target = self._with_seeds(batch, targets["global"]).unsqueeze(1)  # [S, 1, n, 1]
            out["loss_global_critic"] = (global_pred - global_target).pow(2).mean((2, 3)).sum(1)
            out["global_q"] = self._as_batch(batch, global_pred.detach()[:, 0])
        return self._losses(batch, out)

    def squared_error(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Each seed's mean of ``(pred - target)^2`` ``[S]``: member-first predictions ``[S F, n, 1]``,
        batch-first targets ``[S, n, F, 1]``.

        A single run of ddpg's joint critic holds its value expanded to the agents (stride 0) and
        subtracts the transposed target, so the difference is laid out, and its mean summed, in the
        target's order; the stacked value is a copy, so a batched run redoes that seed by seed."""
        if self.seeds == 1 or self.algo.critic != "joint":
            return self.per_seed_mean((pred - to_member_first(target)).pow(2))
        n_agents = target.shape[-2]
        values = pred.unflatten(0, (self.seeds, n_agents))[:, :1]  # [S, 1, n, 1]: each seed's one value
        errors = [
            (value.expand(n_agents, *value.shape[1:]) - own.transpose(0, 1)).pow(2).mean()
            for value, own in zip(values, target, strict=True)
        ]
        return torch.stack(errors)

    def per_seed_mean(self, value: torch.Tensor) -> torch.Tensor:
        """The mean of each seed's part ``[S]`` of a seed-major tensor (member-first ``[S F, ...]``
        or batch-first ``[S, ...]``)."""
        if self.seeds == 1:  # the whole tensor's mean, as a run of one seed has always taken it
            return value.mean().unsqueeze(0)
        return seed_means(value, self.seeds)

    @staticmethod
    def _with_seeds(batch: TensorDictBase, value: torch.Tensor) -> torch.Tensor:
        """A value in the batch's layout with the seed dim first (``[S, n, ...]``)."""
        return value if batch.batch_dims == 2 else value.unsqueeze(0)

    @staticmethod
    def _losses(batch: TensorDictBase, out: dict[str, torch.Tensor]) -> TensorDict:
        """The outputs as a TensorDict, the losses ``[S]`` (scalars for a batch ``[n]``: one seed's)."""
        if batch.batch_dims != 2:
            out = {key: value[0] if key.startswith("loss_") else value for key, value in out.items()}
        return TensorDict(out, batch_size=[])

    def actor_objective(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """Per-agent values ``[S F, n, 1]`` that agent f's actor ascends, by critic."""
        keys = self.tensor_keys
        obs = self.seeded(batch, keys.observation)
        batch_action = self.executed(batch, self.seeded(batch, keys.action))
        pre_tanh = self.nets["actor"].forward_member_first(obs)  # [S F, n, A] (the agents' part)
        policy_action = self.executed(batch, pre_tanh.tanh(), member_first=True)  # [S F, n, executed A]
        rows = None
        if self.algo.critic == "centralized" or self.has_global:
            # row f: the joint input with agent f's action from its policy, the others' from the batch
            rows = substituted_joint_input(obs, batch_action, policy_action)  # [S F, n, F (O + A)]
        if self.algo.critic == "centralized":  # Q_f(o, a_-f, pi_f(o_f)): member f reads row f
            terms = {"local": self.nets["local_critic"].net(rows, detach=True)}
        else:  # decentralized Q_f(o_f, pi_f(o_f)), or ddpg's single agent Q(o, pi(o))
            terms = {"local": self.local_value(obs, policy_action, detach=True)}
        if self.has_global:  # Q_G1 alone, as TD3 does (each seed's, on that seed's rows)
            per_seed = rows.unflatten(0, (self.seeds, -1))
            terms["global"] = self.nets["global_critic"].net.member_of_each_seed(per_seed, 0, detach=True).flatten(0, 1)
        if self.saturation_penalty:  # -c mean_A(x^2) of the pre-tanh outputs: pulls them off the bounds
            terms["saturation"] = -self.saturation_penalty * pre_tanh.pow(2).mean(-1, keepdim=True)
        return terms

    def actor_loss(self, batch: TensorDictBase, demonstrations: TensorDictBase | None = None) -> TensorDict:
        """``loss_actor``, and the critics' values at the policy's actions (detached, unreduced).

        With ``demonstrations`` (observations and the demonstrator's actions, ``bc_weight > 0``):
        plus ``bc_weight * loss_bc``, ``loss_bc = mean_(n, f) ||pi_f(o) - a_demo||^2`` (DDPGfD,
        TD3+BC), reported as ``loss_bc``. With ``bc_alpha`` the Q term is TD3+BC's
        ``-(alpha / mean|Q|) mean Q``, ``mean|Q|`` detached (reported as ``bc_q_scale``).
        """
        terms = self.actor_objective(batch)
        out = {f"actor_{name}_q": v.detach() for name, v in terms.items()}
        if self.bc_alpha is None:
            loss = -self.per_seed_mean(sum(terms.values()))
        else:
            loss, out["bc_q_scale"] = self.normalised_q_loss(terms)
        if demonstrations is not None and self.bc_weight:
            cloned = self.policy(self.seeded(demonstrations, self.tensor_keys.observation))  # [S F, n, A]
            target = to_member_first(self.seeded(demonstrations, self.tensor_keys.demonstration_action))
            bc = self.per_seed_mean((cloned - target).pow(2).sum(-1))
            loss = loss + self.bc_weight * bc
            out["loss_bc"] = bc.detach()
        out["loss_actor"] = loss
        return self._losses(batch, out)

    def normalised_q_loss(self, terms: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """TD3+BC's ``-(alpha / mean|Q|) mean Q`` over the critics' terms (``mean|Q|`` detached),
        minus the penalties' mean unscaled; and the scale ``[S]``."""
        values = sum(value for name, value in terms.items() if name not in PENALTY_TERMS)
        scale = self.bc_alpha / self.per_seed_mean(values.abs()).detach().clamp_min(1e-8)
        loss = -scale * self.per_seed_mean(values)
        penalties = [value for name, value in terms.items() if name in PENALTY_TERMS]
        if penalties:
            loss = loss - self.per_seed_mean(sum(penalties))
        return loss, scale

    def forward(self, batch: TensorDictBase) -> TensorDict:
        return self.critic_loss(batch).update(self.actor_loss(batch))
