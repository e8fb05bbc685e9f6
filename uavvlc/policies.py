"""Reference policies beside the learned ones (SPEC 10, [D17]): uniform random, a non-learning
heuristic, and the ceiling (no trajectory design, the heuristic's allocation).

All are plain callables ``td -> td`` writing ``("agents", "action")`` ``[B, F, 3 + 2M]`` in
``[-1, 1]``, so ``env.rollout(policy=...)`` and :func:`uavvlc.learn.evaluation.episodes.evaluate` take them
as they take a trained actor. :func:`make_policy` builds one from ``"random"``, ``"heuristic"`` or ``"ceiling"``.

The heuristic (docs/model.md, "Reference policies") reads the physical state under
``("state", ...)`` and the config from ``env.cfg``, and evaluates every candidate decision with the
env's own functions (``channel_gain``, ``associate``, ``allocate_power``, ``link_state``,
``outage_share``, ``local_reward``): it predicts exactly what the env will do with its action.
Everything is batched over scenarios, UAVs and users; the only Python loops are the fixed, small
iteration counts of its algorithms (k-means iterations, proposal rounds of the matching, power
control iterations).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env.actions import frame_duration, layout_of, power_command, velocity_command
from uavvlc.env.allocation import allocate_power, associate
from uavvlc.env.channel import channel_gain
from uavvlc.env.rates import link_state, local_reward, outage_share
from uavvlc.matching import greedy_match, max_matching

ACTION = ("agents", "action")
CHECKPOINT_PREFIX = "checkpoint:"
POLICY_SPECS = ("random", "heuristic", "ceiling", f"{CHECKPOINT_PREFIX}PATH")
# the random policy's stream is derived from its seed, away from the env's stream of the same seed
_RANDOM_STREAM = 0x5DEECE66D
# the heuristic's largest target SINR, e^40 ~ 2e17 (173 dB): finite in float32 with room, and far
# beyond what any link reaches within a power budget (a link that needs more is infeasible either way)
MAX_SINR_EXPONENT = 40.0


class RandomPolicy:
    """Uniform actions in ``[-1, 1]`` from a ``torch.Generator`` of its own (seeded)."""

    def __init__(self, env, seed: int = 0):
        self.shape = env.action_spec[ACTION].shape
        self.dtype, self.device = env.dtype, env.device
        self.generator = torch.Generator(device=self.device)
        self.set_seed(seed)

    def set_seed(self, seed: int) -> None:
        self.generator.manual_seed((int(seed) + _RANDOM_STREAM) % 2**63)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        draw = torch.rand(self.shape, generator=self.generator, dtype=self.dtype, device=self.device)
        return td.set(ACTION, 2.0 * draw - 1.0)


class HeuristicPolicy:
    """Fly to and hover over clusters of users; greedy association by channel; R_min-first power.

    - **Trajectory** (frame level): a balanced k-means of the users' positions with ``k = F``,
      started from the UAVs' own positions (so cluster ``f`` is UAV ``f``'s, and the clusters move
      little from one step to the next); UAV ``f`` flies to its cluster's centroid at the lowest
      altitude whose field of view covers the cluster (plus ``coverage_margin`` metres), with a
      time-optimal command that brakes in time (constant acceleration, and the bounded
      constant-velocity baseline, whose velocity changes as fast) or the velocity that reaches the
      target within the frame (constant velocity).
    - **Association**: a maximum-cardinality matching of users to UAVs under the ``J_K`` cap
      (each user to at most one UAV; as many users served as possible), among those the one of
      strongest channels (largest sum of log gains); with CoMP on, a UAV's spare capacity then
      goes to its strongest remaining in-view users.
      Preference = gain rank (matched users above the others), ``-1`` out of view.
    - **Power**: every served link first gets the power that meets its share of ``R_min`` under
      the NOMA ordering (power-control iterations on the env's SINR), then each UAV's strongest
      link gets the extra power, within the per-UAV budget, that maximizes the UAV's local reward
      (a log-spaced grid, evaluated with the env's own rate and reward functions).
    """

    def __init__(
        self,
        env,
        kmeans_iterations: int = 4,
        coverage_margin: float = 10.0,  # m; the best of a scan (docs/model.md, "Reference policies")
        power_grid: int = 8,
        comp_fill: bool = True,
        sinr_margin: float = 0.02,
    ):
        self.env = env
        self.cfg: ScenarioConfig = env.cfg
        self.kmeans_iterations = kmeans_iterations
        self.coverage_margin = coverage_margin
        self.power_grid = power_grid
        self.comp_fill = comp_fill
        self.sinr_margin = sinr_margin
        cfg = self.cfg
        self.frame_duration = frame_duration(cfg)
        self.tan_fov = math.tan(math.radians(cfg.channel.field_of_view_deg))
        self.uav_budget = min(cfg.max_uav_power, cfg.max_total_power / cfg.num_uavs)
        # the SINR that gives a link rate r: inverse of R = B_w/2 log2(1 + SINR)
        self.rate_to_sinr_exponent = 2.0 * math.log(2.0) / cfg.channel.bandwidth

    # the policy -------------------------------------------------------------------------------
    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set(ACTION, self.action(td))

    def action(self, td: TensorDictBase) -> torch.Tensor:
        """The raw action ``[B, F, 3 + 2M]`` for the state under ``("state", ...)``."""
        uav_position = td.get(("state", "uav_position"))
        motion = self.motion_action(uav_position, td.get(("state", "uav_velocity")), td.get(("state", "user_position")))
        preference, power = self.allocation(uav_position, td.get(("state", "user_position")))
        return layout_of(self.cfg).compose(motion, preference, power).to(self.env.dtype)

    def allocation(self, uav_position: torch.Tensor, user_position: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The slot-level part: ``u_assoc`` and ``u_pow`` ``[B, F, M]`` for the UAVs where they are."""
        cfg = self.cfg
        gain = channel_gain(cfg.channel, uav_position, user_position)  # what the env will use
        preference = self.association_preference(gain)
        association = associate(cfg, preference, gain)
        # admission: a UAV that cannot meet R_min on all its links within its budget drops the
        # costliest ones (they would be in outage anyway, and cost power and interference)
        required = self.min_rate_power(gain, association, self.target_sinr(association))
        admitted = self.admit(required, association)
        dropping = (association & ~admitted).any(-1, keepdim=True)
        preference = torch.where(dropping & ~admitted, -1.0, preference)
        association = associate(cfg, preference, gain)
        return preference, self.power_action(gain, association)

    # trajectory -------------------------------------------------------------------------------
    def cluster_targets(self, uav_position: torch.Tensor, user_position: torch.Tensor) -> torch.Tensor:
        """Target positions ``[B, F, 3]``: balanced k-means centroids and a covering altitude."""
        cfg = self.cfg
        F, M = cfg.num_uavs, cfg.num_users
        users = user_position[..., :2]  # [B, M, 2]
        centroid = uav_position[..., :2]  # [B, F, 2]: start from the UAVs, cluster f is UAV f's
        capacity = -(-M // F)  # ceil(M / F): balanced clusters, every user in one
        eligible = torch.ones(*users.shape[:-2], F, M, dtype=torch.bool, device=users.device)
        members = eligible
        for _ in range(self.kmeans_iterations):
            distance = _horizontal_distance(centroid, users)  # [B, F, M]
            members = greedy_match(-distance, eligible, capacity)
            weight = members.to(users.dtype)
            count = weight.sum(-1, keepdim=True)
            mean = weight @ users / count.clamp_min(1.0)
            centroid = torch.where(count > 0, mean, centroid)  # an empty cluster stays put
        spread = _horizontal_distance(centroid, users) * members  # members' distances, 0 for the others
        radius = spread.amax(-1, keepdim=True)  # [B, F, 1]
        altitude = ((radius + self.coverage_margin) / self.tan_fov).clamp(cfg.altitude_min, cfg.altitude_max)
        # a UAV whose cluster is empty hovers where it is
        altitude = torch.where(members.any(-1, keepdim=True), altitude, uav_position[..., 2:])
        return torch.cat([centroid, altitude], dim=-1)

    def motion_action(self, uav_position, uav_velocity, user_position) -> torch.Tensor:
        """The frame-level part ``[B, F, 3]``: it holds for the whole frame (read at its first step).

        The velocity the frame should end at, through the env's inverse map ``velocity_command``.
        """
        return self.fly_to(self.cluster_targets(uav_position, user_position), uav_position, uav_velocity)

    def fly_to(self, target: torch.Tensor, uav_position: torch.Tensor, uav_velocity: torch.Tensor) -> torch.Tensor:
        """``u_acc`` ``[B, F, 3]`` that flies each UAV to ``target`` ``[B, F, 3]`` and stops there:
        time-optimal with braking in time (the heuristic's controller, also the waypoint design's)."""
        cfg = self.cfg
        error = target - uav_position
        T = self.frame_duration
        v_max = cfg.max_velocity_axis
        if cfg.motion == "constant_velocity":  # the velocity that covers the error in one frame
            return velocity_command(cfg, error / T, uav_velocity)
        a_max = cfg.max_acceleration_axis
        if a_max <= 0:
            return torch.zeros_like(error)
        # aim at the braking curve: the fastest speed from which full braking, a frame at a time,
        # stops on the target (v^2/(2a) + vT/2 = |e|), taken where the frame will end (one
        # fixed-point pass: the end depends on the chosen velocity)
        desired = self._braking_speed(error, a_max, v_max)
        if cfg.motion == "constant_velocity_bounded":  # the velocity is set now and held
            desired = self._braking_speed(error - desired * T, a_max, v_max)
        else:  # the acceleration is: the frame's mean velocity is the mean of both ends
            desired = self._braking_speed(error - 0.5 * (uav_velocity + desired) * T, a_max, v_max)
        return velocity_command(cfg, desired, uav_velocity)

    def _braking_speed(self, error: torch.Tensor, a_max: float, v_max: float) -> torch.Tensor:
        T = self.frame_duration
        speed = a_max * (torch.sqrt(T * T / 4.0 + 2.0 * error.abs() / a_max) - T / 2.0)
        return torch.sign(error) * speed.clamp(max=v_max)

    # association ------------------------------------------------------------------------------
    def association_preference(self, gain: torch.Tensor) -> torch.Tensor:
        """``u_assoc`` ``[B, F, M]``: gain rank, users matched to the UAV first, ``-1`` out of view."""
        cfg = self.cfg
        M = cfg.num_users
        in_view = gain > 0
        matched = max_matching(gain.clamp_min(torch.finfo(gain.dtype).tiny).log(), in_view, cfg.max_users_per_uav)
        order = torch.sort(torch.where(in_view, gain, -1.0), dim=-1, descending=True, stable=True).indices
        rank = torch.empty_like(order).scatter_(-1, order, torch.arange(M, device=gain.device).expand_as(order))
        score = 1.0 - rank.to(gain.dtype) / (2.0 * M)  # (0.5, 1]: higher gain, higher preference
        spare = score - 0.5 if cfg.comp and self.comp_fill else torch.full_like(score, -1.0)
        return torch.where(matched, score, torch.where(in_view, spare, -1.0))

    # power ------------------------------------------------------------------------------------
    def target_sinr(self, association: torch.Tensor) -> torch.Tensor:
        """The SINR ``[B, F, M]`` each served link needs: its share of ``R_min`` (a CoMP user's links add)."""
        links_per_user = association.sum(-2, keepdim=True).clamp_min(1).to(self.env.dtype)
        exponent = self.rate_to_sinr_exponent * self.cfg.min_user_rate / links_per_user
        # an R_min no link can reach (any the config accepts, 1e12 b/s) would overflow to inf, and
        # inf * an unserved link's 0 is NaN: capped at an SINR far beyond any power budget, such a
        # link is infeasible and admission drops it (nobody admitted, everyone in outage)
        target = torch.expm1(exponent.clamp(max=MAX_SINR_EXPONENT))
        return target * (1.0 + self.sinr_margin) * association

    def admit(self, required: torch.Tensor, association: torch.Tensor) -> torch.Tensor:
        """Each UAV's served links of smallest required power that fit its budget together."""
        cost = torch.where(association, required.clamp_min(self.cfg.min_link_power), torch.inf)
        cost, order = cost.sort(-1)
        fits = cost.cumsum(-1) <= self.uav_budget * (1.0 + 1e-6)
        return torch.zeros_like(association).scatter(-1, order, fits) & association

    def power_action(self, gain: torch.Tensor, association: torch.Tensor) -> torch.Tensor:
        """``u_pow`` ``[B, F, M]``: R_min first, then each UAV's strongest link by the local reward."""
        cfg = self.cfg
        target_sinr = self.target_sinr(association)
        strongest = _strongest_link(gain, association)  # [B, F, M] one-hot per serving UAV
        # 1) the minimum-rate powers of all links, strongest-first by the NOMA ordering
        required = self.min_rate_power(gain, association, target_sinr)
        # 2) candidates for the strongest link: its requirement or more, up to the budget
        G = self.power_grid
        low = max(cfg.min_link_power, 1e-3 * self.uav_budget)
        steps = torch.linspace(0.0, 1.0, G, dtype=gain.dtype, device=gain.device)
        grid = low * (self.uav_budget / low) ** steps  # [G]
        strongest_required = (required * strongest).sum(-1, keepdim=True)  # [B, F, 1]
        candidate = torch.maximum(grid.view(G, *[1] * gain.dim()), strongest_required)  # [G, B, F, 1]
        # 3) the other links' requirements given the strongest link's candidate power
        gains = gain.expand(G, *gain.shape)
        power = self.min_rate_power(gains, association, target_sinr, candidate * strongest, strongest)
        # 4) the env's own power map, rates and reward for every candidate; the best per UAV
        power = allocate_power(cfg, power_command(cfg, power), association)
        links = link_state(cfg, gains, association, power)
        outage = outage_share(cfg, links.link_rate.sum(-2))
        reward = local_reward(cfg, links.link_rate, power, outage)  # [G, B, F]
        best = reward.argmax(0)  # [B, F]
        chosen = power.gather(0, best.view(1, *best.shape, 1).expand(1, *power.shape[1:])).squeeze(0)
        return power_command(cfg, chosen)

    def min_rate_power(self, gain, association, target_sinr, fixed_power=None, fixed_mask=None) -> torch.Tensor:
        """Link powers (W) that meet ``target_sinr`` on every served link; ``fixed_mask`` links are set.

        Power-control iterations ``p <- p * target / SINR(p)`` on the env's SINR: under NOMA a link's
        SINR depends only on the stronger links of its UAV, so each iteration settles one more level
        of the ordering (exact after ``J_K`` iterations without inter-cell interference).
        """
        cfg = self.cfg
        if fixed_mask is None:
            fixed_power, fixed_mask = torch.zeros_like(gain), torch.zeros_like(association)
        power = torch.where(fixed_mask, fixed_power, torch.full_like(fixed_power, cfg.min_link_power)) * association
        for _ in range(cfg.max_users_per_uav + 1):
            effective = allocate_power(cfg, power_command(cfg, power), association)
            sinr = link_state(cfg, gain, association, effective).sinr
            needed = target_sinr * effective / sinr.clamp_min(torch.finfo(sinr.dtype).tiny)
            needed = needed.clamp(max=2.0 * self.uav_budget)  # finite; above the budget: infeasible
            power = torch.where(fixed_mask, fixed_power, needed) * association
        return power


class CeilingPolicy:
    """[D17] No trajectory design: every UAV climbs at full command to ``z_max`` and holds over the
    disk's centre; association and power are the heuristic's for where the UAVs are.

    Horizontal command ``clip(k_p (c - q) - k_v v, -1, 1)`` (``c`` the disk's centre, a PD pull),
    vertical command ``+1`` (confinement holds it at ``z_max``). High up, a UAV's cone covers the
    whole disk, so nobody is in outage and rate and power are near zero: a learned policy that
    does not beat this one has learned no trajectory.
    """

    def __init__(self, env, position_gain: float = 0.2, velocity_gain: float = 0.8):
        self.env, self.cfg = env, env.cfg
        self.position_gain, self.velocity_gain = position_gain, velocity_gain
        self.heuristic = HeuristicPolicy(env)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return td.set(ACTION, self.action(td))

    def action(self, td: TensorDictBase) -> torch.Tensor:
        uav_position = td.get(("state", "uav_position"))
        motion = self.motion_action(uav_position, td.get(("state", "uav_velocity")))
        preference, power = self.heuristic.allocation(uav_position, td.get(("state", "user_position")))
        return layout_of(self.cfg).compose(motion, preference, power).to(self.env.dtype)

    def motion_action(self, uav_position: torch.Tensor, uav_velocity: torch.Tensor) -> torch.Tensor:
        """``u_acc`` ``[B, F, 3]``: the PD pull to the centre horizontally, full climb vertically."""
        centre = uav_position.new_tensor([self.cfg.area_center_x, self.cfg.area_center_y])
        pull = self.position_gain * (centre - uav_position[..., :2]) - self.velocity_gain * uav_velocity[..., :2]
        return torch.cat([pull.clamp(-1.0, 1.0), torch.ones_like(uav_position[..., 2:])], dim=-1)


def _strongest_link(gain: torch.Tensor, association: torch.Tensor) -> torch.Tensor:
    """One-hot ``[..., F, M]`` of each serving UAV's largest-gain served link."""
    best = torch.where(association, gain, -1.0).argmax(-1, keepdim=True)
    one_hot = torch.arange(gain.shape[-1], device=gain.device) == best
    return one_hot & association.any(-1, keepdim=True)


def _horizontal_distance(points: torch.Tensor, users: torch.Tensor) -> torch.Tensor:
    """``[..., F, M]`` distances between ``[..., F, 2]`` and ``[..., M, 2]``."""
    return (points.unsqueeze(-2) - users.unsqueeze(-3)).norm(dim=-1)


def make_policy(spec: str, env, seed: int = 0):
    """A reference policy from ``"random"``, ``"heuristic"`` or ``"ceiling"`` (``seed`` seeds the random one).

    A trained policy (``"checkpoint:PATH"``) comes from :func:`uavvlc.learn.evaluation.episodes.make_policy`.
    """
    if spec not in REFERENCE_POLICIES:
        raise ConfigError(f"policy={spec!r}: allowed {', '.join(POLICY_SPECS)}")
    return REFERENCE_POLICIES[spec](env, seed=seed) if spec == "random" else REFERENCE_POLICIES[spec](env)


#: the references every learned policy is judged beside ([D14], [D17]), by name
REFERENCE_POLICIES = {"heuristic": HeuristicPolicy, "ceiling": CeilingPolicy, "random": RandomPolicy}
