"""The random and heuristic references on a few scenarios, as the markdown table of docs/model.md.

    .venv/bin/python scripts/reference_table.py [--envs 32] [--seed 10000]

Each row: whole episodes from reset on the held-out scenarios of the evaluation ([D14], through
:func:`uavvlc.learn.evaluation.episodes.evaluate`, the path of every run's references), steady state (last
10% of frames) and episode mean, mean ± sd over the scenarios. About 2.5 minutes for the table
(10 rows) on this 2-core machine.
"""

from __future__ import annotations

import argparse

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.evaluation.episodes import evaluate, make_policy

SCENARIOS = {  # row label -> ScenarioConfig overrides
    "default (F=3, M=9)": {},
    "F=5, M=15": {"num_uavs": 5, "num_users": 15},
    "default, `alpha = 1`": {"alpha": 1.0},
    "`constant_velocity` [D3]": {"motion": "constant_velocity"},
    "`constant_velocity_bounded` [D3b]": {"motion": "constant_velocity_bounded"},
}
POLICIES = ("random", "heuristic")


def row(label: str, policy: str, m: dict) -> str:
    def pair(name: str, digits: int) -> str:
        return f"{m['steady_' + name]:.{digits}f} / {m[name]:.{digits}f}"

    return (
        f"| {label} | {policy} | {m['steady_reward']:.3f} ± {m['steady_reward_sd']:.3f} | {m['reward']:.3f} | "
        f"{pair('total_rate_mbps', 1)} | {pair('total_power_w', 2)} | {pair('outage', 3)} | "
        f"{pair('boundary_hits', 2)} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--seed", type=int, default=10_000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        "| scenario | policy | steady reward (± sd) | episode reward | total rate (Mb/s) | "
        "total power (W) | outage | boundary hits per step |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, overrides in SCENARIOS.items():
        scenario = ScenarioConfig(**overrides)
        scenario.validate()
        for i, policy in enumerate(POLICIES):
            env = UavVlcEnv(scenario, batch_size=args.envs, seed=args.seed)
            metrics = evaluate(make_policy(policy, env, seed=args.seed), env, args.seed)
            print(row(label if i == 0 else "", policy, metrics), flush=True)


if __name__ == "__main__":
    main()
