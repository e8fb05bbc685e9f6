"""A short scripted rollout that prints what the env does, frame by frame.

``python -m uavvlc.demo [--frames 10] [--batch 64] [--policy scripted|random]``

The scripted policy hovers (zero acceleration), asks every UAV to serve every user in view and
splits power evenly (the env's J_K cap and budgets then decide); ``random`` draws uniform actions.
"""

from __future__ import annotations

import argparse

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv


def scripted_action(env: UavVlcEnv, td):
    cfg = env.cfg
    action = torch.zeros(env.action_spec["agents", "action"].shape, dtype=env.dtype, device=env.device)
    gain = td["info", "channel_gain"]
    # prefer the strongest links: preference = normalized gain in (0, 1], out of view = -1
    preference = torch.where(gain > 0, gain / gain.amax(-1, keepdim=True).clamp_min(1e-30), -torch.ones_like(gain))
    action[..., 3 : 3 + cfg.num_users] = preference
    action[..., 3 + cfg.num_users :] = 2 * (cfg.max_uav_power / cfg.max_users_per_uav) / cfg.max_uav_power - 1
    return td.set(("agents", "action"), action)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m uavvlc.demo", description=__doc__)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--policy", choices=["scripted", "random"], default="scripted")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.manual_seed(args.seed)
    cfg = ScenarioConfig(frames_per_episode=max(1, args.frames))
    env = UavVlcEnv(cfg, batch_size=args.batch, seed=args.seed)
    policy = (lambda td: scripted_action(env, td)) if args.policy == "scripted" else None
    td = env.rollout(cfg.decisions_per_frame * args.frames, policy=policy, break_when_any_done=False)
    info, nxt = td["next", "info"], td["next"]
    K = cfg.decisions_per_frame
    print(f"{args.policy} policy, B={args.batch} scenarios, F={cfg.num_uavs} UAVs, M={cfg.num_users} users, K={K}")
    print(
        "| frame | total rate (Mb/s) | total power (W) | outage | served | CoMP users | local reward | global reward |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for frame in range(args.frames):
        window = slice(frame * K, (frame + 1) * K)

        def mean(x, window=window):
            return x[:, window].float().mean().item()

        print(
            f"| {frame} | {mean(info['total_rate']) / 1e6:.2f} | {mean(info['total_power']):.2f} | "
            f"{mean(info['outage_fraction']):.3f} | {mean(info['served_users']):.2f} | "
            f"{mean(info['comp_users']):.2f} | {mean(nxt['agents', 'reward']):.4f} | {mean(nxt['global_reward']):.3f} |"
        )


if __name__ == "__main__":
    main()
