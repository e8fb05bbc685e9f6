"""Is the critic right? Its values beside the discounted returns the policy really collects.

``python -m uavvlc.learn.evaluation.diagnostics CHECKPOINT [--envs N]`` runs the checkpoint's deterministic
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
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavvlc.env import UavVlcEnv
from uavvlc.env.actions import layout_of
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.evaluation.episodes import steady_frames
from uavvlc.learn.evaluation.trained import load_trained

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
            obs, action = td.get(keys.observation), loss.executed(td, td.get(keys.action))  # as executed [D15]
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
    parser = argparse.ArgumentParser(prog="python -m uavvlc.learn.evaluation.diagnostics", description=__doc__)
    parser.add_argument("checkpoint")
    parser.add_argument("--envs", type=int, default=8, help="held-out scenarios")
    parser.add_argument("--seed", type=int, default=None, help="default: the run's train.eval_seed")
    args = parser.parse_args(argv)
    algorithm, run = load_trained(args.checkpoint)
    loss = algorithm.loss
    if not callable(getattr(loss, "local_value", None)):  # the per-agent critic Q_f of the paper's family's loss
        raise SystemExit(
            f"{args.checkpoint}: algo={run.algo.name}: the diagnostics read a per-agent critic Q_f(o, a) on "
            "tensors (the paper's family's loss, local_value); this algorithm's loss has none"
        )
    seed = run.train.eval_seed if args.seed is None else args.seed
    env = make_env(run, args.envs, seed=seed)
    out = critic_bias(loss, env, seed)
    if run.scenario.num_uavs == 1 and run.scenario.num_users == 1 and run.design.waypoint == "none":
        out["hand_made_states"] = hand_made_states(loss, make_env(run, len(HAND_MADE), seed=seed))
    print(json.dumps(out, indent=2))


# one UAV over one static user at the disk's centre: (name, UAV position, the motion a good policy takes)
HAND_MADE = (
    ("50 m straight above", (25.0, 25.0, 50.0), "descend: u_z < 0"),
    ("at z_min straight above", (25.0, 25.0, 5.0), "hold: u_z about 0, u_xy about 0"),
    ("at z_min, 30 m east (out of the cone)", (55.0, 25.0, 5.0), "toward the user: u_x < 0 (or climb)"),
)


def hand_made_states(loss, env) -> list[dict]:
    """The actor's motion command and the local critic's gradient along it, at a frame start, on
    hand-made states of one UAV over one static user where the right motion is known."""
    cfg = env.cfg
    uav = torch.tensor([[position] for _, position, _ in HAND_MADE], dtype=env.dtype)
    users = torch.tensor([[[cfg.area_center_x, cfg.area_center_y, 0.0]]] * len(HAND_MADE), dtype=env.dtype)
    state = TensorDict({"uav_position": uav, "user_position": users}, batch_size=[len(HAND_MADE)])
    td = env.reset(TensorDict({"state": state}, batch_size=env.batch_size), set_state=True)
    with torch.no_grad():
        td = loss.actor_network(td)
    obs = td.get(loss.tensor_keys.observation)
    action = td.get(loss.tensor_keys.action).clone().requires_grad_(True)
    value = loss.local_value(obs, loss.executed(td, action).transpose(0, 1), detach=True).sum()
    (gradient,) = torch.autograd.grad(value, [action])
    return [
        {
            "state": name,
            "right_motion": right,
            "u_acc": [round(x, 3) for x in action[i, 0, :3].tolist()],
            "dQ_du_acc": [round(x, 4) for x in gradient[i, 0, :3].tolist()],
            "u_assoc_pow": [round(x, 3) for x in action[i, 0, 3:].tolist()],
        }
        for i, (name, _, right) in enumerate(HAND_MADE)
    ]


if __name__ == "__main__":
    main()
