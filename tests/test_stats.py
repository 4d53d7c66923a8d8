"""Wilson score intervals and the small statistics helpers."""

import math

import numpy as np
import pytest

from mjxgrasp.report.stats import finite_mean, rate_summary, size_groups, wilson_interval, z_value

Z95 = 1.959963984540054  # standard-normal 97.5% quantile


def wilson_by_quadratic(k, n, z=Z95):
    """Reference: the interval's ends are the roots p of (k/n - p)^2 = z^2 p (1 - p) / n,
    i.e. (1 + z^2/n) p^2 - (2 k/n + z^2/n) p + (k/n)^2 = 0 (solved with np.roots)."""
    ph = k / n
    roots = np.sort(np.roots([1 + z * z / n, -(2 * ph + z * z / n), ph * ph]).real)
    return roots[0], roots[1]


def test_z_value():
    assert z_value(0.95) == pytest.approx(Z95, rel=1e-12)
    assert z_value(0.99) == pytest.approx(2.5758293035489, rel=1e-9)
    with pytest.raises(ValueError):
        z_value(1.0)


def test_known_values():
    # Hand-derived: p = 0 -> upper = (z^2/n) / (1 + z^2/n); n = 10: 0.384146 / 1.384146.
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.277533, abs=1e-6)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(1 - 0.277533, abs=1e-6)
    # p = 0.5 -> centre 0.5, half-width z sqrt(1/40 + z^2/400) / (1 + z^2/10) = 0.263407.
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.236593, abs=1e-6) and hi == pytest.approx(0.763407, abs=1e-6)


@pytest.mark.parametrize("k,n", [(1, 10), (3, 7), (81, 263), (999, 1000), (1, 1), (50, 5000)])
def test_matches_quadratic_reference(k, n):
    lo, hi = wilson_interval(k, n)
    rlo, rhi = wilson_by_quadratic(k, n)
    assert lo == pytest.approx(rlo, abs=1e-9) and hi == pytest.approx(rhi, abs=1e-9)
    assert lo <= k / n <= hi


def test_vectorised_and_edge_cases():
    k = np.array([0, 1, 5, 9, 10, 0])
    n = np.array([10, 10, 10, 10, 10, 0])
    lo, hi = wilson_interval(k, n)
    assert lo.shape == hi.shape == (6,)
    assert (lo[-1], hi[-1]) == (0.0, 1.0)  # n = 0: no information
    rate = k[:-1] / n[:-1]
    assert np.all((lo[:-1] <= rate) & (rate <= hi[:-1]))
    assert np.all((0 <= lo) & (hi <= 1))
    assert np.allclose(lo[:-1], 1 - hi[:-1][::-1])  # symmetry k <-> n - k
    # wider for higher confidence, narrower with more data
    assert wilson_interval(5, 10, 0.99)[0] < wilson_interval(5, 10)[0]
    assert wilson_interval(50, 100)[1] - wilson_interval(50, 100)[0] < hi[2] - lo[2]
    with pytest.raises(ValueError):
        wilson_interval(11, 10)
    with pytest.raises(ValueError):
        wilson_interval(-1, 10)


def test_helpers():
    s = rate_summary(np.array([True, False, True, True]))
    assert s["n"] == 4 and s["successes"] == 3 and s["success_rate"] == 0.75
    assert s["ci_low"] < 0.75 < s["ci_high"]
    assert math.isnan(rate_summary(np.zeros(0, bool))["success_rate"])
    m, bad = finite_mean([1.0, np.nan, 3.0, np.inf])
    assert m == 2.0 and bad == 2
    assert math.isnan(finite_mean([np.nan])[0])
    sizes = np.array([[0.06, 0.158, 0.21], [0.05, 0.1, 0.2], [0.06 + 1e-12, 0.158, 0.21]])
    u, inv = size_groups(sizes)
    assert u.shape == (2, 3) and list(inv) == [1, 0, 1]


def test_auc_matches_mann_whitney_and_roc_area():
    from scipy.stats import mannwhitneyu

    from mjxgrasp.report.stats import auc, roc_curve

    rng = np.random.default_rng(0)
    label = rng.random(300) < 0.4
    score = np.round(rng.normal(label * 0.8, 1.0), 1)  # rounded: many ties
    u = mannwhitneyu(score[label], score[~label]).statistic
    assert auc(score, label) == pytest.approx(u / (label.sum() * (~label).sum()), rel=1e-12)
    fpr, tpr = roc_curve(score, label)
    assert fpr[0] == tpr[0] == 0 and fpr[-1] == tpr[-1] == 1
    assert np.all(np.diff(fpr) >= 0) and np.all(np.diff(tpr) >= 0)
    assert np.trapezoid(tpr, fpr) == pytest.approx(auc(score, label), rel=1e-12)
    assert auc(-score, label) == pytest.approx(1 - auc(score, label))
    assert np.isnan(auc(score, np.ones(300, bool)))
    assert auc([1.0, 2.0, np.nan], [False, True, True]) == 1.0


def test_paired_verdicts_is_mcnemars_exact_test():
    """paired_verdicts against McNemar's exact p written out from binomial coefficients:
    p = min(1, 2 * sum_{k <= min(b, c)} C(b + c, k) / 2^(b + c)); no discordance gives 1."""
    import math

    import pytest

    from mjxgrasp.report.stats import paired_verdicts

    rng = np.random.default_rng(3)
    for b, c, same in ((0, 0, 5), (3, 3, 10), (7, 1, 4), (0, 9, 2), (12, 5, 40)):
        a = np.array([True] * b + [False] * c + [True] * same)
        o = np.array([False] * b + [True] * c + [True] * same)
        order = rng.permutation(len(a))
        r = paired_verdicts(a[order], o[order])
        n = b + c
        want = min(1.0, 2 * sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2 ** n) if n \
            else 1.0
        assert (r["a_only"], r["b_only"]) == (b, c)
        assert r["p_value"] == pytest.approx(want, rel=1e-9)
    assert paired_verdicts([True] * 9 + [False], [False] * 10)["p_value"] < 0.05
    with pytest.raises(ValueError, match="same rollouts"):
        paired_verdicts([True, False], [True])
