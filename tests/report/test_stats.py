"""Statistics over seeds without scipy (``uavvlc/report/stats.py``), against closed forms and tables:
Student's t, means with t intervals, Welch's differences and relative effects, OLS slopes,
Spearman's rho, the verdicts and the seeds an interval needs."""

from __future__ import annotations

import math

import pytest

from reports import t975
from uavvlc import report
from uavvlc.report import difference, mean_ci, relative_effect, slope_ci, t_quantile, verdict


# statistics
def test_t_quantile_against_closed_forms_and_tables():
    assert t_quantile(0.975, 1) == pytest.approx(t975(1), rel=1e-9)
    assert t_quantile(0.975, 2) == pytest.approx(t975(2), rel=1e-9)
    for dof, value in ((3, 3.182446305), (4, 2.776445105), (9, 2.262157163), (29, 2.045229642)):
        assert t_quantile(0.975, dof) == pytest.approx(value, rel=1e-7)
    assert t_quantile(0.975, 1e9) == pytest.approx(1.959963985, rel=1e-7)
    assert t_quantile(0.025, 4) == pytest.approx(-2.776445105, rel=1e-7)
    assert report.t_cdf(t_quantile(0.9, 3.7), 3.7) == pytest.approx(0.9, abs=1e-10)  # real dof (Welch)


def test_mean_ci_is_student_t():
    values = [1.0, 2.0, 4.0]
    mean = 7 / 3
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 2)
    est = mean_ci(values)
    assert est.mean == pytest.approx(mean)
    assert est.half_width == pytest.approx(t975(2) * sd / math.sqrt(3))
    one = mean_ci([5.0])
    assert one.mean == 5.0 and one.half_width is None and one.lo is None
    assert "CI undefined" in report.fmt_estimate(one)
    assert mean_ci([]).n == 0 and report.fmt_estimate(mean_ci([])) == "missing"


def test_relative_effect_delta_method_welch():
    a, b = [-0.9, -1.0, -1.1], [-1.2, -1.0]
    ma, mb = -1.0, -1.1
    va_s, vb_s = 0.01, 0.02  # sample variances
    va = va_s / (3 * mb**2)
    vb = ma**2 * vb_s / (2 * mb**4)
    dof = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 1)
    eff = relative_effect(a, b)
    assert eff.value == pytest.approx((ma - mb) / abs(mb))  # +9.1%: a's reward is the larger, rewards < 0
    assert eff.value > 0
    assert eff.dof == pytest.approx(dof)
    half = t_quantile(0.975, dof) * math.sqrt(va + vb)
    assert (eff.lo, eff.hi) == (pytest.approx(eff.value - half), pytest.approx(eff.value + half))
    assert relative_effect([1.0], [2.0, 2.1]).lo is None  # n = 1: undefined
    assert relative_effect([], [2.0, 2.1]).value is None


def test_slope_ci_ols():
    x = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0]
    y = [1.0, 1.2, 2.0, 2.2, 3.0, 3.2]  # slope 1, residuals ±0.1
    eff = slope_ci(x, y)
    assert eff.value == pytest.approx(1.0)
    se = math.sqrt((6 * 0.01) / 4 / 4.0)  # sse/(n-2)/sxx
    assert eff.hi - eff.value == pytest.approx(t_quantile(0.975, 4) * se)
    assert report.spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)


@pytest.mark.parametrize(
    "lo,hi,direction,margin,word",
    [
        (0.01, 0.2, +1, None, "reproduced"),
        (-0.2, -0.01, +1, None, "not reproduced"),
        (-0.1, 0.3, +1, None, "inconclusive"),
        (-0.02, 0.03, +1, 0.04, "not reproduced"),  # clearly no effect of the claimed size
        (-0.30, 0.03, +1, 0.04, "not reproduced"),  # at most +0.03 however far below: still none
        (-0.03, 0.30, -1, 0.04, "not reproduced"),  # the same along a claimed fall
        (-0.30, 0.05, +1, 0.04, "inconclusive"),  # the margin's end not excluded
        (0.01, 0.03, +1, 0.04, "reproduced"),  # a direction claim: any effect on its side
        (0.05, 0.30, +1, 0.04, "reproduced"),
        (-0.3, -0.1, -1, None, "reproduced"),
        (None, None, +1, None, "inconclusive"),
    ],
)
def test_verdict(lo, hi, direction, margin, word):
    assert verdict(lo, hi, direction, margin) == word


@pytest.mark.parametrize(
    "lo,hi,direction,word",
    [
        (0.01, 0.03, +1, "not reproduced"),  # the sign holds, under half the claimed size (0.04)
        (0.01, 0.05, +1, "reproduced"),  # the claimed size's half is not excluded
        (-0.03, -0.01, -1, "not reproduced"),
        (-0.02, 0.03, +1, "not reproduced"),
        (-0.02, 0.05, +1, "inconclusive"),
        (-0.068, 0.036, +1, "not reproduced"),  # E4's kind: at most +3.6%, below half of the size
    ],
)
def test_verdict_of_a_claimed_size(lo, hi, direction, word):
    assert verdict(lo, hi, direction, 0.04, sized=True) == word


def test_seeds_needed_follow_the_spread_and_the_width():
    a, b = [-0.9, -1.1], [-1.0, -1.2]  # sample sd 0.1414 each
    # (1.96 * sqrt(0.02 + 0.02) / 0.06)^2 = 42.7: 43 seeds each for an interval of ± 0.06
    assert report.seeds_needed(a, b, 0.06) == 43
    assert report.seeds_needed(a, b, 0.12) == 11  # half the width: a quarter of the seeds (10.7)
    assert report.seeds_needed([1.0], b, 0.06) is None and report.seeds_needed(a, b, 0.0) is None


def test_difference_is_welchs():
    a, b = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0]  # sample variances 1 and 5/3
    eff = difference(a, b)
    assert eff.value == pytest.approx(-3.5)
    assert eff.dof == pytest.approx(4.959, abs=1e-3)  # (1/3 + 5/12)^2 / ((1/3)^2/2 + (5/12)^2/3), by hand
    half = t_quantile(0.975, eff.dof) * math.sqrt(1 / 3 + 5 / 12)
    assert (eff.lo, eff.hi) == (pytest.approx(-3.5 - half), pytest.approx(-3.5 + half))
    assert difference([1.0], [2.0, 3.0]).lo is None and difference([], [1.0, 2.0]).value is None
    assert (difference([1.0, 1.0], [0.5, 0.5]).lo, difference([1.0, 1.0], [0.5, 0.5]).hi) == (0.5, 0.5)
