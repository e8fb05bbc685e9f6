"""``python -m uavvlc.bench train``: one training update of each algorithm, beside two baselines.

- the **eager limit** (:mod:`uavvlc.bench.limit`): the same update in plain torch with stacked
  weights, the cost of the arithmetic with nothing around it; ``project / limit`` is the
  project's overhead (1.00x is the limit itself);
- the **naive** per-agent loop (:mod:`uavvlc.bench.naive`): what a first implementation would be.

All three run in one process on the same transitions, their calls interleaved in rounds (the
machine's speed drifts): each figure is the median over the rounds of the mean time per call.
The project's update is ``buffer.sample()`` then :meth:`uavvlc.learn.run.update.Updater.update` per batch.
"""

from __future__ import annotations

import argparse
import statistics

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from uavvlc.bench.arguments import integer_at_least, positive_number
from uavvlc.bench.limit import EagerLimit, storage_from
from uavvlc.bench.naive import NaiveUpdate
from uavvlc.bench.timing import ratio, time_calls
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss, ddpg_stages
from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate
from uavvlc.learn.compose import family_algorithms, load_group_option
from uavvlc.learn.config import TrainConfig
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.run.update import Updater

PAPER_ALGORITHMS = family_algorithms("ddpg")  # the eager limit is the paper's family's update
NETWORK_KEYS = ("actor_hidden", "local_critic_hidden", "global_critic_hidden")
# a wider size between the presets; the presets' own sizes come from conf/train/
WIDE = {"actor_hidden": [256, 256], "local_critic_hidden": [256, 256], "global_critic_hidden": [256, 256]}


def network_sizes(name: str) -> dict[str, list[int]]:
    """The actor and critic sizes of ``quick``, ``2x256`` or ``paper`` (the presets from conf/)."""
    if name == "2x256":
        return WIDE
    preset = load_group_option("train", name, TrainConfig)
    return {key: list(getattr(preset, key)) for key in NETWORK_KEYS}


def transitions(num_decisions: int = 2048):
    """Transitions of the default scenario with random actions (all that any algorithm reads)."""
    env = UavVlcEnv(ScenarioConfig(), batch_size=64, seed=0)
    keys = build_loss(env, load_group_option("algo", "modified", DdpgConfig), TrainConfig()).in_keys
    data = AgentDone.from_env(env)(env.rollout(num_decisions // 64, break_when_any_done=False))
    return data.reshape(-1).select(*keys)


def interleaved(calls: dict, seconds: float, rounds: int) -> dict[str, list[float]]:
    """Seconds per call of each call in each of ``rounds`` rounds, the calls taking turns.

    The order of the calls is reversed every other round, so that neither goes first always.
    """
    times = {name: [] for name in calls}
    order = list(calls)
    for round_index in range(rounds):
        for name in order if round_index % 2 == 0 else order[::-1]:
            times[name].append(time_calls(calls[name], seconds / rounds, warmup=1, min_calls=2))
    return times


def median_ratio(numerator: list[float], denominator: list[float]) -> float:
    """The median over rounds of the ratio within each round (robust to the machine's drift)."""
    return statistics.median(a / b for a, b in zip(numerator, denominator, strict=True))


def update_calls(algo: DdpgConfig, hp: TrainConfig, data, per_sample: int) -> dict:
    """The three implementations' updates, each a call of ``per_sample`` updates, from one
    initialization (the project and the limit draw their ``per_sample`` batches at once, as the
    training loop does within a frame; the naive loop samples per update)."""
    env = UavVlcEnv(ScenarioConfig(), batch_size=1, seed=0)
    torch.manual_seed(0)
    loss = build_loss(env, algo, hp)
    updater = Updater(ddpg_stages(loss, algo, hp), SoftTargetUpdate(loss, hp.tau))
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(len(data)))
    buffer.extend(data)
    limit = EagerLimit.from_loss(loss, hp)
    storage = storage_from(data)
    n_agents, obs_dim = data["agents", "observation"].shape[-2:]
    naive = NaiveUpdate(algo, hp, n_agents, obs_dim, data["agents", "action"].shape[-1])

    def project_updates():  # the training loop's: one sample of the frame's batches, split
        for batch in buffer.sample(per_sample * hp.batch_size).split(hp.batch_size):
            updater.update(batch)

    def naive_updates():
        for _ in range(per_sample):
            naive.step(buffer.sample(hp.batch_size))

    return {
        "project": project_updates,
        "limit": lambda: limit.run(storage, per_sample),
        "naive": naive_updates,
    }


def quick_updates_per_frame() -> int:
    """Updates per frame of the default run (``train=quick``): the batches drawn at once."""
    quick = load_group_option("train", "quick", TrainConfig)
    return max(1, int(quick.updates_per_decision * quick.num_envs * ScenarioConfig().decisions_per_frame))


def bench_train(args: argparse.Namespace) -> None:
    if args.updates_per_sample is None:
        args.updates_per_sample = quick_updates_per_frame()
    data = transitions()
    n_agents = data["agents", "observation"].shape[-2]
    print(
        f"# one update on a batch of {args.batch_size}, F={n_agents}; torch threads={torch.get_num_threads()}; "
        f"medians of {args.rounds} interleaved rounds (ratios: median of the per-round ratios); "
        f"{args.updates_per_sample} updates per buffer sample"
    )
    print("| algo | sizes | ms/update | eager limit ms | naive ms | project / limit | speed-up over naive |")
    print("|---|---|---|---|---|---|---|")
    for sizes in args.sizes:
        hp = TrainConfig(batch_size=args.batch_size, **network_sizes(sizes))
        for name in args.algos:
            algo = load_group_option("algo", name, DdpgConfig)
            calls = update_calls(algo, hp, data, args.updates_per_sample)
            times = interleaved(calls, args.seconds, args.rounds)
            ms = {key: statistics.median(values) / args.updates_per_sample * 1e3 for key, values in times.items()}
            overhead = median_ratio(times["project"], times["limit"])
            speedup = median_ratio(times["naive"], times["project"])
            print(
                f"| {name} | {sizes} | {ms['project']:.1f} | {ms['limit']:.1f} | {ms['naive']:.1f} | "
                f"{overhead:.2f}x | {ratio(speedup)} |",
                flush=True,
            )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algos", nargs="+", default=list(PAPER_ALGORITHMS), choices=PAPER_ALGORITHMS)
    parser.add_argument("--sizes", nargs="+", default=["quick", "2x256", "paper"], choices=["quick", "2x256", "paper"])
    parser.add_argument("--batch-size", type=integer_at_least(1), default=64)
    parser.add_argument("--seconds", type=positive_number, default=8.0, help="time per implementation and row")
    parser.add_argument("--rounds", type=integer_at_least(1), default=10, help="interleaved rounds per row")
    parser.add_argument(
        "--updates-per-sample",
        type=integer_at_least(1),
        default=None,
        help="updates drawn from the buffer at once (default: what train=quick's loop does per frame)",
    )
