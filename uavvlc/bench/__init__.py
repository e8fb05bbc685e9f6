"""Benchmarks: ``python -m uavvlc.bench env`` and ``python -m uavvlc.bench train``.

Every figure is printed beside a baseline measured in the same process, with the ratio: for the
env, the scalar reference of ``tests/reference.py`` (:mod:`uavvlc.bench.env`); for the training
update, the eager limit and a naive per-agent loop (:mod:`uavvlc.bench.updates`).
"""
