"""Timing helpers of the benchmarks: seconds per call, and ratios as printed."""

from __future__ import annotations

import time
from collections.abc import Callable


def time_calls(fn: Callable[[], object], seconds: float, warmup: int = 3, min_calls: int = 5) -> float:
    """Seconds per call of ``fn``, over at least ``seconds`` and ``min_calls`` calls after a warm-up."""
    for _ in range(warmup):
        fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or calls < min_calls:
        fn()
        calls += 1
    return (time.perf_counter() - start) / calls


def ratio(value: float) -> str:
    return f"{value:.2f}x" if value < 10 else f"{value:,.0f}x"
