"""The placement bound (SPEC 8c): how far a policy is from what hovering allows.

At the first decision of every frame of a policy's steady window ([D14]'s held-out scenarios,
from reset), three team rewards of that one decision (the mean of the UAVs' local rewards):

- the **policy's**, where its UAVs are;
- **hovering at the heuristic's targets** (its k-means centroids at its covering altitude), at rest,
  with the heuristic's allocation there (the users held still for that decision);
- the **best hover placement** a cross-entropy search finds for that instant: ``candidates``
  placements of every UAV (x, y, z in the cylinder, at rest) per round, the heuristic's allocation
  at each, ``rounds`` rounds, the best tenth refitting the search's Gaussian; its first round holds
  the heuristic's targets and the policy's own positions, so it is at least both.

The users' motion does not depend on the UAVs, so for one seed the instants' users are the same
for every policy, and the last two figures nearly so: they depend on the policy only through the
heuristic's k-means, which starts from where the UAVs are, and the search's first round, which
holds the policy's positions (measured on E4's scenario: hovering at the targets +0.238 beside the
heuristic, +0.235 beside a learned policy). An instrument, not a policy: it teleports. Each figure
comes with its 95% interval over the scenarios.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict

from uavvlc.env import UavVlcEnv
from uavvlc.env.actions import layout_of, velocity_command
from uavvlc.learn.config import control_split
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.episodes import episode_steps, make_policy, steady_frames
from uavvlc.policies import HeuristicPolicy

ELITE_SHARE = 0.1  # the share of a round's candidates that refit the search
FIRST_SPREAD = (8.0, 8.0, 6.0)  # m: the search's first standard deviation in x, y, z
SPREAD_FLOOR = 0.5  # m: the least spread a refit keeps


@dataclass
class BoundSearch:
    candidates: int = 96  # placements per scenario and round
    rounds: int = 8


class StateRecorder:
    """``policy`` as it is, keeping the state it sees at the given decisions of the episode."""

    def __init__(self, policy, decisions: set[int]):
        self.policy, self.decisions, self.calls, self.states = policy, decisions, 0, []

    def __call__(self, td):
        if self.calls in self.decisions:
            self.states.append(td.get("state").clone())
        self.calls += 1
        return self.policy(td)


class HoverScore:
    """One decision's team reward ``[S, P]`` of hovering at placements ``[S, P, F, 3]``, the
    heuristic allocating. The users hold still for that decision (a static-users copy of the
    scenario: within one decision they would move a few centimetres), so a placement's score is
    the same whatever the batch it is scored in."""

    def __init__(self, scenario, scenarios: int, candidates: int):
        still = dataclasses.replace(scenario, user_mobility="static", differentiable=False)
        self.env = UavVlcEnv(still, batch_size=scenarios * candidates, seed=0)
        self.heuristic, self.candidates = HeuristicPolicy(self.env), candidates

    def __call__(self, state: TensorDict, placements: torch.Tensor) -> torch.Tensor:
        env, cfg, (S, P, F, _) = self.env, self.env.cfg, placements.shape
        start = state.repeat_interleave(P, dim=0)
        start["uav_position"] = placements.reshape(S * P, F, 3).to(env.dtype)
        start["uav_velocity"] = torch.zeros_like(start["uav_velocity"])
        start["user_velocity"] = torch.zeros_like(start["user_velocity"])
        td = env.reset(TensorDict({"state": start}, batch_size=[S * P]), set_state=True)
        position = td.get(("state", "uav_position"))
        hover = velocity_command(cfg, torch.zeros_like(position), torch.zeros_like(position))
        preference, power = self.heuristic.allocation(position, td.get(("state", "user_position")))
        td.set(("agents", "action"), layout_of(cfg).compose(hover, preference, power).to(env.dtype))
        reward = env.step(td).get(("next", "agents", "reward")).mean((-2, -1))
        return reward.view(S, P).double()


def in_cylinder(cfg, placements: torch.Tensor) -> torch.Tensor:
    """Placements moved into the UAVs' cylinder (half a metre inside its rim)."""
    centre = placements.new_tensor([cfg.area_center_x, cfg.area_center_y])
    offset = placements[..., :2] - centre
    radius = offset.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    rim = cfg.area_radius - 0.5
    offset = torch.where(radius > rim, offset / radius * rim, offset)
    return torch.cat([offset + centre, placements[..., 2:].clamp(cfg.altitude_min, cfg.altitude_max)], -1)


def best_hover(score: HoverScore, state, starts: list[torch.Tensor], search: BoundSearch, generator) -> torch.Tensor:
    """The cross-entropy search's best reward ``[S]`` at one instant; ``starts`` ``[S, F, 3]`` are
    in its first round."""
    cfg, S, F = score.env.cfg, starts[0].shape[0], starts[0].shape[1]
    mean = starts[0].double()
    spread = mean.new_tensor(FIRST_SPREAD).expand(S, F, 3)
    best = torch.full((S,), -math.inf, dtype=torch.float64)
    best_at = mean.clone()
    elite_count = max(2, int(ELITE_SHARE * search.candidates))
    for round_index in range(search.rounds):
        noise = torch.randn(S, search.candidates, F, 3, dtype=torch.float64, generator=generator)
        placements = in_cylinder(cfg, mean.unsqueeze(1) + spread.unsqueeze(1) * noise)
        fixed = [s.double() for s in starts] if round_index == 0 else [best_at]
        for i, start in enumerate(fixed):
            placements[:, i] = in_cylinder(cfg, start)
        reward = score(state, placements)
        top = reward.topk(elite_count, dim=1)
        elite = placements.gather(1, top.indices.view(S, -1, 1, 1).expand(-1, -1, F, 3))
        mean, spread = elite.mean(1), elite.std(1).clamp_min(SPREAD_FLOOR)
        better = top.values[:, 0] > best
        best = torch.where(better, top.values[:, 0], best)
        best_at = torch.where(better.view(S, 1, 1), elite[:, 0], best_at)
    return best


def interval(values: torch.Tensor) -> dict[str, float]:
    """Mean over scenarios and its 95% normal interval's half-width."""
    n = values.numel()
    half = 1.96 * values.std().item() / math.sqrt(n) if n > 1 else 0.0
    return {"mean": values.mean().item(), "ci95": half}


def placement_bound(policy, env, scenario, seed: int, search: BoundSearch) -> dict:
    """The policy's reward, hovering at the heuristic's targets and the best hover placement at
    the first decision of each steady frame (see the module docstring)."""
    cfg = scenario
    K, T = cfg.decisions_per_frame, cfg.frames_per_episode
    instants = [K * frame for frame in range(T - steady_frames(T), T)]
    recorder = StateRecorder(policy, set(instants))
    rewards = episode_steps(recorder, env, seed)["reward"]  # [steps, S]: the team's mean reward
    scenarios = rewards.shape[1]
    score, one = HoverScore(cfg, scenarios, search.candidates), HoverScore(cfg, scenarios, 1)
    generator = torch.Generator().manual_seed(seed)
    targets, best = [], []
    with torch.no_grad():
        for state in recorder.states:
            at_targets = score.heuristic.cluster_targets(state["uav_position"], state["user_position"])
            targets.append(one(state, at_targets.unsqueeze(1))[:, 0])
            best.append(best_hover(score, state, [at_targets, state["uav_position"]], search, generator))
    per_scenario = {
        "policy_steady": rewards[-steady_frames(T) * K :].double().mean(0),
        "policy_at_instants": rewards[instants].double().mean(0),
        "hover_at_heuristic_targets": torch.stack(targets).mean(0),
        "best_hover": torch.stack(best).mean(0),
    }
    out = {name: interval(values) for name, values in per_scenario.items()}
    out["best_hover_minus_policy"] = interval(per_scenario["best_hover"] - per_scenario["policy_at_instants"])
    return out | {"instants": len(instants), "scenarios": scenarios, **vars(search)}


def policy_bound(spec: str, scenario, control, design, seed: int, envs: int, search: BoundSearch, device="cpu") -> dict:
    """:func:`placement_bound` of the policy ``spec`` (``heuristic``, ``checkpoint:PATH``, ...) on
    ``envs`` held-out scenarios of ``seed``, under its partial control [D15] and design."""
    env = UavVlcEnv(scenario, batch_size=envs, device=device, seed=seed)
    env = with_control(env, control_split(control, scenario), design)
    return placement_bound(make_policy(spec, env, seed=seed), env, scenario, seed, search)
