"""Benchmarks: ``python -m uavvlc.bench env`` and ``python -m uavvlc.bench train``.

Every figure is printed beside a baseline measured in the same process, with the ratio:
for the env, the scalar reference of ``tests/reference.py`` (plain Python loops, one scenario
at a time), which is also what the differential test checks the env against; for the training
update, a straightforward per-agent loop over plain ``nn.Sequential`` networks (``NaiveUpdate``).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import torch

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv

REFERENCE_PATH = Path(__file__).resolve().parents[1] / "tests" / "reference.py"


def load_reference():
    """The scalar reference, from a source checkout (it lives with the tests)."""
    if not REFERENCE_PATH.exists():
        return None
    spec = importlib.util.spec_from_file_location("uavvlc_scalar_reference", REFERENCE_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def time_rollout(cfg: ScenarioConfig, batch: int, seconds: float, device: str) -> tuple[float, int]:
    """Seconds per step of ``env.rollout`` with random actions (the spec's ``rand``)."""
    env = UavVlcEnv(cfg, batch_size=batch, device=device, seed=0)
    env.rollout(3, break_when_any_done=False)  # warm-up
    steps = 8
    while True:
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds or steps >= 4096:
            return elapsed / steps, steps
        steps = min(4096, max(steps * 2, int(steps * seconds / max(elapsed, 1e-6))))


def time_step(cfg: ScenarioConfig, batch: int, seconds: float, device: str) -> float:
    """Seconds per ``env.step`` on one tensordict, without a rollout's bookkeeping and stacking.

    The tensordict is a mid-frame one (as most of a rollout's are), and its ``"next"`` entry is
    dropped after each step, so each step sees the same input as a rollout's step would.
    """
    env = UavVlcEnv(cfg, batch_size=batch, device=device, seed=0)
    td = env.rand_action(env.step_mdp(env.step(env.rand_action(env.reset()))))
    env.step(td).pop("next")
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(td).pop("next")
        steps += 1
    return (time.perf_counter() - start) / steps


def time_reference(reference, cfg: ScenarioConfig, seconds: float) -> float:
    """Seconds per scenario-step of the scalar reference, on random states and actions."""
    env = UavVlcEnv(cfg, batch_size=1, seed=0)
    state = {key: value[0].tolist() for key, value in env.random_state().items()}
    state["slot"] = 1  # mid-frame: no user velocity redraw (the reference draws none)
    generator = torch.Generator().manual_seed(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        action = (torch.rand(cfg.num_uavs, cfg.action_dim, generator=generator) * 2 - 1).tolist()
        out = reference.reference_step(cfg, state, action)
        state = {key: out[key] for key in ("uav_position", "uav_velocity", "uav_acceleration")} | {
            "user_position": out["user_position"],
            "user_velocity": out["user_velocity"],
            "slot": 1,
        }
        steps += 1
    return (time.perf_counter() - start) / steps


def bench_env(args: argparse.Namespace) -> None:
    reference = None if args.no_reference else load_reference()
    print(
        f"# env.rollout with random actions; torch threads={torch.get_num_threads()}, device={args.device}, "
        f"slots per decision S={args.slots_per_decision}"
    )
    if reference is None:
        print("# scalar reference not found (run from a source checkout): no ratio column")
    print(
        "| F | M | B | decisions/s | env-slots/s | ns per link-slot | step-only slots/s | reference slots/s | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for num_uavs, num_users in args.sizes:
        cfg = ScenarioConfig(
            num_uavs=num_uavs,
            num_users=num_users,
            slots_per_frame=100,
            decisions_per_frame=100 // args.slots_per_decision,
            frames_per_episode=10_000,
        )
        reference_step = time_reference(reference, cfg, args.seconds) if reference else None
        reference_slots = cfg.slots_per_decision / reference_step if reference_step else None
        for batch in args.batches:
            step, _ = time_rollout(cfg, batch, args.seconds, args.device)
            step_only = batch * cfg.slots_per_decision / time_step(cfg, batch, args.seconds / 2, args.device)
            decisions = batch / step
            slots = decisions * cfg.slots_per_decision
            per_link = step / (batch * num_uavs * num_users * cfg.slots_per_decision) * 1e9
            ref_col = f"{reference_slots:,.0f}" if reference_slots else "-"
            ratio = _ratio(slots / reference_slots) if reference_slots else "-"
            print(
                f"| {num_uavs} | {num_users} | {batch} | {decisions:,.0f} | {slots:,.0f} | {per_link:.1f} | "
                f"{step_only:,.0f} | "
                f"{ref_col} | {ratio} |",
                flush=True,
            )


# --- training updates -------------------------------------------------------------------------
PAPER_SIZES = {"actor_hidden": [1024, 512], "local_critic_hidden": [512, 256], "global_critic_hidden": [1024, 512, 256]}
WIDE_SIZES = {"actor_hidden": [256, 256], "local_critic_hidden": [256, 256], "global_critic_hidden": [256, 256]}


class NaiveUpdate:
    """The straightforward baseline: one ``nn.Sequential`` per agent and critic, Python loops over
    agents, one optimizer per network, targets as deep copies. Same algorithm, same sizes."""

    def __init__(self, algo, hp, n_agents: int, obs_dim: int, act_dim: int):
        import copy

        from torch import nn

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


def bench_train(args: argparse.Namespace) -> None:
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.objectives import SoftUpdate

    from uavvlc.learn.config import AlgoConfig, TrainConfig
    from uavvlc.train import BUFFER_KEYS, build_loss, make_optimizers, update

    algos = {
        "modified": AlgoConfig(),
        "maddpg": AlgoConfig(name="maddpg", critic="centralized", twin_global_critic=False, policy_delay=1),
        "dec_maddpg": AlgoConfig(name="dec_maddpg", critic="decentralized", twin_global_critic=False, policy_delay=1),
        "ddpg": AlgoConfig(name="ddpg", critic="joint", twin_global_critic=False, policy_delay=1),
    }
    env = UavVlcEnv(ScenarioConfig(), batch_size=64, seed=0)
    data = env.rollout(32, break_when_any_done=False).reshape(-1).select(*BUFFER_KEYS)
    n_agents, obs_dim = data["agents", "observation"].shape[-2:]
    act_dim = data["agents", "action"].shape[-1]
    print(f"# one update on a batch of {args.batch_size}, F={n_agents}; torch threads={torch.get_num_threads()}")
    print("| algo | sizes | updates/s | ms/update | naive ms/update | speed-up | decisions/s at 1 update/decision |")
    print("|---|---|---|---|---|---|---|")
    for sizes_name, sizes in (("paper", PAPER_SIZES), ("2x256", WIDE_SIZES)):
        hp = TrainConfig(batch_size=args.batch_size, **sizes)
        for name in args.algos:
            algo = algos[name]
            torch.manual_seed(0)
            loss = build_loss(env, algo, hp)
            target_updater = SoftUpdate(loss, tau=hp.tau)
            buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(len(data)), batch_size=args.batch_size)
            buffer.extend(data)
            actor_optim, critic_optim = make_optimizers(loss, hp)
            optims = (critic_optim, actor_optim)
            state = {"updates": 0}

            def ours(loss=loss, buffer=buffer, optims=optims, target_updater=target_updater, algo=algo, state=state):
                update(loss, buffer, *optims, target_updater, algo, state, save=None)

            naive = NaiveUpdate(algo, hp, n_agents, obs_dim, act_dim)
            ours_s = _time_calls(ours, args.seconds)
            naive_s = _time_calls(lambda naive=naive, buffer=buffer: naive.step(buffer.sample()), args.seconds)
            act_s = _time_policy_step(loss.actor_network, args.seconds)
            print(
                f"| {name} | {sizes_name} | {1 / ours_s:,.1f} | {ours_s * 1e3:.1f} | {naive_s * 1e3:.1f} | "
                f"{_ratio(naive_s / ours_s)} | {1 / (ours_s + act_s):,.1f} |",
                flush=True,
            )


def _time_calls(fn, seconds: float) -> float:
    for _ in range(3):
        fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or calls < 5:
        fn()
        calls += 1
    return (time.perf_counter() - start) / calls


def _time_policy_step(actor, seconds: float) -> float:
    """Seconds per decision of collection at the paper's one scenario: actor forward plus env step."""
    env = UavVlcEnv(ScenarioConfig.paper(), batch_size=1, seed=0)
    td = env.reset()

    def one():
        nonlocal td
        with torch.no_grad():
            td = env.step(actor(td))["next"]

    return _time_calls(one, seconds / 4)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m uavvlc.bench", description=__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    env = sub.add_parser("env", help="env.rollout throughput against the scalar reference")
    env.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    env.add_argument("--sizes", type=_size, nargs="+", default=[(3, 9), (5, 15)], help="F,M pairs, e.g. 3,9 5,15")
    env.add_argument("--slots-per-decision", type=int, default=1, choices=[1, 2, 4, 5, 10, 20, 25, 50, 100])
    env.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    env.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    env.add_argument("--device", default="cpu")
    env.add_argument("--no-reference", action="store_true")
    train = sub.add_parser("train", help="update throughput of the four algorithms against a naive loop")
    train.add_argument("--algos", nargs="+", default=["modified", "maddpg", "dec_maddpg", "ddpg"])
    train.add_argument("--batch-size", type=int, default=64)
    train.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    train.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = parser.parse_args(argv)
    if getattr(args, "threads", None):
        torch.set_num_threads(args.threads)
    if args.what == "env":
        bench_env(args)
    elif args.what == "train":
        bench_train(args)


def _ratio(value: float) -> str:
    return f"{value:.2f}x" if value < 10 else f"{value:,.0f}x"


def _size(text: str) -> tuple[int, int]:
    try:
        num_uavs, num_users = (int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected F,M such as 3,9") from None
    return num_uavs, num_users


if __name__ == "__main__":
    main(sys.argv[1:])
