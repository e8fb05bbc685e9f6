"""The structured configs in Hydra's ConfigStore (``uavvlc/learn/compose/store.py``): an unknown
option or a misspelt key fails at composition."""

import pytest
from hydra.errors import ConfigCompositionException

from runs import compose_run


def test_unknown_algo_fails_at_composition():
    with pytest.raises(ConfigCompositionException, match="algo"):
        compose_run("algo=ppo")


def test_misspelt_key_fails_at_composition():
    with pytest.raises(ConfigCompositionException, match="lr_actr"):
        compose_run("train.lr_actr=0.1")
