"""uavvlc: multi-agent RL for UAVs carrying visible-light access points (CoMP + NOMA)."""

from uavvlc.config import ChannelConfig, ConfigError, ScenarioConfig

__all__ = ["ChannelConfig", "ConfigError", "ScenarioConfig"]
__version__ = "0.1.0"
