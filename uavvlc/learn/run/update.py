"""The update, owned by the loops: an algorithm's :class:`~uavvlc.learn.algorithms.UpdateStage`\\ s
stepped in order, the critic burn-in, the action penalty and the target update (SPEC 8; the
residual design's safeguards of SPEC 8b), for any family and any number of seeds.

A stage's optimizer is one fused Adam over each seed's parameters (for a batched run, per-seed
views of the stacked weights: :class:`~uavvlc.learn.networks.seed_parameters.SeedParameters`,
so every seed is stepped and rounded as a run of its own), each seed's gradient clipped to the
stage's norm on its own, and its state cut per seed in a single run's format.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavvlc.learn.algorithms import Algorithm, UpdateStage, check_finite
from uavvlc.learn.networks.ddpg import ACTION
from uavvlc.learn.networks.seed_parameters import SeedParameters
from uavvlc.learn.networks.seed_state import seed_optimizer_state
from uavvlc.learn.networks.stacked import seed_means


class StageOptimizer:
    """One stage's Adam over every seed's parameters, and each seed's gradient clip."""

    def __init__(self, stage: UpdateStage, seeds: int, device):
        self.stage, self.seeds = stage, seeds
        self.views = [SeedParameters(group["params"], seeds) for group in stage.groups]
        self.sizes = [len(group["params"]) for group in stage.groups]
        groups = [
            {**group, "params": views.parameters()} for group, views in zip(stage.groups, self.views, strict=True)
        ]
        self.optimizer = torch.optim.Adam(groups, fused=torch.device(device).type in ("cpu", "cuda"))
        # each seed's parameters group after group, as its single run lists them (its clip's norm)
        self.seed_parameters = [[p for views in self.views for p in views.views[k]] for k in range(seeds)]

    def step(self, total: torch.Tensor) -> None:
        """Backward through ``total`` (a batched run's ``[S]``: their sum, so each seed's weights get
        exactly its own loss's gradient), each seed's gradient clipped, one Adam step."""
        for views in self.views:
            views.zero_grad()
        total.sum().backward()
        for views in self.views:
            views.share_grads()
        if self.stage.max_grad_norm is not None:
            for parameters in self.seed_parameters:
                torch.nn.utils.clip_grad_norm_(parameters, self.stage.max_grad_norm)
        self.optimizer.step()

    def state_dict(self) -> dict:
        return self.optimizer.state_dict()

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's optimizer state, exactly its single run's."""
        state = self.optimizer.state_dict()
        return state if self.seeds == 1 else seed_optimizer_state(state, self.sizes, self.seeds, k)

    def load_state_dict(self, state: dict) -> None:
        self.optimizer.load_state_dict(state)


def mean_action_norm(actor, batch: TensorDictBase, seeds: int) -> torch.Tensor:
    """``mean ||a||^2`` of the actor's deterministic action on ``batch``'s observations, with gradient
    (residual learning's action penalty): a scalar for a batch ``[n]``, each seed's ``[S]`` for ``[S, n]``."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = actor(batch.select(*actor.in_keys).clone()).get(ACTION)
    norm = action.pow(2).sum(-1)
    return norm.mean() if batch.batch_dims == 1 else seed_means(norm, seeds)


class Updater:
    """The updates of one run: every stage due at this update, in order, then the target update.

    The critic burn-in (``design.critic_burn_in`` updates) leaves out every stage's policy terms
    (a stage of only those is skipped); the action penalty (``design.action_penalty``,
    ``lambda mean ||a||^2`` of the actor's action) joins the policy's terms once they are in. The
    family's target update follows the policy's stage (every ``policy_delay``-th update), also
    during the burn-in. An update counts once its first step is taken; ``policy_updates`` counts
    those in which the policy itself was stepped (the run is "trained" only after one).
    """

    def __init__(
        self,
        stages: list[UpdateStage],
        target=None,
        *,
        actor=None,
        seeds: int = 1,
        names: list | None = None,
        burn_in: int = 0,
        action_penalty: float = 0.0,
        device="cpu",
    ):
        """``target``: the target update (``step()``) or None; ``actor``: the trained policy (the action
        penalty's); ``names``: the seeds, to name one whose loss is not finite."""
        self.stages, self.target, self.actor, self.seeds = list(stages), target, actor, int(seeds)
        self.names = list(names) if names is not None else list(range(self.seeds))
        self.optimizers = [StageOptimizer(stage, self.seeds, device) for stage in self.stages]
        self.burn_in, self.action_penalty = int(burn_in), float(action_penalty)
        policy = [stage.every for stage in self.stages if stage.policy_terms]
        self.target_every = policy[-1] if policy else 1
        self.updates = 0
        self.policy_updates = 0  # updates that stepped a policy term (a run with none is untrained)

    @classmethod
    def of(cls, algorithm: Algorithm, device) -> Updater:
        """The updates of ``algorithm``'s run (its stages and target update, the run's safeguards)."""
        design = algorithm.run.design
        return cls(
            algorithm.update_stages(),
            algorithm.target_update(),
            actor=algorithm.actor,
            seeds=algorithm.seeds,
            names=algorithm.seed_values,
            burn_in=design.critic_burn_in,
            action_penalty=design.action_penalty,
            device=device,
        )

    def update(self, batch: TensorDictBase) -> dict[str, TensorDict]:
        """One update on ``batch``; the outputs (detached) of each stage that stepped, by stage name."""
        index, outputs = self.updates, {}
        burning = index < self.burn_in
        stepped_policy = False
        for stage, optimizer in zip(self.stages, self.optimizers, strict=True):
            terms = [t for t in stage.terms if not (burning and t in stage.policy_terms)]
            if (index + 1) % stage.every or not terms:
                continue
            out = stage.loss(batch)
            total = sum(out[t] for t in terms if t in out.keys())
            if self.action_penalty and stage.policy_terms and not burning:
                out["loss_action"] = self.action_penalty * mean_action_norm(self.actor, batch, self.seeds)
                total = total + out["loss_action"]
            check_finite(total, out, self.names)
            optimizer.step(total)
            self.updates = index + 1
            stepped_policy = stepped_policy or any(t in stage.policy_terms for t in terms)
            outputs[stage.name] = out.detach()
        self.policy_updates += int(stepped_policy)
        if self.target is not None and (index + 1) % self.target_every == 0:
            self.target.step()
        return outputs

    def step(self, batch: TensorDictBase) -> TensorDict:
        """:meth:`update`, its stages' outputs in one table (stage order)."""
        outputs = self.update(batch)
        merged = TensorDict({}, batch_size=[])
        for stage in self.stages:
            if stage.name in outputs:
                merged.update(outputs[stage.name])
        return merged

    def state_dict(self) -> dict:
        states = {f"{s.name}_optim": opt.state_dict() for s, opt in zip(self.stages, self.optimizers, strict=True)}
        return states | {"updates": self.updates, "policy_updates": self.policy_updates}

    def seed_state_dict(self, k: int) -> dict:
        """Seed k's entry, exactly its single run's."""
        states = {
            f"{s.name}_optim": opt.seed_state_dict(k) for s, opt in zip(self.stages, self.optimizers, strict=True)
        }
        return states | {"updates": self.updates, "policy_updates": self.policy_updates}

    def load_state_dict(self, state: dict) -> None:
        for stage, optimizer in zip(self.stages, self.optimizers, strict=True):
            optimizer.load_state_dict(state[f"{stage.name}_optim"])
        self.updates = int(state["updates"])
        # a checkpoint from before the count: every update then stepped its policy unless burning in
        self.policy_updates = int(state.get("policy_updates", max(0, self.updates - self.burn_in)))
