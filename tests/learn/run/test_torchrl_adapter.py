"""The one adapter to TorchRL's internals (``uavvlc/learn/run/torchrl_adapter.py``): the collector's carrier."""

import torch
from torchrl.collectors import Collector

from helpers import make_env
from uavvlc.learn.run.torchrl_adapter import collector_carrier, restore_collector_carrier


def test_carrier_is_the_next_batchs_start_and_restoring_it_restarts_there():
    env = make_env(2, decisions_per_frame=5, frames_per_episode=4)
    collector = Collector(env, policy=None, frames_per_batch=10, total_frames=30)
    batches = iter(collector)
    first = next(batches)
    carrier = collector_carrier(collector)
    # the carrier is where the last step of the batch led: the next batch starts from it
    torch.testing.assert_close(carrier["state", "uav_position"], first["next", "state", "uav_position"][:, -1])
    torch.manual_seed(7)
    second = next(batches)
    torch.testing.assert_close(second["state", "uav_position"][:, 0], carrier["state", "uav_position"])
    # restored, the next batch starts from it again (its first step is the second batch's)
    restore_collector_carrier(collector, carrier)
    again = next(batches)
    torch.testing.assert_close(again["state", "uav_position"][:, 0], carrier["state", "uav_position"])
    torch.testing.assert_close(again["agents", "observation"][:, 0], second["agents", "observation"][:, 0])
    collector.shutdown()
