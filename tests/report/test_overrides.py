"""Hydra override strings as the report reads them (``uavvlc/report/overrides.py``): sweep values
expanded, one spelling per value."""

from __future__ import annotations

from uavvlc.report import canon, expand_sweep_value


def test_sweep_values_and_canonical_numbers():
    assert expand_sweep_value("0.0,0.2,1") == ["0", "0.2", "1"]
    assert expand_sweep_value("range(0,1,0.25)") == ["0", "0.25", "0.5", "0.75"]
    assert expand_sweep_value("choice(modified,ddpg)") == ["modified", "ddpg"]
    assert expand_sweep_value("glob(*)") is None
    assert canon("1.0") == canon("1") == canon(1) and canon("True") == canon(True) == "true"
