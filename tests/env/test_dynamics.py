"""One decision step of the scenario (``uavvlc/env/dynamics.py``): what a frame's first step sets
(the acceleration, or the velocity of the constant-velocity baselines) and carries after it, and
the whole step against the scalar reference (``tests/reference.py``): the differential tests.

Hypothesis draws the structure of each case (F, M, B, slot layout, motion, CoMP, interference
switch, alpha, phase in the frame, ties in the actions, ...); the float values of the states and
actions come from a ``random.Random`` seeded by a drawn integer, so that positions and gains are
generic (no accidental symmetric configurations), with some entities deliberately placed near the
rim, the ceiling and the floor with fast outward velocities, duplicated UAVs (ties in ``h`` for
CoMP-off) and duplicated users (equal gains under NOMA).

Everything is float64 and compared at rtol 1e-5, with an absolute tolerance of 1e-12 of each
quantity's natural scale (it only matters where values are exactly zero)."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

import torch
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict

import reference as ref
from helpers import F64, action_for, make_env, random_rollout, start_from, step_with
from uavvlc.config import ScenarioConfig
from uavvlc.env import UavVlcEnv


def test_acceleration_changes_only_at_frame_starts():
    env = make_env(4, decisions_per_frame=5, frames_per_episode=4)
    td = random_rollout(env, 20)
    acc = td["next", "state", "uav_acceleration"]
    changed = (acc[:, 1:] != acc[:, :-1]).any(-1).any(-1)  # [B, steps-1]: step i+1 differs from i
    step_index = torch.arange(1, 20)
    assert not changed[:, step_index % 5 != 0].any()
    assert changed[:, step_index % 5 == 0].all()
    # and it equals a_max * u_acc of the frame's first action
    first = td["agents", "action"][:, ::5, :, :3].clamp(-1, 1) * 2.0
    torch.testing.assert_close(acc[:, ::5], first)


def test_constant_velocity_sets_velocity_at_frame_start():
    env = make_env(2, motion="constant_velocity", decisions_per_frame=5, **F64)
    td = start_from(env, uav_position=torch.tensor([[25.0, 25.0, 50.0]]).expand(2, 3, 3).clone())
    out = step_with(env, td, action_for(env.cfg, 2, accel=0.5))
    torch.testing.assert_close(out["state", "uav_velocity"], torch.full((2, 3, 3), 5.0, dtype=torch.float64))
    torch.testing.assert_close(
        out["state", "uav_position"] - td["state", "uav_position"],
        torch.full((2, 3, 3), 5.0 * 0.02, dtype=torch.float64),  # N/K = 20 slots of 1 ms at 5 m/s
    )
    assert (out["state", "uav_acceleration"] == 0).all()


def test_bounded_constant_velocity_changes_by_at_most_one_frame_of_acceleration():
    # [D3b]: at a frame start v = clip(v + 2 m/s^2 * 0.1 s * u, ±10): at most 0.2 m/s per axis
    env = make_env(16, motion="constant_velocity_bounded", decisions_per_frame=5, **F64)
    td = random_rollout(env, 40)  # 8 frames
    vel = td["next", "state", "uav_velocity"]  # [B, steps, F, 3]
    no_hit = (td["next", "info", "boundary_hits"] == 0).squeeze(-1)
    before = torch.cat([torch.zeros_like(vel[:, :1]), vel[:, :-1]], 1)
    change = (vel - before).abs()
    step_index = torch.arange(40)
    assert (change[:, step_index % 5 == 0][no_hit[:, step_index % 5 == 0]] <= 0.2 + 1e-9).all()
    assert change[:, step_index % 5 == 0].max() > 0.15  # the bound is reached, not undercut
    assert (change[:, step_index % 5 != 0][no_hit[:, step_index % 5 != 0]] == 0).all()  # held
    command = td["agents", "action"][:, 0, :, :3].clamp(-1, 1)
    torch.testing.assert_close(vel[:, 0], 0.2 * command)  # from rest


RTOL = 1e-5


ATOL_REL = 1e-12


# S -> (N, K) layouts with S = N / K
SLOT_LAYOUTS = {1: [(10, 10), (4, 4), (1, 1)], 3: [(30, 10), (6, 2), (3, 1)], 10: [(100, 10), (20, 2), (10, 1)]}


INFO_FM = (
    "channel_gain",
    "power",
    "sinr",
    "link_rate",
    "interference_intra",
    "interference_inter",
)


INFO_SCALAR = ("total_rate", "total_power", "outage_fraction")


INFO_COUNTS = ("comp_users", "served_users")


# case generation
@dataclass
class Case:
    cfg_kwargs: dict[str, Any]
    states: list[dict[str, Any]]
    actions: list[list[list[float]]]
    extra_actions: list[list[list[list[float]]]] = field(default_factory=list)  # [step][b]

    @property
    def cfg(self) -> ScenarioConfig:
        return ScenarioConfig(**self.cfg_kwargs).validate()

    def __repr__(self) -> str:  # what hypothesis prints for a falsifying example
        return (
            f"Case(cfg_kwargs={self.cfg_kwargs!r},\n     states={self.states!r},\n"
            f"     actions={self.actions!r},\n     extra_actions={self.extra_actions!r})"
        )


def _disk_point(rng: random.Random, cfg: ScenarioConfig, near_rim: bool) -> tuple[float, float, float]:
    """(x, y, theta) uniform over the disk's area, or within 5 cm inside the rim."""
    radius = cfg.area_radius
    rr = radius - rng.uniform(1e-4, 0.05) if near_rim else radius * math.sqrt(rng.random())
    th = rng.uniform(0.0, 2.0 * math.pi)
    return cfg.area_center_x + rr * math.cos(th), cfg.area_center_y + rr * math.sin(th), th


def _clip(x: float, lim: float) -> float:
    return max(-lim, min(lim, x))


def draw_state(rng: random.Random, cfg: ScenarioConfig, slot: int) -> dict[str, Any]:
    n_f, n_m = cfg.num_uavs, cfg.num_users
    vmax, amax, zmin, zmax = cfg.max_velocity_axis, cfg.max_acceleration_axis, cfg.altitude_min, cfg.altitude_max
    q, v, a = [], [], []
    for f in range(n_f):
        near_rim = rng.random() < 0.3
        x, y, th = _disk_point(rng, cfg, near_rim)
        zr = rng.random()
        if zr < 0.15:
            z = zmax - rng.uniform(1e-4, 0.05)
        elif zr < 0.3:
            z = zmin + rng.uniform(1e-4, 0.05)
        elif zr < 0.4:
            z = rng.uniform(zmin, zmin + 10.0)  # low: narrow cone, many links out of it
        else:
            z = rng.uniform(zmin, zmax)
        vel = [rng.uniform(-vmax, vmax) for _ in range(3)]
        if near_rim:
            out_speed = rng.uniform(2.0, vmax)
            vel[0] = _clip(vel[0] * 0.3 + out_speed * math.cos(th), vmax)
            vel[1] = _clip(vel[1] * 0.3 + out_speed * math.sin(th), vmax)
        if zr < 0.15:
            vel[2] = rng.uniform(1.0, vmax)
        elif zr < 0.3:
            vel[2] = -rng.uniform(1.0, vmax)
        for i in range(3):
            if rng.random() < 0.08:
                vel[i] = rng.choice([-vmax, vmax])  # saturated
            elif rng.random() < 0.1:
                vel[i] *= 0.01  # slow
        if cfg.motion == "constant_acceleration":
            acc = [rng.choice([-amax, amax]) if rng.random() < 0.2 else rng.uniform(-amax, amax) for _ in range(3)]
        else:
            acc = [0.0, 0.0, 0.0]  # the only reachable value under the constant-velocity baselines
        if f > 0 and rng.random() < 0.15:  # duplicate of UAV 0's position: exact ties in h
            x, y, z = q[0]
        q.append([x, y, z])
        v.append(vel)
        a.append(acc)

    w, u = [], []
    umax = cfg.user_max_velocity_axis
    for m in range(n_m):
        kind = rng.random()
        if kind < 0.2:
            x, y, th = _disk_point(rng, cfg, True)
        elif kind < 0.45:  # close below a UAV (strong links)
            f = rng.randrange(n_f)
            x, y = q[f][0] + rng.uniform(-8.0, 8.0), q[f][1] + rng.uniform(-8.0, 8.0)
            dx, dy = x - cfg.area_center_x, y - cfg.area_center_y
            rr = math.hypot(dx, dy)
            if rr > cfg.area_radius * (1 - 1e-6):
                s = cfg.area_radius * (1 - 1e-3) / rr
                x, y = cfg.area_center_x + dx * s, cfg.area_center_y + dy * s
            th = math.atan2(dy, dx)
        else:
            x, y, th = _disk_point(rng, cfg, False)
        if cfg.user_mobility == "static":
            vel = [0.0, 0.0, 0.0]
        else:
            # beyond user_max_velocity_axis per axis too (reachable after a reflection)
            lim = umax * 1.3
            vel = [rng.uniform(-lim, lim), rng.uniform(-lim, lim), 0.0]
            if kind < 0.2:
                sp = rng.uniform(1.0, umax)
                vel[0] = vel[0] * 0.3 + sp * math.cos(th)
                vel[1] = vel[1] * 0.3 + sp * math.sin(th)
            speed = math.hypot(vel[0], vel[1])
            if speed > umax * math.sqrt(2):  # a reflection keeps the speed: at most the clipped draw's
                vel = [v * umax * math.sqrt(2) / speed for v in vel]
        if m > 0 and rng.random() < 0.15:  # duplicate of user 0: exactly equal gains
            x, y = w[0][0], w[0][1]
            if rng.random() < 0.5:
                vel = list(u[0])
        w.append([x, y, 0.0])
        u.append(vel)
    return {
        "uav_position": q,
        "uav_velocity": v,
        "uav_acceleration": a,
        "user_position": w,
        "user_velocity": u,
        "slot": slot,
    }


def draw_action(rng: random.Random, cfg: ScenarioConfig, ties: bool) -> list[list[float]]:
    n_m = cfg.num_users
    out = []
    for _ in range(cfg.num_uavs):
        acc = [rng.choice([-1.2, -1.0, 1.0, 1.2]) if rng.random() < 0.2 else rng.uniform(-1.2, 1.2) for _ in range(3)]
        assoc = []
        for _ in range(n_m):
            r = rng.random()
            if ties and r < 0.5:
                assoc.append(rng.choice([1.0, 1.05, 1.2]))  # all clip to 1.0: association ties
            elif ties and r < 0.6:
                assoc.append(0.0)  # not > 0: never a candidate
            else:
                assoc.append(rng.uniform(-1.2, 1.2))
        pw = []
        for _ in range(n_m):
            if rng.random() < 0.2:
                pw.append(rng.choice([-1.2, -1.0, 1.0, 1.2]))
            else:
                pw.append(rng.uniform(-1.2, 1.2))
        out.append(acc + assoc + pw)
    return out


@st.composite
def cases(draw: st.DrawFn, n_extra_steps: int = 0) -> Case:
    n_f = draw(st.integers(1, 4))
    n_m = draw(st.integers(1, 8))
    n_b = draw(st.integers(1, 4))
    s = draw(st.sampled_from(sorted(SLOT_LAYOUTS)))
    n_slots, k_dec = draw(st.sampled_from(SLOT_LAYOUTS[s]))
    mobility = draw(st.sampled_from(["static", "gauss_markov"]))
    kw: dict[str, Any] = {
        "dtype": "float64",
        "num_uavs": n_f,
        "num_users": n_m,
        "slots_per_frame": n_slots,
        "decisions_per_frame": k_dec,
        "motion": draw(st.sampled_from(["constant_acceleration", "constant_velocity", "constant_velocity_bounded"])),
        "reward_rate_reference": draw(st.sampled_from(["channel", "channel", "paper"])),
        "outage_penalty": draw(st.sampled_from([2.0, 2.0, 1.0, 0.0])),
        "comp": draw(st.booleans()),
        "alpha": draw(st.one_of(st.sampled_from([0.0, 0.8, 1.0]), st.floats(0.0, 1.0))),
        "user_mobility": mobility,
        "gauss_markov_memory": 1.0,
        "gauss_markov_sigma": draw(st.sampled_from([0.0, 2.0])),
        "global_reward": draw(st.sampled_from(["interference", "interference", "team"])),
        "max_users_per_uav": draw(st.sampled_from([3, 3, 1, 2])),
        "min_user_rate": draw(st.sampled_from([100.0, 100.0, 0.0, 1e6, 3e7])),
        "max_total_power": draw(st.sampled_from([36.0, 36.0, 10.0])),
        "channel": {
            "inter_cell_interference": draw(st.booleans()),
            "lambertian_order": draw(st.sampled_from([1.0, 1.0, 2.0])),
            "field_of_view_deg": draw(st.sampled_from([60.0, 60.0, 45.0, 75.0])),
        },
    }
    frame = draw(st.integers(0, 3))
    at_frame_start = draw(st.booleans()) or k_dec == 1
    k = 0 if at_frame_start else draw(st.integers(1, k_dec - 1))
    kw["frames_per_episode"] = frame + draw(st.integers(1, 3))
    slot = s * (k_dec * frame + k)
    ties = draw(st.booleans())
    seed = draw(st.integers(0, 2**32 - 1))
    rng = random.Random(seed)
    cfg = ScenarioConfig(**kw).validate()
    states = [draw_state(rng, cfg, slot) for _ in range(n_b)]
    actions = [draw_action(rng, cfg, ties) for _ in range(n_b)]
    extra = [[draw_action(rng, cfg, ties) for _ in range(n_b)] for _ in range(n_extra_steps)]
    return Case(kw, states, actions, extra)


# env driver and comparison
def state_td(cfg: ScenarioConfig, states: list[dict[str, Any]]) -> TensorDict:
    n_b = len(states)
    f64 = torch.float64
    inner = {key: torch.tensor([s[key] for s in states], dtype=f64) for key in ref.STATE_KEYS if key != "slot"}
    inner["slot"] = torch.tensor([[s["slot"]] for s in states], dtype=torch.int64)
    return TensorDict({"state": TensorDict(inner, batch_size=[n_b])}, batch_size=[n_b])


def env_of(cfg: ScenarioConfig, n_b: int) -> UavVlcEnv:
    return UavVlcEnv(cfg, batch_size=n_b, device="cpu", seed=0)


def scales(cfg: ScenarioConfig) -> dict[str, float]:
    _, h_hi = ref.gain_bounds(cfg)
    noise = cfg.channel.noise_power
    return {
        "channel_gain": h_hi,
        "power": cfg.max_uav_power,
        "sinr": 1.0,
        "link_rate": ref.reference_rate(cfg),
        "interference_intra": noise,
        "interference_inter": noise,
        "user_rate": ref.reference_rate(cfg),
        "total_rate": ref.reference_rate(cfg),
        "total_power": cfg.max_uav_power,
        "outage_fraction": 1.0,
        "reward": 1.0,
        "global_reward": 1.0,
        "uav_position": cfg.altitude_max,
        "uav_velocity": cfg.max_velocity_axis,
        "uav_acceleration": max(cfg.max_acceleration_axis, 1.0),
        "user_position": cfg.area_radius,
        "user_velocity": max(cfg.user_max_velocity_axis, 1.0),
        "observation": 1.0,
    }


def _flat(x: Any) -> list[float]:
    if isinstance(x, (list, tuple)):
        out: list[float] = []
        for y in x:
            out += _flat(y)
        return out
    return [float(x)]


class Mismatch(AssertionError):
    pass


def compare(name: str, got: Any, want: Any, scale: float, where: str) -> None:
    g = _flat(got.tolist() if hasattr(got, "tolist") else got)
    w = _flat(want)
    if len(g) != len(w):
        raise Mismatch(f"{where}: {name}: env has {len(g)} values, reference {len(w)}")
    bad = [
        (i, gi, wi)
        for i, (gi, wi) in enumerate(zip(g, w, strict=True))
        if not abs(gi - wi) <= ATOL_REL * scale + RTOL * abs(wi)
    ]
    if bad:
        shown = ", ".join(f"[{i}] env={gi!r} ref={wi!r}" for i, gi, wi in bad[:6])
        raise Mismatch(f"{where}: {name}: {len(bad)} of {len(g)} differ: {shown}")


def compare_exact(name: str, got: Any, want: Any, where: str) -> None:
    g = _flat(got.tolist() if hasattr(got, "tolist") else got)
    w = _flat(want)
    if g != w:
        raise Mismatch(f"{where}: {name}: env={g} ref={w}")


def compare_step(cfg: ScenarioConfig, out: TensorDict, b: int, r: dict[str, Any], where: str) -> None:
    """Every quantity of one scenario ``b`` of the env's ``next`` tensordict against ``r``."""
    sc = scales(cfg)
    n_f, n_m = cfg.num_uavs, cfg.num_users
    info = out["info"]
    compare_exact(
        "association",
        info["association"][b].to(torch.int64),
        [[int(x) for x in row] for row in r["association"]],
        where,
    )
    for key in INFO_FM:
        t = info[key][b]
        assert tuple(t.shape) == (n_f, n_m), f"{where}: info.{key} shape {tuple(t.shape)}"
        compare(key, t, r[key], sc[key], where)
    compare("user_rate", info["user_rate"][b], r["user_rate"], sc["user_rate"], where)
    for key in INFO_SCALAR:
        compare(key, info[key][b], [r[key]], sc[key], where)
    for key in INFO_COUNTS:
        compare_exact(key, info[key][b].to(torch.float64), [float(r[key])], where)
    hits = float(info["boundary_hits"][b].reshape(-1)[0])
    if abs(hits - r["boundary_hits"]) > r["fragile_boundary_hits"]:
        raise Mismatch(
            f"{where}: boundary_hits env={hits} ref={r['boundary_hits']} "
            f"(fragile UAV-slots: {r['fragile_boundary_hits']})"
        )
    compare("reward", out["agents", "reward"][b], [[x] for x in r["reward"]], sc["reward"], where)
    compare("global_reward", out["global_reward"][b], [r["global_reward"]], sc["global_reward"], where)
    for key in ref.STATE_KEYS:
        if key == "slot":
            compare_exact("slot", out["state", "slot"][b].to(torch.float64), [float(r["slot"])], where)
        else:
            compare(f"state.{key}", out["state", key][b], r[key], sc[key], where)
    obs = out["agents", "observation"][b]
    assert tuple(obs.shape) == (n_f, ref.observation_size(cfg)), f"{where}: observation shape {tuple(obs.shape)}"
    compare("observation", obs, r["observation"], sc["observation"], where)


def run_case(case: Case) -> None:
    cfg = case.cfg
    n_b = len(case.states)
    env = env_of(cfg, n_b)
    td = env.reset(state_td(cfg, case.states), set_state=True)
    # reset starts exactly from the given state; the observation has zero interference blocks
    for b, s in enumerate(case.states):
        for key in ref.STATE_KEYS:
            if key == "slot":
                compare_exact(
                    "reset slot", td["state", "slot"][b].to(torch.float64), [float(s["slot"])], f"reset b={b}"
                )
            else:
                compare(f"reset state.{key}", td["state", key][b], s[key], 0.0, f"reset b={b}")
        compare("reset observation", td["agents", "observation"][b], ref.observation(cfg, s), 1.0, f"reset b={b}")

    ref_states = [dict(s) for s in case.states]
    alive = [True] * n_b  # a scenario stops being compared after a fragile decision
    for step, actions in enumerate([case.actions, *case.extra_actions]):
        td["agents", "action"] = torch.tensor(actions, dtype=torch.float64)
        out = env.step(td)["next"]
        for b in range(n_b):
            if not alive[b]:
                continue
            r = ref.reference_step(cfg, ref_states[b], actions[b])
            if r["fragile"]:
                event("scenario skipped: fragile decision")
                alive[b] = False
                continue
            compare_step(cfg, out, b, r, f"step {step} scenario b={b}")
            ref_states[b] = {k: r[k] for k in ref.STATE_KEYS}
        td = out


# tests
@settings(deadline=None, max_examples=70, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_step_matches_reference(case: Case) -> None:
    run_case(case)


@settings(deadline=None, max_examples=20, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases(n_extra_steps=3))
def test_consecutive_steps_match_reference(case: Case) -> None:
    """Four steps in a row: carried acceleration, frame transitions, observation of the last step."""
    run_case(case)


def _fixed_case(**overrides: Any) -> Case:
    kw = {"dtype": "float64", "num_uavs": 2, "num_users": 3, "user_mobility": "static"}
    kw.update(overrides.pop("cfg", {}))
    ScenarioConfig(**kw).validate()
    state = {
        "uav_position": [[25.0 + 49.99 * math.cos(0.3), 25.0 + 49.99 * math.sin(0.3), 99.99], [25.0, 25.0, 5.01]],
        "uav_velocity": [[10.0 * math.cos(0.3), 10.0 * math.sin(0.3), 10.0], [0.0, 0.0, -10.0]],
        "uav_acceleration": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        "user_position": [[25.0, 25.0, 0.0], [25.0, 25.0, 0.0], [30.0, 22.0, 0.0]],
        "user_velocity": [[0.0] * 3] * 3,
        "slot": 0,
    }
    state.update(overrides.pop("state", {}))
    action = overrides.pop("action", [[0.0, 0.0, 1.0] + [1.0, 1.2, 1.0] + [0.2, 1.0, -1.0]] * 2)
    return Case(kw, [state], [action])


def test_fixed_boundary_and_ties() -> None:
    """Rim + ceiling + floor hits, association ties, equal gains, under both CoMP settings."""
    for comp in (True, False):
        for motion in ("constant_acceleration", "constant_velocity", "constant_velocity_bounded"):
            case = _fixed_case(cfg={"comp": comp, "motion": motion})
            r = ref.reference_step(case.cfg, case.states[0], case.actions[0])
            assert r["boundary_hits"] > 0 and not r["fragile"]
            run_case(case)


def test_fixed_comp_off_exact_tie_lowest_uav() -> None:
    same = [[40.0, 30.0, 20.0], [40.0, 30.0, 20.0]]
    case = _fixed_case(
        cfg={"comp": False, "slots_per_frame": 10, "decisions_per_frame": 10},
        state={"uav_position": same, "uav_velocity": [[0.0] * 3] * 2},
    )
    r = ref.reference_step(case.cfg, case.states[0], case.actions[0])
    assert r["channel_gain"][0] == r["channel_gain"][1]
    assert any(r["association"][0]) and not any(r["association"][1])
    run_case(case)


def test_truncation_follows_slot_counter() -> None:
    """The episode truncates after T*K steps counted by the slot counter (docs/model.md, Time)."""
    cfg = ScenarioConfig(
        dtype="float64",
        num_uavs=1,
        num_users=1,
        user_mobility="static",
        slots_per_frame=4,
        decisions_per_frame=2,
        frames_per_episode=2,
    )
    s = cfg.slots_per_decision
    last = s * (cfg.decisions_per_episode - 1)
    states = [
        {
            "uav_position": [[30.0, 20.0, 40.0]],
            "uav_velocity": [[1.0, 2.0, 3.0]],
            "uav_acceleration": [[0.0, 0.0, 0.0]],
            "user_position": [[28.0, 21.0, 0.0]],
            "user_velocity": [[0.0, 0.0, 0.0]],
            "slot": slot,
        }
        for slot in (0, last - s, last)
    ]
    env = env_of(cfg, len(states))
    td = env.reset(state_td(cfg, states), set_state=True)
    td["agents", "action"] = torch.zeros(len(states), 1, cfg.action_dim, dtype=torch.float64)
    out = env.step(td)["next"]
    assert out["truncated"].reshape(-1).tolist() == [False, False, True]
    assert out["done"].reshape(-1).tolist() == [False, False, True]
    assert not out["terminated"].any()
