"""The physics of the UAV-VLC-CoMP scenario and its TorchRL environment."""

from uavvlc.env.uav_vlc_env import UavVlcEnv

__all__ = ["UavVlcEnv"]
