"""Statistics over seeds without scipy: Student's t (from the regularized incomplete beta
function), means with t intervals, differences and relative effects, OLS slopes, Spearman's rho and verdicts.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

LEVEL = 0.95


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 1000):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < eps:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, dof: float) -> float:
    """P(T <= t) for Student's t with ``dof`` (real, > 0) degrees of freedom."""
    tail = 0.5 * betainc(dof / 2.0, 0.5, dof / (dof + t * t))
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, dof: float) -> float:
    """The p-quantile of Student's t with ``dof`` (real, > 0) degrees of freedom."""
    if not 0.0 < p < 1.0 or not dof > 0:
        raise ValueError(f"t_quantile needs 0 < p < 1 and dof > 0, got p={p}, dof={dof}")
    if p < 0.5:
        return -t_quantile(1.0 - p, dof)
    if p == 0.5:
        return 0.0
    if dof > 1e7:
        return statistics.NormalDist().inv_cdf(p)
    lo, hi = 0.0, 2.0
    while t_cdf(hi, dof) < p:
        lo, hi = hi, hi * 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Estimate:
    """Mean over replicates with a Student-t interval; ``half_width`` is None when n < 2."""

    mean: float | None
    half_width: float | None
    n: int
    sd: float | None = None

    @property
    def lo(self) -> float | None:
        return None if self.half_width is None else self.mean - self.half_width

    @property
    def hi(self) -> float | None:
        return None if self.half_width is None else self.mean + self.half_width


def mean_ci(values, level: float = LEVEL) -> Estimate:
    """x̄ ± t((1+level)/2, n-1) s / sqrt(n) over the finite values (s: sample sd, n-1)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return Estimate(None, None, 0)
    mean = sum(xs) / n
    if n == 1:
        return Estimate(mean, None, 1)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    return Estimate(mean, t_quantile((1 + level) / 2, n - 1) * sd / math.sqrt(n), n, sd)


@dataclass(frozen=True)
class Effect:
    """A measured effect with its interval (lo/hi None: undefined, ``note`` says why)."""

    value: float | None
    lo: float | None
    hi: float | None
    dof: float | None = None
    n: tuple[int, ...] = ()
    note: str = ""


def relative_effect(a_values, b_values, level: float = LEVEL) -> Effect:
    """e = (ā - b̄)/|b̄| with a delta-method interval and Welch-Satterthwaite degrees of freedom."""
    a, b = mean_ci(a_values), mean_ci(b_values)
    counts = (a.n, b.n)
    if a.n == 0 or b.n == 0:
        return Effect(None, None, None, n=counts, note="a variant has no successful runs")
    if b.mean == 0:
        return Effect(None, None, None, n=counts, note="the baseline mean is 0: relative effect undefined")
    value = (a.mean - b.mean) / abs(b.mean)
    if a.n < 2 or b.n < 2:
        return Effect(value, None, None, n=counts, note="n = 1 in a variant: interval undefined")
    va = a.sd**2 / (a.n * b.mean**2)
    vb = a.mean**2 * b.sd**2 / (b.n * b.mean**4)
    var = va + vb
    if var == 0:
        return Effect(value, value, value, None, counts, "no spread between seeds: the interval is the point")
    dof = var**2 / (va**2 / (a.n - 1) + vb**2 / (b.n - 1))
    half = t_quantile((1 + level) / 2, dof) * math.sqrt(var)
    return Effect(value, value - half, value + half, dof, counts)


def difference(a_values, b_values, level: float = LEVEL) -> Effect:
    """ā - b̄ with Welch's interval: ± t(ν)·sqrt(s_A²/n_A + s_B²/n_B), Welch-Satterthwaite ν."""
    a, b = mean_ci(a_values), mean_ci(b_values)
    counts = (a.n, b.n)
    if a.n == 0 or b.n == 0:
        return Effect(None, None, None, n=counts, note="a variant has no successful runs")
    value = a.mean - b.mean
    if a.n < 2 or b.n < 2:
        return Effect(value, None, None, n=counts, note="n = 1 in a variant: interval undefined")
    va, vb = a.sd**2 / a.n, b.sd**2 / b.n
    if va + vb == 0:
        return Effect(value, value, value, None, counts, "no spread between seeds: the interval is the point")
    dof = (va + vb) ** 2 / (va**2 / (a.n - 1) + vb**2 / (b.n - 1))
    half = t_quantile((1 + level) / 2, dof) * math.sqrt(va + vb)
    return Effect(value, value - half, value + half, dof, counts)


def seeds_needed(a_values, b_values, half_width: float, level: float = LEVEL) -> int | None:
    """Seeds per variant for Δ's interval to shrink to ``half_width`` at the measured spreads.

    n = ceil((z · sqrt(s_A² + s_B²) / half_width)²), z the normal quantile (the t quantile's
    limit: n is large wherever it matters); None without two values in each or a positive width.
    """
    a, b = mean_ci(a_values), mean_ci(b_values)
    if a.sd is None or b.sd is None or not half_width > 0:
        return None
    z = statistics.NormalDist().inv_cdf((1 + level) / 2)
    return max(2, math.ceil((z * math.sqrt(a.sd**2 + b.sd**2) / half_width) ** 2))


def slope_ci(x, y, level: float = LEVEL) -> Effect:
    """OLS slope of y on x with the t interval, n - 2 degrees of freedom."""
    pairs = [(float(u), float(v)) for u, v in zip(x, y, strict=True) if math.isfinite(u) and math.isfinite(v)]
    n = len(pairs)
    if n < 2 or len({u for u, _ in pairs}) < 2:
        return Effect(None, None, None, n=(n,), note="fewer than two distinct x values with successful runs")
    mx = sum(u for u, _ in pairs) / n
    my = sum(v for _, v in pairs) / n
    sxx = sum((u - mx) ** 2 for u, _ in pairs)
    slope = sum((u - mx) * (v - my) for u, v in pairs) / sxx
    if n < 3:
        return Effect(slope, None, None, n=(n,), note="two runs: interval undefined")
    sse = sum((v - my - slope * (u - mx)) ** 2 for u, v in pairs)
    half = t_quantile((1 + level) / 2, n - 2) * math.sqrt(sse / (n - 2) / sxx)
    return Effect(slope, slope - half, slope + half, n - 2, (n,))


def _ranks(values) -> list[float]:
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


def spearman(x, y) -> float | None:
    """Spearman's rank correlation (ties get mean ranks); None for fewer than 3 points or no spread."""
    if len(x) < 3:
        return None
    rx, ry = _ranks(list(x)), _ranks(list(y))
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry, strict=True))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return None if sxx == 0 or syy == 0 else sxy / math.sqrt(sxx * syy)


def verdict(
    lo: float | None, hi: float | None, direction: int, margin: float | None = None, sized: bool = False
) -> str:
    """ "reproduced" / "not reproduced" / "inconclusive" for a claim that the effect has sign ``direction``.

    reproduced: the interval excludes 0 on the claimed side; not reproduced: its far end along
    the claimed direction is below 0, or (with a ``margin``, half the claimed size) below the
    margin: the effect is opposite, or smaller than half the claimed size, however far the
    interval reaches the other way (a verdict that a wider interval on the far side can only keep
    or weaken, never strengthen). A ``sized`` claim (the paper's +12%, +8%) whose interval lies on
    the claimed side but entirely below the margin is not reproduced either: the sign holds, the
    size does not; a direction-only claim there is reproduced (any effect on its side).
    """
    if lo is None or hi is None:
        return "inconclusive"
    # the interval on the claimed side, as (near, far) ends measured along ``direction``
    near, far = (lo, hi) if direction > 0 else (-hi, -lo)
    bar = margin if margin is not None else 0.0
    if near > 0:
        return "not reproduced" if sized and far < bar else "reproduced"
    if far < bar:
        return "not reproduced"
    return "inconclusive"
