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


def collector_carrier(collector) -> TensorDictBase:
    """A copy of the tensordict the collector will step from next (a collector of this project's,
    such as the analytic loop's, has it as ``carrier``)."""
    if not isinstance(collector, Collector):
        return collector.carrier.detach().clone()
    return collector._carrier.clone()


def restore_collector_carrier(collector, carrier: TensorDictBase) -> None:
    """Make the collector step from ``carrier`` next (entries of a :func:`collector_carrier`; entries
    the collector does not carry, such as the per-agent episode ends of checkpoints written before
    the env kept them at the root only, are left out)."""
    current = collector._carrier if isinstance(collector, Collector) else collector.carrier
    current.update(carrier.select(*current.keys(True, True), strict=False))
