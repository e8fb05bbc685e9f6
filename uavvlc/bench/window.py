"""``python -m uavvlc.bench window``: one analytic-gradient window, beside one off-policy update.

A window (SPEC 8c) rolls ``N`` scenarios of the differentiable env forward ``h`` decisions with
the actor in the graph and backpropagates the window's discounted reward into the actor: the
unit of work of a learner through the physics, as an update is an off-policy learner's. This
times a window's forward and backward (medians of interleaved rounds, beside the paper's
algorithm's update on a batch of 64 from :mod:`uavvlc.bench.updates`), and measures the memory
its graph holds: the bytes of the tensors autograd saves for the backward (each storage counted
once), which grows by the same bytes each decision (tested); so the largest window at ``N`` that
fits a memory budget is read off. (The process's peak holds the env's and actor's own memory
besides: a few hundred MB.)
"""

from __future__ import annotations

import argparse
import statistics

import torch
from torchrl.envs.utils import step_mdp

from uavvlc.bench.arguments import integer_at_least, positive_number
from uavvlc.bench.updates import interleaved, transitions, update_calls
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option
from uavvlc.learn.config import TrainConfig

GAMMA = 0.99  # a window's discount (its value does not change the cost)


class Window:
    """A window of ``horizon`` decisions over ``envs`` scenarios from fresh starts, the actor in the graph."""

    def __init__(self, envs: int, horizon: int):
        self.env = UavVlcEnv(ScenarioConfig(differentiable=True), batch_size=envs, seed=0)
        torch.manual_seed(0)
        self.actor = build_loss(
            self.env, load_group_option("algo", "modified", DdpgConfig), TrainConfig()
        ).actor_network
        self.horizon = horizon

    def objective(self) -> torch.Tensor:
        """Minus the window's discounted mean reward: what the actor's step descends."""
        td, total = self.env.reset(), 0.0
        for t in range(self.horizon):
            td = self.env.step(self.actor(td))
            total = total + GAMMA**t * td.get(("next", "agents", "reward")).mean()
            td = step_mdp(td)
        return -total

    def run(self) -> None:
        self.actor.zero_grad(set_to_none=True)
        self.objective().backward()

    def saved_bytes(self) -> int:
        """Bytes autograd saves for the window's backward (each storage once). Every saved tensor is
        held until the count is made, so that no storage freed on the way (a branch the objective
        does not reach) gives its address to another and is counted as one: the count is the same
        every time, an upper bound of what the graph holds at its end."""
        storages: dict[int, int] = {}
        held: list[torch.Tensor] = []

        def pack(tensor: torch.Tensor) -> torch.Tensor:
            storage = tensor.untyped_storage()
            storages[storage.data_ptr()] = storage.nbytes()
            held.append(tensor)
            return tensor

        with torch.autograd.graph.saved_tensors_hooks(pack, lambda tensor: tensor):
            objective = self.objective()
        del objective
        held.clear()
        return sum(storages.values())


def bench_window(args: argparse.Namespace) -> None:
    data = transitions()
    update = update_calls(load_group_option("algo", "modified", DdpgConfig), TrainConfig(), data, 1)["project"]
    print(
        f"# one window of h decisions over N scenarios (forward and backward, the default scenario, "
        f"the paper's actor) beside one update of algo=modified on a batch of 64; torch threads="
        f"{torch.get_num_threads()}; medians of {args.rounds} interleaved rounds"
    )
    columns = ["N", "h", "window s", "update ms", "window / update", "graph MiB", "MiB per decision at N"]
    print("| " + " | ".join([*columns, "largest h at N in the budget"]) + " |")
    print("|---|---|---|---|---|---|---|---|")
    for envs in args.envs:
        first = Window(envs, 1).saved_bytes()  # the graph grows by the same bytes each decision after it
        for horizon in args.horizons:
            window = Window(envs, horizon)
            times = interleaved({"window": window.run, "update": update}, args.seconds, args.rounds)
            window_s, update_s = (statistics.median(times[key]) for key in ("window", "update"))
            graph = window.saved_bytes()
            per_decision = (graph - first) / max(1, horizon - 1)
            largest = 1 + int((args.budget_gib * 2**30 - first) / per_decision) if per_decision > 0 else horizon
            print(
                f"| {envs} | {horizon} | {window_s:.2f} | {update_s * 1e3:.1f} | {window_s / update_s:,.0f}x | "
                f"{graph / 2**20:,.0f} | {per_decision / 2**20:.2f} | {largest:,} |",
                flush=True,
            )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--envs", nargs="+", type=integer_at_least(1), default=[16, 64], help="N scenarios")
    parser.add_argument("--horizons", nargs="+", type=integer_at_least(1), default=[10, 50], help="h decisions")
    parser.add_argument("--seconds", type=positive_number, default=6.0, help="time per row")
    parser.add_argument("--rounds", type=integer_at_least(1), default=3, help="interleaved rounds per row")
    parser.add_argument("--budget-gib", type=positive_number, default=4.0, help="the graph's memory budget")
