"""The claims' statistics: Welch's interval keeps its level at a handful of seeds, margins, Holm."""

import numpy as np
import pytest

from osfd_torchrl.report.stats import holm, margin_for, verdict, welch_contrast


def test_welch_interval_matches_the_textbook_formula():
    a, b = [0.9, 1.0, 0.95, 0.8, 1.0], [0.1, 0.5, 0.3, 0.2, 0.4]
    c = welch_contrast([a, b], (1, -1))
    va, vb = np.var(a, ddof=1) / 5, np.var(b, ddof=1) / 5
    df = (va + vb) ** 2 / (va**2 / 4 + vb**2 / 4)
    from scipy import stats

    half = stats.t.ppf(0.975, df) * np.sqrt(va + vb)
    assert c.point == pytest.approx(np.mean(a) - np.mean(b))
    assert (c.lo, c.hi) == pytest.approx((c.point - half, c.point + half))
    assert c.p == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)


def test_with_no_true_difference_a_verdict_comes_about_five_percent_of_the_time():
    rng = np.random.default_rng(0)
    for n in (2, 5):
        calls = [verdict(c.lo, c.hi) != "not resolved"
                 for c in (welch_contrast([list(rng.normal(size=n)), list(rng.normal(size=n))], (1, -1))
                           for _ in range(2000))]
        assert np.mean(calls) <= 0.065  # the percentile bootstrap over seeds: 12% at n=5, 34% at n=2


def test_a_difference_of_differences_is_one_contrast_of_four_groups():
    g = [[1.0, 1.2], [0.0, 0.2], [0.5, 0.7], [0.4, 0.6]]
    c = welch_contrast(g, (1, -1, -1, 1))
    assert c.point == pytest.approx((1.1 - 0.1) - (0.6 - 0.5)) and c.lo < c.point < c.hi


def test_groups_without_spread_give_a_point_interval_and_one_value_is_refused():
    c = welch_contrast([[1.0, 1.0], [0.5, 0.5]], (1, -1))
    assert (c.lo, c.hi, c.p) == (0.5, 0.5, 0.0)
    with pytest.raises(ValueError, match=">= 2 values per group"):
        welch_contrast([[1.0], [0.5, 0.6]], (1, -1))


def test_verdicts_margins_and_holm():
    assert verdict(0.1, 0.5) == "supported" and verdict(-0.5, -0.1) == "contradicted"
    assert verdict(-0.1, 0.5) == "not resolved"
    assert verdict(-0.004, -0.001, margin=0.01) == "tied" and verdict(-0.004, -0.001) == "contradicted"
    assert verdict(-0.02, -0.001, margin=0.01) == "contradicted"  # beyond the margin on one side
    assert margin_for("maze-s_shape r=1") == 0.01 and margin_for("pacman-mediumClassic r=2") == 10.0
    assert margin_for("CartPole-v1") == 0.0
    assert holm([0.01, 0.04, 0.03]) == [True, False, False]  # 0.01 <= 0.05/3; then 0.03 > 0.05/2 stops
    assert holm([0.001, 0.02]) == [True, True]
