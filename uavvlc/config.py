"""Scenario configuration: every number of SPEC sections 1-7, with the SPEC default.

The dataclasses double as Hydra structured configs (``conf/scenario/*.yaml`` are merged onto
them), so a misspelt key or a wrong type fails when the config is composed. Value checks that
a type cannot express (ranges, names, divisibility) live in :meth:`ScenarioConfig.validate`,
which raises one :class:`ConfigError` listing every bad key with its allowed values.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any

MOTION_MODELS = ("constant_acceleration", "constant_velocity", "constant_velocity_bounded")
USER_MOBILITY_MODELS = ("gauss_markov", "random_walk", "static")
GLOBAL_REWARDS = ("interference", "team")
RATE_REFERENCES = ("channel", "paper")
DTYPES = ("float32", "float64")
SURROGATES = ("sigmoid", "none")


class ConfigError(ValueError):
    """A configuration value is out of range or unknown; the message names key and allowed values."""


@dataclass
class ChannelConfig:
    """VLC line-of-sight channel and receiver (SPEC 3)."""

    lambertian_order: float = 1.0  # m_L [D5]; ignored when half_power_angle_deg is set
    half_power_angle_deg: float | None = None  # Phi_half; sets m_L = -ln 2 / ln cos(Phi_half)
    pd_area: float = 1e-4  # A_r, m^2
    filter_gain: float = 1.0  # T_s
    refractive_index: float = 1.5  # n
    field_of_view_deg: float = 60.0  # psi_c
    responsivity: float = 0.53  # mu, A/W
    bandwidth: float = 20e6  # B_w, Hz [D7]
    noise_psd: float = 1e-22  # sigma^2, A^2/Hz [D8]
    inter_cell_interference: bool = False  # [D10] add I_inter to the SINR

    @property
    def effective_lambertian_order(self) -> float:
        if self.half_power_angle_deg is None:
            return self.lambertian_order
        return -math.log(2.0) / math.log(math.cos(math.radians(self.half_power_angle_deg)))

    @property
    def concentrator_gain(self) -> float:
        """g = n^2 / sin^2(psi_c) [D6]."""
        return self.refractive_index**2 / math.sin(math.radians(self.field_of_view_deg)) ** 2

    @property
    def noise_power(self) -> float:
        """B_w * sigma^2, A^2."""
        return self.bandwidth * self.noise_psd


@dataclass
class SurrogateConfig:
    """Gradients at the model's steps on the differentiable path (SPEC 8c; docs/model.md).

    The forward stays exact; only the backward of a step is replaced, by the gradient of a
    sigmoid of temperature ``tau`` (cosine units: ``cos psi - cos psi_c``), which tends to the
    step's as ``tau -> 0``.
    """

    kind: str = "sigmoid"  # "sigmoid" or "none" (the exact gradient: zero across every step)
    fov_temperature: float = 0.02  # tau of the field-of-view cut of each link's gain
    # tau of the outage indicator, over each user's best margin to the UAVs that want it
    outage_temperature: float = 0.02
    # the outage's surrogate gradient at every wanted user (true: also at served ones, pushing the
    # cone's edge away from them, a hedge) or only at users in outage (false: pulling them back)
    outage_hedge: bool = True


@dataclass
class ScenarioConfig:
    """The simulated system (SPEC 1-7). Defaults are the SPEC's; ``paper()`` is the paper preset."""

    # --- entities and time (SPEC 1)
    num_uavs: int = 3  # F
    num_users: int = 9  # M
    slots_per_frame: int = 100  # N
    decisions_per_frame: int = 10  # K, must divide N
    frames_per_episode: int = 100  # T (revision 2; was 50)
    slot_duration: float = 1e-3  # delta, s
    # --- UAV motion (SPEC 2)
    motion: str = "constant_acceleration"  # or constant_velocity [D3], constant_velocity_bounded [D3b]
    max_acceleration_axis: float = 2.0  # a_max per axis, m/s^2
    max_velocity_axis: float = 10.0  # v_max per axis, m/s
    area_center_x: float = 25.0  # x_mid, m
    area_center_y: float = 25.0  # y_mid, m
    area_radius: float = 50.0  # m
    altitude_min: float = 5.0  # z_min, m [D2]
    altitude_max: float = 100.0  # z_max, m
    # --- user mobility (SPEC 2) [D4]
    user_mobility: str = "gauss_markov"  # or random_walk, static
    user_max_velocity_axis: float = 5.0  # m/s
    gauss_markov_memory: float = 0.8  # alpha_u
    gauss_markov_sigma: float = 2.0  # sigma_u, m/s
    # --- channel (SPEC 3)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    # --- association and power (SPEC 4)
    comp: bool = True  # CoMP: a user served jointly by every UAV that wants it (false: by its nearest)
    max_users_per_uav: int = 3  # J_K
    min_link_power: float = 0.1  # p_min, W
    max_uav_power: float = 12.0  # p_max per UAV, W
    max_total_power: float = 36.0  # W
    # --- rates and rewards (SPEC 5, 6)
    min_user_rate: float = 100.0  # R_min, b/s (0.1 kb/s)
    alpha: float = 0.8  # weight of the sum rate against the fairness term in each UAV's reward (SPEC 6)
    outage_penalty: float = 2.0  # kappa [D11] (revision 2; was 1)
    reward_rate_reference: str = "channel"  # R_ref [D13]: the best link's rate, or "paper" (eq. 16 literally)
    global_reward: str = "interference"  # [D12] or "team" (sum of local rewards)
    # --- numerics
    dtype: str = "float32"  # the env's float type: float32 or float64
    # --- learning through the physics (SPEC 8c): a step one autograd graph from the action (and
    # a tracked state) to the reward and observation; off, the env detaches the action
    differentiable: bool = False
    surrogate: SurrogateConfig = field(default_factory=SurrogateConfig)

    # derived quantities --------------------------------------------------------------------
    @property
    def slots_per_decision(self) -> int:
        """S = N / K."""
        return self.slots_per_frame // self.decisions_per_frame

    @property
    def decisions_per_episode(self) -> int:
        return self.decisions_per_frame * self.frames_per_episode

    @property
    def action_dim(self) -> int:
        """3 acceleration + M association + M power values per UAV."""
        return 3 + 2 * self.num_users

    # construction ---------------------------------------------------------------------------
    @classmethod
    def paper(cls, **overrides: Any) -> ScenarioConfig:
        """The paper preset: a decision every slot (K = N = 100), one 500-frame episode."""
        return cls(**{"decisions_per_frame": 100, "frames_per_episode": 500, **overrides})

    @classmethod
    def from_node(cls, node: Any) -> ScenarioConfig:
        """Build from an OmegaConf node, a dict or a ScenarioConfig; unknown keys raise."""
        if isinstance(node, cls):
            return node.validate()
        from omegaconf import OmegaConf

        try:
            merged = OmegaConf.merge(OmegaConf.structured(cls), node)
        except Exception as err:  # omegaconf's own messages name the key
            raise ConfigError(f"scenario: {err}") from err
        cfg = OmegaConf.to_object(merged)
        cfg.validate()
        return cfg

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def __post_init__(self) -> None:
        if isinstance(self.channel, dict):
            self.channel = ChannelConfig(**self.channel)
        if isinstance(self.surrogate, dict):
            self.surrogate = SurrogateConfig(**self.surrogate)
        self.validate()

    # validation ----------------------------------------------------------------------------
    def validate(self) -> ScenarioConfig:
        """Raise one ConfigError naming every bad key and its allowed values."""
        problems = non_finite_problems(self, "scenario.")
        for key, ok, allowed in (*self._time_and_motion_rules(), *self._channel_rules(), *self._allocation_rules()):
            if not ok and not any(p.startswith(f"scenario.{key}=") for p in problems):
                problems.append(f"scenario.{key}={_lookup(self, key)!r}: allowed {allowed}")
        if problems:
            raise ConfigError("invalid scenario config:\n  " + "\n  ".join(problems))
        return self

    def _time_and_motion_rules(self) -> list[tuple[str, bool, str]]:
        return [
            ("num_uavs", self.num_uavs >= 1, "an integer >= 1"),
            ("num_users", self.num_users >= 1, "an integer >= 1"),
            ("slots_per_frame", self.slots_per_frame >= 1, "an integer >= 1"),
            (
                "decisions_per_frame",
                self.decisions_per_frame >= 1 and self.slots_per_frame % max(self.decisions_per_frame, 1) == 0,
                f"a divisor of slots_per_frame={self.slots_per_frame}",
            ),
            ("frames_per_episode", self.frames_per_episode >= 1, "an integer >= 1"),
            ("slot_duration", self.slot_duration > 0, "a number > 0 (seconds)"),
            ("motion", self.motion in MOTION_MODELS, f"one of {list(MOTION_MODELS)}"),
            ("max_acceleration_axis", self.max_acceleration_axis >= 0, "a number >= 0"),
            ("max_velocity_axis", self.max_velocity_axis > 0, "a number > 0"),
            ("area_radius", self.area_radius > 0, "a number > 0"),
            ("altitude_min", self.altitude_min > 0, "a number > 0 (z = 0 makes the channel singular)"),
            ("altitude_max", self.altitude_min < self.altitude_max, f"a number > altitude_min={self.altitude_min}"),
            ("user_mobility", self.user_mobility in USER_MOBILITY_MODELS, f"one of {list(USER_MOBILITY_MODELS)}"),
            ("user_max_velocity_axis", self.user_max_velocity_axis >= 0, "a number >= 0"),
            ("gauss_markov_memory", 0.0 <= self.gauss_markov_memory <= 1.0, "a number in [0, 1]"),
            ("gauss_markov_sigma", self.gauss_markov_sigma >= 0, "a number >= 0"),
        ]

    def _channel_rules(self) -> list[tuple[str, bool, str]]:
        ch = self.channel
        angle = ch.half_power_angle_deg
        return [
            ("channel.lambertian_order", ch.lambertian_order >= 0, "a number >= 0"),
            (
                "channel.half_power_angle_deg",
                angle is None or 0.0 < angle < 90.0,
                "null or an angle in (0, 90) degrees",
            ),
            ("channel.pd_area", ch.pd_area > 0, "a number > 0 (m^2)"),
            ("channel.filter_gain", ch.filter_gain >= 0, "a number >= 0"),
            ("channel.refractive_index", ch.refractive_index > 0, "a number > 0"),
            ("channel.field_of_view_deg", 0.0 < ch.field_of_view_deg < 90.0, "an angle in (0, 90) degrees"),
            ("channel.responsivity", ch.responsivity > 0, "a number > 0 (A/W)"),
            ("channel.bandwidth", ch.bandwidth > 0, "a number > 0 (Hz)"),
            ("channel.noise_psd", ch.noise_psd > 0, "a number > 0 (A^2/Hz)"),
        ]

    def _allocation_rules(self) -> list[tuple[str, bool, str]]:
        return [
            ("max_users_per_uav", self.max_users_per_uav >= 1, "an integer >= 1"),
            ("min_link_power", self.min_link_power >= 0, "a number >= 0 (W)"),
            (
                "max_uav_power",
                self.max_uav_power > 0 and self.max_uav_power >= self.min_link_power,
                f"a number > 0 and >= min_link_power={self.min_link_power} (W)",
            ),
            ("max_total_power", self.max_total_power > 0, "a number > 0 (W)"),
            ("min_user_rate", self.min_user_rate >= 0, "a number >= 0 (b/s)"),
            ("alpha", 0.0 <= self.alpha <= 1.0, "a number in [0, 1]"),
            ("outage_penalty", self.outage_penalty >= 0, "a number >= 0"),
            ("global_reward", self.global_reward in GLOBAL_REWARDS, f"one of {list(GLOBAL_REWARDS)}"),
            ("reward_rate_reference", self.reward_rate_reference in RATE_REFERENCES, f"one of {list(RATE_REFERENCES)}"),
            ("dtype", self.dtype in DTYPES, f"one of {list(DTYPES)}"),
            ("surrogate.kind", self.surrogate.kind in SURROGATES, f"one of {list(SURROGATES)}"),
            ("surrogate.fov_temperature", self.surrogate.fov_temperature > 0, "a number > 0 (cosine units)"),
            ("surrogate.outage_temperature", self.surrogate.outage_temperature > 0, "a number > 0 (cosine units)"),
        ]


def non_finite_problems(cfg: Any, prefix: str) -> list[str]:
    """``key=value: allowed a finite number`` for every NaN or infinite float field (nested too)."""
    problems = []
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        if is_dataclass(value):
            problems += non_finite_problems(value, f"{prefix}{f.name}.")
        elif isinstance(value, float) and not math.isfinite(value):
            problems.append(f"{prefix}{f.name}={value!r}: allowed a finite number")
    return problems


def _lookup(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted-key view of a (nested) dataclass, for logging and run summaries."""
    out: dict[str, Any] = {}
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        if is_dataclass(value):
            out.update(flatten(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out
