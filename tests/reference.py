"""Scalar reference implementation of SPEC sections 2-7 for ONE scenario.

Written from ``../shared/SPEC.md`` and ``docs/model.md`` only, independently of ``uavvlc.env``:
plain Python floats and explicit loops over UAVs, users and slots (``math`` only, no torch,
no numpy). The differential tests (``tests/env/test_dynamics.py``) check that the batched
environment agrees with it.

Entry point: :func:`reference_step`. Helpers: :func:`channel_gain`, :func:`observation`,
:func:`allocate`, :func:`gain_bounds`, :func:`interference_scale`.

Besides the documented outputs, :func:`reference_step` reports decisions that sat within
rounding distance of a threshold (the cone edge, a tie in ``h`` that is not an exact tie, the
disk's rim, the outage threshold) in ``fragile`` (descriptions; a float64 implementation that
rounds differently may legitimately decide otherwise there) and ``fragile_boundary_hits``
(UAV-slot pairs whose confinement decision was that close: ``boundary_hits`` may then differ
by up to that many, with every continuous quantity still agreeing).
"""

from __future__ import annotations

import math
from typing import Any

from uavvlc.config import ScenarioConfig

# Relative distance to a threshold below which a decision counts as "fragile" (float64
# rounding of a few operations is ~1e-15 relative; this leaves a wide margin).
FRAGILE_RTOL = 1e-11

Vec = list[float]


# ----------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------
def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _near(a: float, b: float, scale: float) -> bool:
    """True when ``a`` and ``b`` differ by a nonzero amount within rounding distance."""
    diff = abs(a - b)
    return 0.0 < diff <= FRAGILE_RTOL * scale


def _gain_constant(cfg: ScenarioConfig) -> float:
    """(m_L + 1) A_r T_s g / (2 pi): h = const * cos^(m_L + 1) / d^2."""
    ch = cfg.channel
    m_l = ch.effective_lambertian_order
    return (m_l + 1.0) * ch.pd_area * ch.filter_gain * ch.concentrator_gain / (2.0 * math.pi)


def reference_rate(cfg: ScenarioConfig) -> float:
    """R_ref [D13]: channel (the rate straight above a user at z_min with p_max_uav) or paper (eq. 16)."""
    ch = cfg.channel
    if cfg.reward_rate_reference == "paper":
        snr = cfg.max_uav_power / ch.noise_power
    else:
        h0 = _gain_constant(cfg) / cfg.altitude_min**2  # cos = 1 straight above
        snr = ch.responsivity**2 * h0**2 * cfg.max_uav_power / ch.noise_power
    return ch.bandwidth / 2.0 * math.log2(1.0 + snr)


def cone_cos(cfg: ScenarioConfig) -> float:
    """cos(psi_c)."""
    return math.cos(math.radians(cfg.channel.field_of_view_deg))


def channel_gain(
    cfg: ScenarioConfig,
    uav_pos: Vec,
    user_pos: Vec,
    fragile: list[str] | None = None,
) -> float:
    """SPEC 3, eqs. 1-3: h = (m_L+1) A_r/(2 pi d^2) cos(phi)^m_L T_s g cos(psi), 0 off-cone.

    LED down, PD up: cos(phi) = cos(psi) = (z_f - z_m) / d.
    """
    dx = uav_pos[0] - user_pos[0]
    dy = uav_pos[1] - user_pos[1]
    dz = uav_pos[2] - user_pos[2]
    d2 = dx * dx + dy * dy + dz * dz
    d = math.sqrt(d2)
    cos = dz / d
    cos_c = cone_cos(cfg)
    if fragile is not None and abs(cos - cos_c) <= FRAGILE_RTOL:
        fragile.append(f"cone edge: cos={cos!r} vs cos(psi_c)={cos_c!r}")
    if cos < cos_c:  # angle > psi_c
        return 0.0
    m_l = cfg.channel.effective_lambertian_order
    ch = cfg.channel
    return (m_l + 1.0) * ch.pd_area / (2.0 * math.pi * d2) * cos**m_l * ch.filter_gain * ch.concentrator_gain * cos


def gain_bounds(cfg: ScenarioConfig) -> tuple[float, float]:
    """(h_lo, h_hi): the gain at the cone's edge from z_max, and straight down from z_min."""
    c = _gain_constant(cfg)
    m_l = cfg.channel.effective_lambertian_order
    cos_c = cone_cos(cfg)
    h_hi = c / cfg.altitude_min**2
    d_edge = cfg.altitude_max / cos_c
    h_lo = c * cos_c ** (m_l + 1.0) / d_edge**2
    return h_lo, h_hi


def interference_scale(cfg: ScenarioConfig) -> float:
    """L = log2(1 + mu^2 h_hi^2 p_max_total / (B_w sigma^2)), the largest interference."""
    _, h_hi = gain_bounds(cfg)
    ch = cfg.channel
    return math.log2(1.0 + ch.responsivity**2 * h_hi**2 * cfg.max_total_power / ch.noise_power)


def gain_feature(cfg: ScenarioConfig, h: float) -> float:
    """Observation map of a channel gain (docs/model.md, Observations)."""
    if h <= 0.0:
        return -1.0
    h_lo, h_hi = gain_bounds(cfg)
    x = -0.8 + 1.8 * (math.log(h) - math.log(h_lo)) / (math.log(h_hi) - math.log(h_lo))
    return clip(x, -0.8, 1.0)


def interference_feature(cfg: ScenarioConfig, interference: float) -> float:
    return math.log2(1.0 + interference / cfg.channel.noise_power) / interference_scale(cfg)


def phase(cfg: ScenarioConfig, slot: int) -> int:
    """k = (slot // S) % K, the step's index within its frame."""
    return (int(slot) // cfg.slots_per_decision) % cfg.decisions_per_frame


def observation(
    cfg: ScenarioConfig,
    state: dict[str, Any],
    interference_intra: list[Vec] | None = None,
    interference_inter: list[Vec] | None = None,
) -> list[Vec]:
    """Per-UAV flat observation of ``state`` (layout of the table in docs/model.md).

    ``interference_*`` are the previous step's mean interferences [F][M] (zeros at reset);
    the phase is that of the step starting at ``state["slot"]``.
    """
    n_f, n_m = cfg.num_uavs, cfg.num_users
    cx, cy, radius = cfg.area_center_x, cfg.area_center_y, cfg.area_radius
    if interference_intra is None:
        interference_intra = [[0.0] * n_m for _ in range(n_f)]
    if interference_inter is None:
        interference_inter = [[0.0] * n_m for _ in range(n_f)]
    q = state["uav_position"]
    v = state["uav_velocity"]
    w = state["user_position"]
    u = state["user_velocity"]

    common_uav_pos: Vec = []
    for f in range(n_f):
        common_uav_pos += [
            (q[f][0] - cx) / radius,
            (q[f][1] - cy) / radius,
            q[f][2] / cfg.altitude_max,
        ]
    common_uav_vel: Vec = []
    for f in range(n_f):
        common_uav_vel += [v[f][i] / cfg.max_velocity_axis for i in range(3)]
    user_pos: Vec = []
    for m in range(n_m):
        user_pos += [(w[m][0] - cx) / radius, (w[m][1] - cy) / radius]
    user_vel: Vec = []
    vu = cfg.user_max_velocity_axis
    for m in range(n_m):
        user_vel += [u[m][i] / vu if vu > 0 else 0.0 for i in range(2)]
    gains: Vec = []
    for f2 in range(n_f):
        for m in range(n_m):
            gains.append(gain_feature(cfg, channel_gain(cfg, q[f2], w[m])))
    k = phase(cfg, state["slot"])
    tail = [k / cfg.decisions_per_frame, 1.0 if k == 0 else 0.0]

    out: list[Vec] = []
    for f in range(n_f):
        one_hot = [1.0 if i == f else 0.0 for i in range(n_f)]
        intra = [interference_feature(cfg, x) for x in interference_intra[f]]
        inter = [interference_feature(cfg, x) for x in interference_inter[f]]
        out.append(common_uav_pos + common_uav_vel + one_hot + user_pos + user_vel + gains + intra + inter + tail)
    return out


def observation_size(cfg: ScenarioConfig) -> int:
    n_f, n_m = cfg.num_uavs, cfg.num_users
    return 3 * n_f + 3 * n_f + n_f + 2 * n_m + 2 * n_m + n_f * n_m + n_m + n_m + 2


# ----------------------------------------------------------------------------------------
# allocation (SPEC 4)
# ----------------------------------------------------------------------------------------
def allocate(
    cfg: ScenarioConfig,
    gains: list[Vec],
    action: list[Vec],
    fragile: list[str] | None = None,
) -> tuple[list[list[bool]], list[Vec]]:
    """Association rho [F][M] and power p [F][M] from step-start gains and a clipped action."""
    n_f, n_m = cfg.num_uavs, cfg.num_users
    rho = [[False] * n_m for _ in range(n_f)]
    for f in range(n_f):
        u_assoc = action[f][3 : 3 + n_m]
        cands = [m for m in range(n_m) if gains[f][m] > 0.0 and u_assoc[m] > 0.0]
        cands.sort(key=lambda m: (-u_assoc[m], m))  # largest first, ties: lowest user index
        for m in cands[: cfg.max_users_per_uav]:
            rho[f][m] = True

    if not cfg.comp:
        for m in range(n_m):
            fs = [f for f in range(n_f) if rho[f][m]]
            if len(fs) < 2:
                continue
            if fragile is not None:
                for i in fs:
                    for j in fs:
                        hi, hj = gains[i][m], gains[j][m]
                        if i < j and _near(hi, hj, max(hi, hj)):
                            fragile.append(f"CoMP-off near tie user {m}: UAVs {i},{j}")
            best = fs[0]
            for f in fs[1:]:
                if gains[f][m] > gains[best][m]:  # strict: ties keep the lowest UAV index
                    best = f
            for f in fs:
                rho[f][m] = f == best

    p_max = cfg.max_uav_power
    power = [[0.0] * n_m for _ in range(n_f)]
    for f in range(n_f):
        u_pow = action[f][3 + n_m : 3 + 2 * n_m]
        for m in range(n_m):
            if rho[f][m]:
                power[f][m] = clip(p_max * (u_pow[m] + 1.0) / 2.0, cfg.min_link_power, p_max)
        total_f = sum(power[f])
        scale = min(1.0, p_max / total_f) if total_f > 0.0 else 1.0
        power[f] = [x * scale for x in power[f]]
    total = sum(sum(row) for row in power)
    scale = min(1.0, cfg.max_total_power / total) if total > 0.0 else 1.0
    power = [[x * scale for x in row] for row in power]
    return rho, power


# ----------------------------------------------------------------------------------------
# motion (SPEC 2)
# ----------------------------------------------------------------------------------------
def redraw_user_velocity(cfg: ScenarioConfig, vel: Vec) -> Vec:
    """Frame-start user velocity; only the deterministic cases are supported."""
    vmax = cfg.user_max_velocity_axis
    if cfg.user_mobility == "static":
        return [0.0, 0.0, 0.0]
    if cfg.user_mobility == "gauss_markov":
        a = cfg.gauss_markov_memory
        noise = math.sqrt(1.0 - a * a) * cfg.gauss_markov_sigma
        if noise != 0.0:
            raise NotImplementedError("gauss_markov with random innovations")
        return [clip(a * vel[0], -vmax, vmax), clip(a * vel[1], -vmax, vmax), 0.0]
    if cfg.user_mobility == "random_walk":
        if vmax == 0.0:
            return [0.0, 0.0, 0.0]
        raise NotImplementedError("random_walk draws")
    raise ValueError(cfg.user_mobility)


def move_uav(cfg: ScenarioConfig, q: Vec, v: Vec, a: Vec) -> tuple[Vec, Vec, bool, bool]:
    """One slot of UAV motion with confinement: (q', v', hit, fragile)."""
    dt = cfg.slot_duration
    vmax = cfg.max_velocity_axis
    vn = [clip(v[i] + a[i] * dt, -vmax, vmax) for i in range(3)]
    qn = [q[i] + (v[i] + vn[i]) / 2.0 * dt for i in range(3)]
    hit = False
    fragile = False
    cx, cy, radius = cfg.area_center_x, cfg.area_center_y, cfg.area_radius
    dx, dy = qn[0] - cx, qn[1] - cy
    rr = math.sqrt(dx * dx + dy * dy)
    if abs(rr - radius) <= FRAGILE_RTOL * radius:
        fragile = True
    if rr > radius:
        ux, uy = dx / rr, dy / rr
        qn[0] = cx + radius * ux
        qn[1] = cy + radius * uy
        vr = vn[0] * ux + vn[1] * uy
        if vr > 0.0:
            vn[0] -= vr * ux
            vn[1] -= vr * uy
        hit = True
    zmin, zmax = cfg.altitude_min, cfg.altitude_max
    if _near(qn[2], zmax, zmax) or _near(qn[2], zmin, zmax):
        fragile = True
    if qn[2] > zmax:
        qn[2] = zmax
        if vn[2] > 0.0:
            vn[2] = 0.0
        hit = True
    elif qn[2] < zmin:
        qn[2] = zmin
        if vn[2] < 0.0:
            vn[2] = 0.0
        hit = True
    return qn, vn, hit, fragile


def move_user(cfg: ScenarioConfig, w: Vec, u: Vec) -> tuple[Vec, Vec, bool]:
    """One slot of user motion with reflection at the rim: (w', u', fragile)."""
    dt = cfg.slot_duration
    wn = [w[0] + u[0] * dt, w[1] + u[1] * dt, w[2]]
    un = list(u)
    cx, cy, radius = cfg.area_center_x, cfg.area_center_y, cfg.area_radius
    dx, dy = wn[0] - cx, wn[1] - cy
    rr = math.sqrt(dx * dx + dy * dy)
    fragile = abs(rr - radius) <= FRAGILE_RTOL * radius
    if rr > radius:
        ux, uy = dx / rr, dy / rr
        wn[0] = cx + radius * ux
        wn[1] = cy + radius * uy
        ur = un[0] * ux + un[1] * uy
        if ur > 0.0:
            un[0] -= 2.0 * ur * ux
            un[1] -= 2.0 * ur * uy
    return wn, un, fragile


# ----------------------------------------------------------------------------------------
# one decision step
# ----------------------------------------------------------------------------------------
def _copy3(rows: Any) -> list[Vec]:
    return [[float(x) for x in row] for row in rows]


def reference_step(cfg: ScenarioConfig, state: dict[str, Any], action: list[Vec]) -> dict[str, Any]:
    """One decision step (S slots) of one scenario; see docs/model.md "One step, slot by slot"."""
    n_f, n_m = cfg.num_uavs, cfg.num_users
    n_slots = cfg.slots_per_decision
    ch = cfg.channel
    mu2 = ch.responsivity**2
    noise = ch.noise_power
    half_bw = ch.bandwidth / 2.0

    q = _copy3(state["uav_position"])
    v = _copy3(state["uav_velocity"])
    a = _copy3(state["uav_acceleration"])
    w = _copy3(state["user_position"])
    u = _copy3(state["user_velocity"])
    slot = int(state["slot"])
    assert len(q) == len(v) == len(a) == n_f and len(w) == len(u) == n_m
    assert len(action) == n_f and all(len(row) == cfg.action_dim for row in action)
    for row in action:
        for x in row:
            if math.isnan(x):
                raise ValueError("NaN in action")
    act = [[clip(float(x), -1.0, 1.0) for x in row] for row in action]
    fragile: list[str] = []
    fragile_hits = 0

    # 1. frame start
    if phase(cfg, slot) == 0:
        for f in range(n_f):
            u_acc = act[f][0:3]
            if cfg.motion == "constant_acceleration":
                a[f] = [cfg.max_acceleration_axis * x for x in u_acc]
            elif cfg.motion == "constant_velocity":
                v[f] = [cfg.max_velocity_axis * x for x in u_acc]
                a[f] = [0.0, 0.0, 0.0]
            elif cfg.motion == "constant_velocity_bounded":
                # [D3b]: the change one frame of constant acceleration could make
                dv = cfg.max_acceleration_axis * cfg.slots_per_frame * cfg.slot_duration
                vmax = cfg.max_velocity_axis
                v[f] = [clip(v[f][i] + dv * u_acc[i], -vmax, vmax) for i in range(3)]
                a[f] = [0.0, 0.0, 0.0]
            else:
                raise ValueError(cfg.motion)
        u = [redraw_user_velocity(cfg, u[m]) for m in range(n_m)]
    if cfg.motion != "constant_acceleration":  # the constant-velocity baselines never accelerate
        a = [[0.0, 0.0, 0.0] for _ in range(n_f)]

    # 2. allocation from the step-start gains
    h0 = [[channel_gain(cfg, q[f], w[m], fragile) for m in range(n_m)] for f in range(n_f)]
    rho, power = allocate(cfg, h0, act, fragile)
    uav_power = [sum(power[f]) for f in range(n_f)]

    # 3. slots
    sinr_sum = [[0.0] * n_m for _ in range(n_f)]
    rate_sum = [[0.0] * n_m for _ in range(n_f)]
    intra_sum = [[0.0] * n_m for _ in range(n_f)]
    inter_sum = [[0.0] * n_m for _ in range(n_f)]
    outage_sum = 0.0
    global_sum = 0.0
    hits = 0
    for s in range(n_slots):
        h = h0 if s == 0 else [[channel_gain(cfg, q[f], w[m], fragile) for m in range(n_m)] for f in range(n_f)]
        user_rate_slot = [0.0] * n_m
        global_slot = 0.0
        for f in range(n_f):
            for m in range(n_m):
                # NOMA/SIC: m hears the signals meant for f's stronger served users, over h_mf
                stronger = 0.0
                for i in range(n_m):
                    if rho[f][i]:
                        if _near(h[f][i], h[f][m], max(h[f][i], h[f][m])):
                            fragile.append(f"slot {s} UAV {f}: near-equal gains users {i},{m}")
                        if h[f][i] > h[f][m]:
                            stronger += power[f][i]
                intra = mu2 * h[f][m] ** 2 * stronger
                inter = 0.0
                for f2 in range(n_f):
                    if f2 != f and not rho[f2][m]:
                        inter += h[f2][m] ** 2 * uav_power[f2]
                inter *= mu2
                denom = intra + (inter if ch.inter_cell_interference else 0.0) + noise
                gamma = mu2 * power[f][m] * h[f][m] ** 2 / denom
                rate = half_bw * math.log2(1.0 + gamma) if rho[f][m] else 0.0
                sinr_sum[f][m] += gamma
                rate_sum[f][m] += rate
                intra_sum[f][m] += intra
                inter_sum[f][m] += inter
                user_rate_slot[m] += rate
                if rho[f][m]:  # [D12] rev. 2: the interference that enters this link's SINR
                    heard = intra + (inter if ch.inter_cell_interference else 0.0)
                    global_slot += math.log2(1.0 + heard / noise)
        outage_users = 0
        for m in range(n_m):
            r_min = cfg.min_user_rate
            if r_min > 0.0 and abs(user_rate_slot[m] - r_min) <= FRAGILE_RTOL * r_min:
                fragile.append(f"slot {s} user {m}: rate at the outage threshold")
            if user_rate_slot[m] < cfg.min_user_rate:
                outage_users += 1
        outage_sum += outage_users / n_m
        global_sum += -global_slot / n_m

        # move everything by one slot
        for f in range(n_f):
            q[f], v[f], hit, frag = move_uav(cfg, q[f], v[f], a[f])
            hits += int(hit)
            fragile_hits += int(frag)
        for m in range(n_m):
            w[m], u[m], frag = move_user(cfg, w[m], u[m])
            if frag:
                fragile.append(f"slot {s} user {m}: at the rim")

    # 4. step outputs: means over the slots
    inv = 1.0 / n_slots
    sinr = [[x * inv for x in row] for row in sinr_sum]
    link_rate = [[x * inv for x in row] for row in rate_sum]
    intra_mean = [[x * inv for x in row] for row in intra_sum]
    inter_mean = [[x * inv for x in row] for row in inter_sum]
    user_rate = [sum(link_rate[f][m] for f in range(n_f)) for m in range(n_m)]
    outage_fraction = outage_sum * inv
    global_interference = global_sum * inv
    rewards = []
    r_ref = reference_rate(cfg)
    for f in range(n_f):
        r = (
            cfg.alpha * sum(link_rate[f]) / r_ref
            - (1.0 - cfg.alpha) * sum(power[f]) / cfg.max_uav_power
            - cfg.outage_penalty * outage_fraction
        )
        rewards.append(r)
    if cfg.global_reward == "interference":
        global_reward = global_interference
    elif cfg.global_reward == "team":
        global_reward = sum(rewards)
    else:
        raise ValueError(cfg.global_reward)
    n_served = [sum(1 for f in range(n_f) if rho[f][m]) for m in range(n_m)]

    next_state = {
        "uav_position": q,
        "uav_velocity": v,
        "uav_acceleration": a,
        "user_position": w,
        "user_velocity": u,
        "slot": slot + n_slots,
    }
    return {
        "channel_gain": h0,
        "association": rho,
        "power": power,
        "sinr": sinr,
        "link_rate": link_rate,
        "interference_intra": intra_mean,
        "interference_inter": inter_mean,
        "user_rate": user_rate,
        "total_rate": sum(user_rate),
        "total_power": sum(sum(row) for row in power),
        "outage_fraction": outage_fraction,
        "comp_users": sum(1 for c in n_served if c >= 2),
        "served_users": sum(1 for c in n_served if c >= 1),
        "boundary_hits": hits,
        "reward": rewards,
        "global_reward": global_reward,
        **next_state,
        "observation": observation(cfg, next_state, intra_mean, inter_mean),
        "fragile": fragile,
        "fragile_boundary_hits": fragile_hits,
    }


STATE_KEYS = (
    "uav_position",
    "uav_velocity",
    "uav_acceleration",
    "user_position",
    "user_velocity",
    "slot",
)
