"""The physical state (``uavvlc/env/state.py``): a given start is checked, a state that cannot be
(NaN, outside the disk or the altitudes, too fast, a user off the ground) or of the wrong shape is
refused naming its entry."""

import pytest
import torch

from helpers import make_env, start_from


def test_exact_start_rejects_wrong_shape():
    env = make_env(3)
    with pytest.raises(ValueError, match="uav_position"):
        start_from(env, uav_position=torch.zeros(3, 2, 3))


@pytest.mark.parametrize(
    "entry,value,message",
    [
        ("uav_position", torch.tensor([[[25.0, 25.0, float("nan")]]]), "NaN or infinity"),
        ("uav_position", torch.tensor([[[200.0, 25.0, 50.0]]]), "uav_position.*inside the disk"),
        ("uav_position", torch.tensor([[[25.0, 25.0, 300.0]]]), "uav_position"),
        ("uav_velocity", torch.tensor([[[30.0, 0.0, 0.0]]]), "uav_velocity"),
        ("user_position", torch.tensor([[[25.0, 25.0, 3.0]]]), "user_position.*z = 0"),
    ],
)
def test_reset_rejects_a_state_that_cannot_be(entry, value, message):
    env = make_env(1, num_uavs=1, num_users=1)
    with pytest.raises(ValueError, match=message):
        start_from(env, **{entry: value})
