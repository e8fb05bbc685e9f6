"""Small helpers shared by the tests: build an env, start it from an exact state (one link, one UAV
above one user), step it, roll it out; the paper's family's updates; the seeds and the files that
several test files read."""

from pathlib import Path

import torch
from tensordict import TensorDict

from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.designs.agent_done import AgentDone

F64 = {"dtype": "float64"}  # a float64 scenario: make_env(..., **F64)
EVAL_SEED = 10_000  # held-out scenarios, as training evaluates
SEEDS = (11, 12, 13)  # the per-seed stream checks' seeds (env/test_streams.py, learn/algorithms/test_exploration.py)
# the scalar reference as a file (the benchmark's --reference)
REFERENCE = str(Path(__file__).with_name("reference.py"))


def make_env(batch_size: int = 4, seed: int = 0, **scenario) -> UavVlcEnv:
    return UavVlcEnv(ScenarioConfig(**scenario), batch_size=batch_size, seed=seed)


def start_from(env: UavVlcEnv, **state: torch.Tensor) -> TensorDict:
    """Reset ``env`` exactly to the given ``("state", key)`` entries (others drawn at random)."""
    td = TensorDict({("state", key): value for key, value in state.items()}, batch_size=env.batch_size)
    return env.reset(td, set_state=True)


def step_with(env: UavVlcEnv, td: TensorDict, action: torch.Tensor) -> TensorDict:
    td = td.clone()
    td.set(("agents", "action"), action.to(env.dtype))
    return env.step(td)["next"]


def action_for(cfg: ScenarioConfig, batch: int, accel=0.0, assoc=-1.0, power=-1.0) -> torch.Tensor:
    """A constant action ``[B, F, 3 + 2M]``: the three blocks filled with the given values."""
    F, M = cfg.num_uavs, cfg.num_users
    action = torch.empty(batch, F, cfg.action_dim, dtype=getattr(torch, cfg.dtype))
    action[..., :3] = accel
    action[..., 3 : 3 + M] = assoc
    action[..., 3 + M :] = power
    return action


def transitions(env: UavVlcEnv, steps: int, **rollout) -> TensorDict:
    """``steps`` steps of every scenario, flattened ``[B * steps]``, with the per-agent episode ends
    the losses read (what the training collector's postproc writes)."""
    data = env.rollout(steps, break_when_any_done=False, **rollout)
    return AgentDone.from_env(env)(data).reshape(-1)


def poison_critic_loss(monkeypatch, at_call: int = 6) -> None:
    """Make the ``at_call``-th critic loss of ``MultiAgentDDPGLoss`` NaN (a diverging update)."""
    from uavvlc.learn.algorithms.ddpg_loss import MultiAgentDDPGLoss

    original, calls = MultiAgentDDPGLoss.critic_loss, {"n": 0}

    def poisoned(self, batch):
        out = original(self, batch)
        calls["n"] += 1
        if calls["n"] == at_call:
            out["loss_local_critic"] = out["loss_local_critic"] * float("nan")
        return out

    monkeypatch.setattr(MultiAgentDDPGLoss, "critic_loss", poisoned)


def ddpg_updater(loss, hp, demonstrations=None):
    """The paper's family's updates of ``loss`` (its stages and soft target update), as its runs make them."""
    from uavvlc.learn.algorithms.ddpg import ddpg_stages
    from uavvlc.learn.algorithms.soft_update import SoftTargetUpdate
    from uavvlc.learn.run.update import Updater

    return Updater(ddpg_stages(loss, loss.algo, hp, demonstrations), SoftTargetUpdate(loss, hp.tau), seeds=loss.seeds)


def one_link(altitude=20.0, offset=0.0, **scenario):
    """One UAV right above (or ``offset`` m beside) one user at the disk's centre."""
    env = make_env(1, num_uavs=1, num_users=1, user_mobility="static", **F64, **scenario)
    td = start_from(
        env,
        uav_position=torch.tensor([[[25.0 + offset, 25.0, altitude]]]),
        user_position=torch.tensor([[[25.0, 25.0, 0.0]]]),
    )
    return env, td


def one_uav_one_user(**scenario):
    """One UAV at 10 m (moving) and one static user 10 m east of it (the designs' checks by hand)."""
    env = make_env(1, num_uavs=1, num_users=1, user_mobility="static", max_users_per_uav=1, **scenario)
    td = start_from(
        env,
        uav_position=torch.tensor([[[25.0, 25.0, 10.0]]]),
        uav_velocity=torch.tensor([[[1.0, 0.0, -0.5]]]),
        user_position=torch.tensor([[[35.0, 25.0, 0.0]]]),
    )
    return env, td


def random_rollout(env, steps, generator_seed=0):
    torch.manual_seed(generator_seed)
    return env.rollout(steps, break_when_any_done=False)


def env_factory(seed):
    """A small env, built by a ``ParallelEnv``'s worker processes: here, so that they can import it."""
    return UavVlcEnv(ScenarioConfig(decisions_per_frame=5, frames_per_episode=2), batch_size=2, seed=seed)
