"""The one place that reaches into TorchRL's internals, and why.

``Collector`` keeps the tensordict it carries from one batch to the next (the env's current
step: observations, the physical state, the episode's progress) in a private attribute, and its
public ``state_dict`` leaves it out. An exact resume (a resumed run ending with the numbers of an
uninterrupted one, tested in ``tests/learn/run/test_experiment.py``) needs it, so it is read and restored here
and nowhere else. If TorchRL renames the attribute, ``tests/learn/run/test_torchrl_adapter.py`` fails first.
"""

from __future__ import annotations

from tensordict import TensorDictBase
from torchrl.collectors import Collector


def collector_carrier(collector: Collector) -> TensorDictBase:
    """A copy of the tensordict the collector will step from next."""
    return collector._carrier.clone()


def restore_collector_carrier(collector: Collector, carrier: TensorDictBase) -> None:
    """Make the collector step from ``carrier`` next (entries of a :func:`collector_carrier`; entries
    the collector does not carry, such as the per-agent episode ends of checkpoints written before
    the env kept them at the root only, are left out)."""
    current = collector._carrier
    current.update(carrier.select(*current.keys(True, True), strict=False))
