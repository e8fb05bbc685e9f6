"""A top-down picture of one scenario (``uavvlc/env/render.py``, ``UavVlcEnv.render``)."""

import pytest

from helpers import make_env


def test_render_draws_an_rgb_picture_of_the_last_step():
    import numpy as np

    env = make_env(2, num_uavs=3, num_users=9)
    with pytest.raises(RuntimeError, match="nothing to draw"):
        env.render()
    td = env.rollout(4)
    picture = env.render(mode="rgb_array", agent_index_focus=None)
    assert picture.shape == (360, 360, 3) and picture.dtype == np.uint8
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 5  # more than a blank canvas
    other = env.render(tensordict=td[:, 0]["next"], scenario=1, size=200)
    assert other.shape == (200, 200, 3) and not np.array_equal(other, picture[:200, :200])
    with pytest.raises(ValueError, match="rgb_array"):
        env.render(mode="human")
