"""The scenario configuration (``uavvlc/config.py``): a bad value raises one ConfigError naming every
bad key and its allowed values, an unknown key is refused, the paper's preset."""

import pytest

from helpers import make_env
from uavvlc.config import ConfigError, ScenarioConfig

BAD_CONFIGS = [
    ({"num_uavs": 0}, "num_uavs"),
    ({"num_users": 0}, "num_users"),
    ({"decisions_per_frame": 7}, "decisions_per_frame"),
    ({"alpha": 1.5}, "alpha"),
    ({"alpha": -0.1}, "alpha"),
    ({"altitude_min": 100.0, "altitude_max": 100.0}, "altitude_max"),
    ({"min_link_power": -1.0}, "min_link_power"),
    ({"max_uav_power": -1.0}, "max_uav_power"),
    ({"max_total_power": -2.0}, "max_total_power"),
    ({"user_mobility": "levy"}, "user_mobility"),
    ({"motion": "teleport"}, "motion"),
]


@pytest.mark.parametrize("overrides,key", BAD_CONFIGS)
def test_bad_config_raises_one_error_naming_key_and_allowed_values(overrides, key):
    with pytest.raises(ConfigError, match=rf"scenario\.{key}=.*allowed") as err:
        make_env(1, **overrides)
    assert "allowed" in str(err.value)


def test_bad_config_lists_every_problem_at_once():
    with pytest.raises(ConfigError) as err:
        ScenarioConfig(num_uavs=0, alpha=2.0, motion="x").validate()
    message = str(err.value)
    assert "num_uavs" in message and "alpha" in message and "constant_velocity" in message


def test_unknown_key_from_node_raises():
    with pytest.raises(ConfigError, match="num_uav"):
        ScenarioConfig.from_node({"num_uav": 3})


def test_paper_preset():
    cfg = ScenarioConfig.paper()
    assert (cfg.decisions_per_frame, cfg.slots_per_frame, cfg.frames_per_episode) == (100, 100, 500)
    assert cfg.slots_per_decision == 1 and cfg.decisions_per_episode == 50_000
