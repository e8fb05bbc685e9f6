"""Numbers as report text: plain values, estimates with their intervals, percentages."""

from __future__ import annotations

import math

from uavvlc.report.stats import Estimate

MISSING = "missing"


def fmt(x: float | None, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return MISSING
    text = f"{x:.{digits}g}"
    return "0" if text in ("-0", "0") else text


def fmt_estimate(est: Estimate, expected_n: int | None = None) -> str:
    if est.n == 0:
        return MISSING
    if est.half_width is None:
        return f"{fmt(est.mean)} (n=1: CI undefined)"
    half = 0.0 if est.half_width <= 1e-9 * max(1.0, abs(est.mean)) else est.half_width  # float noise
    text = f"{fmt(est.mean)} ± {fmt(half, 2)}"
    return text if expected_n in (None, est.n) else f"{text} (n={est.n})"


def fmt_pct(x: float | None) -> str:
    return "undefined" if x is None else f"{100 * x:+.1f}%"
