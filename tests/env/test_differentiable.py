"""The differentiable path (SPEC 8c): the same numbers as the fast path, one autograd graph from
the commands (and a tracked state) to the reward and the observation, its gradients those of
finite differences where the model is smooth, and the surrogates' where it has steps."""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import step_mdp

from uavvlc.env import UavVlcEnv
from uavvlc.env.layout import tracked

DOUBLE = {"dtype": "float64", "user_mobility": "static"}
FOV = math.radians(60.0)


def env_at(uavs, users, batch=1, **scenario):
    """A differentiable float64 env reset to UAVs and users at rest at the given positions."""
    F, M = len(uavs), len(users)
    cfg = {**DOUBLE, "num_uavs": F, "num_users": M, "differentiable": True, **scenario}
    env = UavVlcEnv(cfg, batch_size=batch, seed=0)
    state = env.reset().get("state").clone()
    state["uav_position"] = torch.tensor([uavs] * batch, dtype=torch.float64)
    state["user_position"] = torch.tensor([users] * batch, dtype=torch.float64)
    state["uav_velocity"] = torch.zeros_like(state["uav_position"])
    state["user_velocity"] = torch.zeros_like(state["user_position"])
    return env, env.reset(TensorDict({"state": state}, batch_size=[batch]), set_state=True)


def action_of(env, motion, preference, power):
    """``[1, F, 3 + 2M]`` with each UAV's motion command and every link's preference and power command."""
    F, M = env.cfg.num_uavs, env.cfg.num_users
    parts = [torch.full((1, F, 3), motion), torch.full((1, F, M), preference), torch.full((1, F, M), power)]
    return torch.cat(parts, -1).to(torch.float64)


def step_reward(env, start, action, uav_position=None):
    """The UAVs' summed local reward of one step from ``start`` (optionally at other UAV positions)."""
    td = start.clone()
    if uav_position is not None:
        td.set(("state", "uav_position"), uav_position)
    td.set(("agents", "action"), action)
    return env.step(td).get(("next", "agents", "reward")).sum()


def finite_difference(f, x, eps=1e-6):
    grad = torch.zeros_like(x)
    for i in range(x.numel()):
        dx = torch.zeros_like(x).view(-1)
        dx[i] = eps
        dx = dx.view_as(x)
        with torch.no_grad():
            grad.view(-1)[i] = (f(x + dx) - f(x - dx)) / (2 * eps)
    return grad


def autograd_of(f, x):
    leaf = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(f(leaf), leaf)
    return grad


def edge_offset(z, degrees):
    """The horizontal distance at which a user below a UAV at height ``z`` sits at ``degrees`` off axis."""
    return z * math.tan(math.radians(degrees))


LAYOUTS = {
    "straight above": ([[25.0, 25.0, 20.0]], [[25.0, 25.0, 0.0]]),
    "off axis": ([[30.0, 22.0, 15.0]], [[25.0, 25.0, 0.0], [27.0, 21.0, 0.0]]),
    "near the field-of-view edge": ([[25.0 + edge_offset(12.0, 58.0), 25.0, 12.0]], [[25.0, 25.0, 0.0]]),
    "two UAVs with CoMP": ([[20.0, 25.0, 14.0], [31.0, 26.0, 18.0]], [[25.0, 25.0, 0.0], [22.0, 24.0, 0.0]]),
}


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_the_gradient_in_the_uavs_positions_is_the_finite_differences(layout):
    uavs, users = LAYOUTS[layout]
    env, start = env_at(uavs, users, surrogate={"kind": "none"})
    action = action_of(env, 0.0, 0.5, -0.5)  # hovering, below every power budget's kink, all links wanted

    def reward(q):
        return step_reward(env, start, action, q)

    q = start.get(("state", "uav_position"))
    exact = autograd_of(reward, q)
    assert exact.abs().max() > 0
    torch.testing.assert_close(exact, finite_difference(reward, q), rtol=1e-5, atol=1e-9)
    if layout == "straight above":  # symmetric: nothing to gain sideways, the rate grows lower down
        assert exact[0, 0, :2].abs().max() < 1e-9 * exact[0, 0, 2].abs() and exact[0, 0, 2] < 0


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_the_gradient_in_the_commands_is_the_finite_differences(layout):
    """The power commands through the rates, the motion commands through the slots' positions
    (a step moves a UAV by millimetres: their differences need a wider step)."""
    uavs, users = LAYOUTS[layout]
    env, start = env_at(uavs, users, surrogate={"kind": "none"})
    action = action_of(env, 0.2, 0.5, -0.5)

    def reward(a):
        return step_reward(env, start, a)

    exact = autograd_of(reward, action)
    M = env.cfg.num_users
    assert exact[..., 3 + M :].abs().min() > 0  # every served link's power matters
    assert exact[..., 3 : 3 + M].abs().max() == 0  # the association is held (discrete)
    assert exact[..., :3].abs().min() > 0
    differences = {"motion": finite_difference(reward, action, 1e-3), "power": finite_difference(reward, action)}
    torch.testing.assert_close(exact[..., :3], differences["motion"][..., :3], rtol=1e-4, atol=1e-14)
    torch.testing.assert_close(exact[..., 3:], differences["power"][..., 3:], rtol=1e-5, atol=1e-12)


def test_deep_in_the_cone_the_surrogate_changes_no_gradient():
    uavs, users = LAYOUTS["straight above"]
    env, start = env_at(uavs, users)  # the default surrogate: margin 0.5, tau 0.02
    env_exact, _ = env_at(uavs, users, surrogate={"kind": "none"})
    action = action_of(env, 0.0, 0.5, -0.5)
    q = start.get(("state", "uav_position"))
    with_surrogate = autograd_of(lambda x: step_reward(env, start, action, x), q)
    exact = autograd_of(lambda x: step_reward(env_exact, start, action, x), q)
    torch.testing.assert_close(with_surrogate, exact, rtol=1e-8, atol=1e-12)


def test_a_wanted_user_just_outside_the_cone_draws_the_uav_only_through_the_outage_surrogate():
    """A UAV whose one user sits 61 deg off its axis: no gain, so not served, the user in outage;
    moving toward the user (or up) brings it into view. The exact gradient and the cut's
    surrogate (an unserved link carries no power) see nothing; the outage surrogate does."""
    z = 12.0
    uavs, users = [[25.0 + edge_offset(z, 61.0), 25.0, z]], [[25.0, 25.0, 0.0]]
    surrogates = {"exact": {"kind": "none"}, "cut only": {"outage_temperature": 1e-9}, "default": {}}
    grads = {}
    for name, surrogate in surrogates.items():
        env, start = env_at(uavs, users, surrogate=surrogate)
        action = action_of(env, 0.0, 0.5, -0.5)
        q = start.get(("state", "uav_position"))
        grads[name] = autograd_of(lambda x, env=env, start=start, a=action: step_reward(env, start, a, x), q)
    assert grads["exact"].abs().max() == 0 and grads["cut only"].abs().max() == 0
    toward, sideways, up = grads["default"][0, 0]
    assert toward < 0 and up > 0 and sideways.abs() < 1e-6 * toward.abs()


def test_the_outage_surrogate_pushes_a_served_user_away_from_the_edge():
    """In view at 58 deg: no outage, yet the outage surrogate's gradient pulls the UAV toward the
    user (the hedge against the users' motion), beyond the rate's own gradient."""
    uavs, users = LAYOUTS["near the field-of-view edge"]
    grads = {}
    for name, surrogate in {"exact": {"kind": "none"}, "outage only": {"fov_temperature": 1e-9}}.items():
        env, start = env_at(uavs, users, surrogate=surrogate)
        action = action_of(env, 0.0, 0.5, -0.5)
        q = start.get(("state", "uav_position"))
        grads[name] = autograd_of(lambda x, env=env, start=start, a=action: step_reward(env, start, a, x), q)
        assert float(step_reward(env, start, action)) > -1.0  # no outage (kappa = 2 would show)
    assert grads["outage only"][0, 0, 0] < grads["exact"][0, 0, 0]  # more pull toward the user at -x


@pytest.mark.parametrize("scenario", [{}, {"comp": False}, {"dtype": "float64", "num_users": 4}])
def test_both_paths_give_the_same_numbers(scenario):
    """A rollout with random commands (boundaries hit, users moving), tracked or not: every entry equal."""
    outputs = []
    for differentiable in (False, True):
        env = UavVlcEnv(
            {**scenario, "differentiable": differentiable, "max_acceleration_axis": 400.0, "max_velocity_axis": 100.0},
            8,
            seed=3,
        )
        gen = torch.Generator().manual_seed(5)
        td = env.reset()
        steps = []
        for _ in range(40):
            action = torch.rand(8, env.cfg.num_uavs, env.cfg.action_dim, generator=gen, dtype=env.dtype) * 2 - 1
            td.set(("agents", "action"), action.requires_grad_(differentiable))
            out = env.step(td)
            steps.append(out.get("next").detach())
            td = step_mdp(out)
        outputs.append(torch.stack(steps))
        if differentiable:
            assert out.get(("next", "agents", "reward")).requires_grad
            assert out.get(("next", "agents", "observation")).requires_grad
    assert (outputs[0]["info", "boundary_hits"] > 0).any()
    for key, value in outputs[0].items(True, True):
        assert torch.equal(value, outputs[1].get(key)), key


def test_off_the_fast_path_detaches_whatever_autograd_records():
    env = UavVlcEnv({"differentiable": False}, 2, seed=0)
    td = env.reset()
    td.set(("agents", "action"), torch.zeros(2, 3, env.cfg.action_dim, requires_grad=True))
    out = env.step(td)
    assert not any(tracked(v) for v in out.get("next").values(True, True) if v.is_floating_point())


def test_the_gradient_flows_through_the_state_over_a_frame_and_torchrls_rollout():
    """A motion command's effect shows only in later steps (it is held for the frame): the gradient
    of two frames' reward in the first frame's command equals finite differences, and TorchRL's
    ``rollout`` with the command in the graph gives the same gradient as a hand-written loop."""
    uavs, users = [[29.0, 23.0, 15.0]], [[25.0, 25.0, 0.0]]
    env, start = env_at(uavs, users, surrogate={"kind": "none"})
    steps = 2 * env.cfg.decisions_per_frame

    def episode_reward(command):
        td, total = start.clone(), 0.0
        for _ in range(steps):
            rest = action_of(env, 0.0, 0.5, -0.5)[..., 3:]
            td.set(("agents", "action"), torch.cat([command, rest], -1))
            td = env.step(td)
            total = total + td.get(("next", "agents", "reward")).sum()
            td = step_mdp(td)
        return total

    command = torch.full((1, 1, 3), 0.3, dtype=torch.float64)
    exact = autograd_of(episode_reward, command)
    assert exact.abs().min() > 0
    torch.testing.assert_close(exact, finite_difference(episode_reward, command), rtol=1e-5, atol=1e-12)

    leaf = command.clone().requires_grad_(True)
    rest = action_of(env, 0.0, 0.5, -0.5)[..., 3:]
    policy = TensorDictModule(
        lambda obs: torch.cat([leaf, rest], -1).expand(obs.shape[0], 1, -1),
        in_keys=[("agents", "observation")],
        out_keys=[("agents", "action")],
    )
    rollout = env.rollout(steps, policy, tensordict=start.clone(), auto_reset=False, break_when_any_done=False)
    (through_rollout,) = torch.autograd.grad(rollout.get(("next", "agents", "reward")).sum(), leaf)
    torch.testing.assert_close(through_rollout, exact, rtol=1e-12, atol=0)


@pytest.mark.parametrize("layout", ["off axis", "two UAVs with CoMP"])
def test_the_observations_gradient_is_the_finite_differences(layout):
    """Every feature of the next observation (positions, velocities, gains' logs, interference
    levels) in the UAVs' positions, through a random weighting of them."""
    uavs, users = LAYOUTS[layout]
    env, start = env_at(uavs, users, surrogate={"kind": "none"})
    action = action_of(env, 0.2, 0.5, -0.5)
    weights = torch.rand(start.get(("agents", "observation")).shape, generator=torch.Generator().manual_seed(0))

    def features(q):
        td = start.clone()
        td.set(("state", "uav_position"), q)
        td.set(("agents", "action"), action)
        return (env.step(td).get(("next", "agents", "observation")) * weights.to(q.dtype)).sum()

    q = start.get(("state", "uav_position"))
    exact = autograd_of(features, q)
    assert exact.abs().min() > 0
    torch.testing.assert_close(exact, finite_difference(features, q), rtol=1e-5, atol=1e-9)


def test_without_the_hedge_the_outage_surrogate_acts_only_at_users_in_outage():
    """``surrogate.outage_hedge=false``: at a served user in view the gradient is the exact one
    (no push of the cone's edge away from it); at a wanted user out of view it still pulls."""
    exact_env, start = env_at(*LAYOUTS["near the field-of-view edge"], surrogate={"kind": "none"})
    no_hedge = {"fov_temperature": 1e-9, "outage_hedge": False}
    env, _ = env_at(*LAYOUTS["near the field-of-view edge"], surrogate=no_hedge)
    action = action_of(env, 0.0, 0.5, -0.5)
    q = start.get(("state", "uav_position"))
    served = autograd_of(lambda x: step_reward(env, start, action, x), q)
    exact = autograd_of(lambda x: step_reward(exact_env, start, action, x), q)
    torch.testing.assert_close(served, exact, rtol=1e-9, atol=1e-15)
    z = 12.0
    env, start = env_at([[25.0 + edge_offset(z, 61.0), 25.0, z]], [[25.0, 25.0, 0.0]], surrogate=no_hedge)
    toward, _, up = autograd_of(lambda x: step_reward(env, start, action, x), start.get(("state", "uav_position")))[
        0, 0
    ]
    assert toward < 0 and up > 0
