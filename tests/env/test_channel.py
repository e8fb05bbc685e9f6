"""The VLC line-of-sight channel (``uavvlc/env/channel.py``, SPEC 3, eqs. 1-3): the SPEC's sanity
figure straight down, exactly zero outside the field of view, the Lambertian order from the
half-power angle, and the batch-last layout's gains equal the batch-first ones."""

import math

import pytest
import torch

from helpers import F64, one_link
from layouts import DOUBLE, to_batch_first, to_batch_last
from uavvlc.config import ScenarioConfig
from uavvlc.env.channel import channel_gain


def test_channel_gain_straight_down_20m():
    _, td = one_link(20.0)
    assert td["info", "channel_gain"].item() == pytest.approx(2.387e-7, rel=1e-3)


def test_channel_gain_is_exactly_zero_outside_the_cone():
    cfg = ScenarioConfig(**F64)
    uav = torch.tensor([[25.0, 25.0, 10.0]], dtype=torch.float64)
    inside = 10.0 * math.tan(math.radians(59.9))
    outside = 10.0 * math.tan(math.radians(60.1))
    users = torch.tensor([[25.0 + inside, 25.0, 0.0], [25.0 + outside, 25.0, 0.0]], dtype=torch.float64)
    gain = channel_gain(cfg.channel, uav, users)
    assert gain[0, 0] > 0 and gain[0, 1] == 0.0


def test_lambertian_order_from_the_half_power_angle():
    from uavvlc.config import ChannelConfig

    # [D5]: m_L = -ln 2 / ln cos(Phi_half); 30 deg gives 4.82, 60 deg gives order 1
    assert ChannelConfig(half_power_angle_deg=30.0).effective_lambertian_order == pytest.approx(4.818, abs=1e-3)
    assert ChannelConfig(half_power_angle_deg=60.0).effective_lambertian_order == pytest.approx(1.0)
    assert ChannelConfig(lambertian_order=3.0).effective_lambertian_order == 3.0
    # and the gain uses it: straight down cos = 1, so h scales with (m_L + 1)
    _, narrow = one_link(20.0, channel={"half_power_angle_deg": 30.0})
    ratio = narrow["info", "channel_gain"].item() / 2.387e-7
    assert ratio == pytest.approx((4.818 + 1) / 2, rel=1e-3)


def test_channel_gain_batch_last_equals_batch_first():
    cfg = ScenarioConfig(dtype="float64")
    gen = torch.Generator().manual_seed(0)
    uav = torch.rand(32, 3, 3, generator=gen, dtype=DOUBLE) * torch.tensor([50.0, 50.0, 95.0], dtype=DOUBLE)
    user = torch.rand(32, 9, 3, generator=gen, dtype=DOUBLE) * torch.tensor([50.0, 50.0, 0.0], dtype=DOUBLE)
    first = channel_gain(cfg.channel, uav, user)
    last = channel_gain(cfg.channel, to_batch_last(uav), to_batch_last(user), axis=-2)
    assert (first == 0).any() and (first > 0).any()
    assert torch.equal(to_batch_first(last), first)
