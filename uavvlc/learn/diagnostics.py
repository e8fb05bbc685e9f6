"""Is the critic right? Its values beside the discounted returns the policy really collects.

``python -m uavvlc.learn.diagnostics CHECKPOINT [--envs N]`` runs the checkpoint's deterministic
policy for one whole episode on held-out scenarios and compares, at every decision of the first
half of the episode (the second half's returns are cut short by the episode's end), the local
critic's ``Q_f(o, a)`` (and ``Q_G1`` for ``modified``) with the measured discounted return
``G_t = sum_k gamma^k r_(t+k)`` of the same reward. A positive bias is overestimation. Beside
it, how saturated the policy's actions are over the episode's last 10% (the steady state): the
share of each action part's entries (acceleration, association, power) with ``|u| > 0.99``,
where the tanh squash passes almost no gradient back to the actor.
"""

from __future__ import annotations

import argparse
import json

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavvlc.env import UavVlcEnv
from uavvlc.env.actions import layout_of
from uavvlc.learn.checkpoint import load_policy_and_loss
from uavvlc.learn.evaluation import steady_frames

SATURATED = 0.99  # |u| above this: tanh'(x) < 0.02, the actor's gradient through it is nearly gone


def discounted_returns(rewards: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G_t = r_t + gamma G_(t+1)`` along dim 0, zero after the last step."""
    returns = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


@torch.no_grad()
def critic_bias(loss, env: UavVlcEnv, seed: int) -> dict[str, float]:
    """Mean critic values and mean measured returns over the first half of one episode."""
    env.set_seed(seed)
    keys = loss.tensor_keys
    steps = env.cfg.decisions_per_episode
    local_q, global_q, rewards, global_rewards, actions = [], [], [], [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = loss.actor_network(td)
            obs, action = td.get(keys.observation), td.get(keys.action)
            actions.append(action)
            local_q.append(loss.local_value(obs, action.transpose(0, 1)).transpose(0, 1).squeeze(-1))  # [B, F]
            if loss.has_global:
                global_q.append(loss.global_value(obs, action)[0].squeeze(-1))  # [B]
            td = env.step(td).get("next")
            rewards.append(td.get(keys.reward).squeeze(-1))
            global_rewards.append(td.get(keys.global_reward).squeeze(-1))
    half = steps // 2
    if loss.algo.critic == "joint":  # ddpg's critic values the team's reward
        rewards = [r.sum(-1, keepdim=True).expand_as(r) for r in rewards]
    out = _compare(torch.stack(local_q), discounted_returns(torch.stack(rewards), loss.gamma), half, "local")
    if loss.has_global:
        measured = discounted_returns(torch.stack(global_rewards), loss.gamma)
        out |= _compare(torch.stack(global_q), measured, half, "global")
    out |= action_saturation(torch.stack(actions), env)
    return out | {"gamma": float(loss.gamma), "decisions_compared": half}


def action_saturation(actions: torch.Tensor, env: UavVlcEnv) -> dict[str, float]:
    """Share of saturated entries per action part over the steady state (the last 10% of frames,
    as the evaluation's) of one episode's ``actions`` ``[decisions, B, F, A]``."""
    steady = actions[-steady_frames(env.cfg.frames_per_episode) * env.cfg.decisions_per_frame :]
    layout = layout_of(env.cfg)
    parts = {"acceleration": layout.motion, "association": layout.association, "power": layout.power}
    return {
        f"saturated_{name}": (part(steady).abs() > SATURATED).double().mean().item() for name, part in parts.items()
    }


def _compare(values: torch.Tensor, returns: torch.Tensor, half: int, name: str) -> dict[str, float]:
    q, g = values[:half].double(), returns[:half].double()
    return {
        f"{name}_q": q.mean().item(),
        f"{name}_return": g.mean().item(),
        f"{name}_bias": (q - g).mean().item(),
        f"{name}_abs_error": (q - g).abs().mean().item(),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m uavvlc.learn.diagnostics", description=__doc__)
    parser.add_argument("checkpoint")
    parser.add_argument("--envs", type=int, default=8, help="held-out scenarios")
    parser.add_argument("--seed", type=int, default=None, help="default: the run's train.eval_seed")
    args = parser.parse_args(argv)
    loss, run = load_policy_and_loss(args.checkpoint)
    seed = run.train.eval_seed if args.seed is None else args.seed
    env = UavVlcEnv(run.scenario, batch_size=args.envs, seed=seed)
    print(json.dumps(critic_bias(loss, env, seed), indent=2))


if __name__ == "__main__":
    main()
