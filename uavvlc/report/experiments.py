"""The experiments of SPEC 10, one record each: what tells its variants apart, its figure, its claims.

A record's sweep is its Hydra config, ``conf/experiment/<name>.yaml`` (``hydra.sweeper.params``):
the values the report expects (:meth:`Experiment.spec_values`) are read from there, not written
again here, and the fake sweep of ``scripts/fake_sweep.py`` reads them the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import yaml

from uavvlc.learn.config import CONF_DIR
from uavvlc.report.overrides import canon, expand_sweep_value, parse_override


@dataclass(frozen=True)
class PairwiseClaim:
    """``better`` beats each of ``against`` on ``metric`` (``direction`` +1: a larger value, -1: a
    smaller one), by about ``size`` (None: a direction only). The values are ``factor``'s (None:
    the experiment's first factor); the experiment's other factors are held fixed, one comparison
    per combination of their values (E5's grid)."""

    text: str
    better: str
    against: tuple[str, ...]
    size: float | None = None
    metric: str = "reward"
    direction: int = +1
    factor: str | None = None


@dataclass(frozen=True)
class TrendClaim:
    """``metric`` moves in ``direction`` (+1 up, -1 down) with the factor (on a log10 axis if ``log_x``)."""

    text: str
    metric: str
    direction: int
    log_x: bool = False


@dataclass(frozen=True)
class Figure:
    kind: str  # "curves" (over frames), "min_rate" (E2's rate against R_min), "grid" (E5's rate against power)
    title: str
    metrics: tuple[str, ...] = ("reward",)
    colour_by: str | None = None


@dataclass(frozen=True)
class Experiment:
    id: str
    name: str  # conf/experiment/<name>.yaml
    title: str
    factors: tuple[str, ...]  # resolved-config paths that tell the variants apart
    override_keys: tuple[str, ...]  # override keys that set them
    figure: Figure
    claims: tuple[PairwiseClaim | TrendClaim, ...] = ()
    spec_setting: dict = field(default_factory=dict)  # config path -> SPEC 10's fixed value

    @property
    def spec_values(self) -> dict[str, list]:
        """Factor path -> the values its sweep runs (one-factor experiments; from conf/experiment/)."""
        if len(self.factors) != 1:
            return {}
        values = sweep_params(self.name).get(self.override_keys[0])
        return {self.factors[0]: [typed(v) for v in values]} if values else {}


@cache
def sweep_params(name: str) -> dict[str, list[str]]:
    """``hydra.sweeper.params`` of ``conf/experiment/<name>.yaml``, each expanded to its values."""
    path = CONF_DIR / "experiment" / f"{name}.yaml"
    if not path.is_file():
        return {}
    params = (((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get("sweeper") or {}).get("params") or {}
    return {parse_override(f"{key}=")[0]: expand_sweep_value(str(value)) for key, value in params.items()}


def typed(text: str):
    """A canonical value as the config holds it: bool, number or text."""
    text = canon(text)
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


EXPERIMENTS = {
    exp.name: exp
    for exp in (
        Experiment(
            "E1",
            "alpha_sweep",
            "reward, rate and power convergence over alpha",
            ("scenario.alpha",),
            ("scenario.alpha",),
            Figure(
                "curves", "E1: convergence over alpha", ("reward", "total_rate_mbps", "total_power_w"), "scenario.alpha"
            ),
            (TrendClaim("The power rises with alpha (E1).", "total_power_w", +1),),
        ),
        Experiment(
            "E2",
            "min_rate_sweep",
            "total rate against the minimum rate R_min",
            ("scenario.min_user_rate",),
            ("scenario.min_user_rate",),
            Figure("min_rate", "E2: total rate against R_min"),
            (TrendClaim("The total rate falls as R_min rises (E2).", "total_rate_mbps", -1, log_x=True),),
        ),
        Experiment(
            "E3",
            "algorithms",
            "modified MADDPG against MADDPG, dec-MADDPG and DDPG; beside them the SAC and PPO families and SHAC",
            ("algo.name",),
            ("algo", "algo.name"),
            Figure("curves", "E3: algorithms"),
            (
                PairwiseClaim(
                    "The proposed (modified) MADDPG earns more reward than MADDPG, dec-MADDPG and DDPG (E3).",
                    "modified",
                    ("maddpg", "dec_maddpg", "ddpg"),
                ),
                PairwiseClaim(
                    "The global critics learn better from the paper's interference reward than from the team "
                    "reward (SPEC [D12]: measured, not assumed; `modified_team` is `modified` with "
                    "`scenario.global_reward=team`).",
                    "modified",
                    ("modified_team",),
                ),
                PairwiseClaim(
                    "Beyond the paper: the proposed (modified) MADDPG earns more reward than TorchRL's SAC and PPO "
                    "families (masac, isac, mappo, ippo) on the same budget (E3).",
                    "modified",
                    ("masac", "isac", "mappo", "ippo"),
                ),
                PairwiseClaim(
                    "Beyond the paper (SPEC 8c): learning through the physics (SHAC, the analytic-gradient "
                    "learner) earns more reward than the paper's modified MADDPG on the same budget (E3).",
                    "shac",
                    ("modified",),
                ),
            ),
        ),
        Experiment(
            "E4",
            "comp",
            "CoMP against non-CoMP",
            ("scenario.comp",),
            ("scenario.comp",),
            Figure("curves", "E4: CoMP vs non-CoMP", ("reward", "total_rate_mbps")),
            (PairwiseClaim("CoMP gives about +12% reward over non-CoMP (E4).", "true", ("false",), 0.12),),
            {"scenario.num_uavs": 5, "scenario.num_users": 15},
        ),
        Experiment(
            "E5",
            "grid",
            "rate against power over F, M, alpha and CoMP",
            ("scenario.num_uavs", "scenario.num_users", "scenario.alpha", "scenario.comp"),
            ("scenario.num_uavs", "scenario.num_users", "scenario.alpha", "scenario.comp"),
            Figure("grid", "E5: rate against power"),
            (
                PairwiseClaim(
                    "The total rate rises with the number of UAVs (E5: F = 5 over F = 3 at each M, alpha and CoMP).",
                    "5",
                    ("3",),
                    metric="total_rate_mbps",
                    factor="scenario.num_uavs",
                ),
                PairwiseClaim(
                    "CoMP uses less power than non-CoMP (E5: at each F, M and alpha).",
                    "true",
                    ("false",),
                    metric="total_power_w",
                    direction=-1,
                    factor="scenario.comp",
                ),
                PairwiseClaim(
                    "CoMP raises the total rate over non-CoMP (E5: at each F, M and alpha).",
                    "true",
                    ("false",),
                    metric="total_rate_mbps",
                    factor="scenario.comp",
                ),
            ),
        ),
        Experiment(
            "E6",
            "motion",
            "constant acceleration against constant velocity",
            ("scenario.motion",),
            ("scenario.motion",),
            Figure("curves", "E6: acceleration vs velocity"),
            (
                PairwiseClaim(
                    "Constant acceleration gives about +8% reward over constant velocity (E6): against the "
                    "instant-jump baseline [D3] and the bounded one [D3b] (velocity changes at most as fast "
                    "as constant acceleration could change it in a frame).",
                    "constant_acceleration",
                    ("constant_velocity", "constant_velocity_bounded"),
                    0.08,
                ),
            ),
            {"scenario.alpha": 0.8},
        ),
    )
}
