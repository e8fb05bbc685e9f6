"""The analytic-gradient family (``uavvlc/learn/algorithms/shac.py``, its loss and loop; SPEC 8c):
the actor's loss is the window's return through the physics (its gradient the finite differences'),
the critic's targets TorchRL's TD(lambda) of the team's return, end to end through the run, an exact
resume from a window's end, and its refusals."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives.value.functional import vec_td_lambda_return_estimate

from runs import compose_run, ends_beside_the_references, loop_for, resumes_exactly
from uavvlc.config import ConfigError
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.train import train

SHAC = ["algo=shac", "algo.window_frames=5"]
GAMMA = 0.9


class ConstantValue(torch.nn.Module):
    """``V(o) = c * o[..., 0]``: a critic whose values a test can write down."""

    def __init__(self, c: float):
        super().__init__()
        self.c = torch.nn.Parameter(torch.tensor(c))

    def forward(self, observation):
        return self.c * observation[..., :1]


def shac_loss(c: float = 0.5):
    from tensordict.nn import TensorDictModule

    from uavvlc.learn.algorithms.shac_loss import ShacLoss

    critic = TensorDictModule(ConstantValue(c), [("agents", "observation")], [("agents", "state_value")])
    actor = TensorDictModule(torch.nn.Identity(), [("agents", "observation")], [("agents", "action")])
    loss = ShacLoss(actor, critic, gamma=GAMMA)
    return loss.make_value_estimator(gamma=GAMMA, lmbda=0.8)


def window(batch=2, horizon=4, agents=3, terminated_last=False, seed=0):
    gen = torch.Generator().manual_seed(seed)
    obs = torch.rand(batch, horizon, agents, 2, generator=gen)
    next_obs = torch.rand(batch, horizon, agents, 2, generator=gen)
    reward = torch.rand(batch, horizon, agents, 1, generator=gen) - 0.5
    terminated = torch.zeros(batch, horizon, agents, 1, dtype=torch.bool)
    terminated[:, -1] = terminated_last
    nxt = {("agents", "observation"): next_obs, ("agents", "reward"): reward}
    nxt |= {("agents", "done"): terminated.clone(), ("agents", "terminated"): terminated}
    return TensorDict({("agents", "observation"): obs, "next": TensorDict(nxt, [batch, horizon])}, [batch, horizon])


@pytest.mark.parametrize("terminated", [False, True])
def test_the_actor_loss_is_minus_the_windows_discounted_team_return_with_the_target_critics_tail(terminated):
    loss, data = shac_loss(0.5), window(terminated_last=terminated)
    reward = data["next", "agents", "reward"].mean((-2, -1))  # [B, H]: the team's
    horizon = reward.shape[-1]
    expected = []
    for b in range(reward.shape[0]):
        ret = sum(GAMMA**t * float(reward[b, t]) for t in range(horizon))
        tail = 0.5 * float(data["next", "agents", "observation"][b, -1, :, 0].mean())
        expected.append(ret + (0.0 if terminated else GAMMA**horizon * tail))
    got = loss.actor_loss(data)["loss_actor"]
    assert math.isclose(float(got), -sum(expected) / len(expected) / horizon, rel_tol=1e-6)
    loss.critic_network.module.c.data.fill_(9.0)  # the online critic: not the actor loss's
    assert float(loss.actor_loss(data)["loss_actor"]) == float(got)


def test_the_saturation_penalty_is_c_times_the_mean_square_of_the_actors_pre_tanh_outputs():
    loss, data = shac_loss(0.5), window()
    data.set(("agents", "param"), torch.full((2, 4, 3, 2), 3.0))
    assert "loss_saturation" not in loss.actor_loss(data).keys()
    loss.saturation_penalty = 0.01
    assert math.isclose(float(loss.actor_loss(data)["loss_saturation"]), 0.01 * 9.0, rel_tol=1e-6)


def test_the_critics_targets_are_torchrls_td_lambda_of_the_team_return_by_the_target_critic():
    loss, data = shac_loss(0.5), window(terminated_last=True)
    targets = loss.value_targets(data).get(("agents", "value_target"))  # [B, H, F, 1]
    team = data["next", "agents", "reward"].mean(-2, keepdim=True).expand(-1, -1, 3, -1)
    next_value = 0.5 * data["next", "agents", "observation"][..., :1]
    done = data["next", "agents", "terminated"]
    expected = vec_td_lambda_return_estimate(
        GAMMA, 0.8, next_value.transpose(1, 2), team.transpose(1, 2), done.transpose(1, 2), done.transpose(1, 2)
    ).transpose(1, 2)  # the time dim second to last, TorchRL's functional layout
    torch.testing.assert_close(targets, expected)
    # where the episode ends nothing is bootstrapped: every UAV's target is the team's reward
    torch.testing.assert_close(targets[:, -1], team[:, -1])


def test_the_windows_gradient_is_the_finite_differences_of_its_return():
    """One window through the differentiable float64 env (no surrogate): the actor loss's gradient
    in an actor weight is the finite difference of the window's return."""
    loop, algorithm, env, _ = loop_for(*SHAC, "scenario=L1", "scenario.dtype=float64", "scenario.surrogate.kind=none")
    policy, weight = algorithm.collection_policy(), next(algorithm.actor.parameters())

    def window_loss():
        env.set_seed(3)
        collector = loop.make_collector(
            policy, env.batch_size[0] * 10, env.batch_size[0] * 20, 0, AgentDone.from_env(env)
        )
        for _ in collector:
            pass
        return algorithm.loss.actor_loss(collector.window())["loss_actor"]

    (exact,) = torch.autograd.grad(window_loss(), weight)
    index, eps = (0,) * weight.dim(), 1e-5
    with torch.no_grad():
        weight[index] += eps
        up = float(window_loss())
        weight[index] -= 2 * eps
        down = float(window_loss())
        weight[index] += eps
    assert exact[index] != 0
    assert math.isclose(float(exact[index]), (up - down) / (2 * eps), rel_tol=1e-4)


def test_shac_trains_end_to_end_one_actor_step_a_window(tmp_path):
    summary = train(compose_run(*SHAC), tmp_path)
    ends_beside_the_references(summary, tmp_path, "train/loss_actor")
    assert summary["updates"] == summary["frames"] // 5  # a window of 5 frames: one actor step
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "train/loss_critic" in header


@pytest.mark.parametrize(
    "extra",
    [
        ["control.allocation=heuristic", "scenario=L1"],
        ["design.relative_features=true", "train.actor_saturation_penalty=0.01", "algo.exploration=true"],
    ],
    ids=["partial-control-L1", "relative-saturation-exploration"],
)
def test_shac_trains_under_partial_control_and_its_options(tmp_path, extra):
    summary = train(compose_run(*SHAC, *extra), tmp_path)
    ends_beside_the_references(summary, tmp_path, "train/loss_actor")


def test_the_temperatures_anneal_geometrically_toward_the_end_and_then_hold():
    _, algorithm, env, _ = loop_for(*SHAC, "algo.temperature_end=0.0002", "scenario.surrogate.fov_temperature=0.02")
    halfway = algorithm.anneal_frames // 2
    algorithm.frame_done(halfway)
    expected = 0.02 * (0.0002 / 0.02) ** (halfway / algorithm.anneal_frames)
    assert math.isclose(env.temperatures.field_of_view, expected, rel_tol=1e-9)
    algorithm.frame_done(algorithm.anneal_frames + 3)
    assert math.isclose(env.temperatures.outage, 0.0002, rel_tol=1e-9)


@pytest.mark.parametrize("anneal", [[], ["algo.temperature_end=0.001"]], ids=["fixed", "annealed"])
def test_shac_resumed_from_a_windows_end_ends_with_the_uninterrupted_numbers(tmp_path, anneal):
    resumes_exactly(tmp_path, "algo=shac", "algo.window_frames=1", "train.checkpoint_every_decisions=120", *anneal)


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["algo=shac"], "algo.window_frames"),  # 10 does not divide the tiny runs' 5 frames
        ([*SHAC, "train.n_step=3"], "train.n_step"),
        ([*SHAC, "design.residual=heuristic"], "design.residual"),
        ([*SHAC, "design.demonstrations=10"], "design.demonstrations"),
        ([*SHAC, "algo.critic_iterations=0"], "algo.critic_iterations"),
    ],
)
def test_what_shac_does_not_do_is_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()
