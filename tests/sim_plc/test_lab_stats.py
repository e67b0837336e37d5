"""The lab's one-way ANOVA equals scipy's on the same data; the F tail is right."""
import math

import numpy as np
import pytest
from scipy import special, stats

from sim_plc.lab.stats import betainc, f_sf, one_way_anova


@pytest.mark.parametrize("seed, sizes, shift", [(0, (35, 35, 35), 0.0), (1, (5, 9, 30, 4), 0.05),
                                                (2, (2, 2), 1.0), (3, (35, 35, 35), 0.3)])
def test_anova_equals_scipy(seed, sizes, shift):
    rng = np.random.default_rng(seed)
    groups = [rng.normal(0.32 + k * shift, 0.14, n) for k, n in enumerate(sizes)]
    a = one_way_anova(groups)
    ref = stats.f_oneway(*groups)
    assert a.f == pytest.approx(ref.statistic, rel=1e-10)
    assert a.p == pytest.approx(ref.pvalue, rel=1e-8, abs=1e-300)
    assert a.df_between == len(sizes) - 1 and a.df_within == sum(sizes) - len(sizes)
    allv = np.concatenate(groups)
    assert a.ss_total == pytest.approx(((allv - allv.mean()) ** 2).sum(), rel=1e-12)
    assert a.ms_within == pytest.approx(a.ss_within / a.df_within)


def test_nans_are_dropped_like_missing_observations():
    g = [np.array([0.3, 0.4, math.nan, 0.35]), np.array([0.5, 0.45, 0.55])]
    a = one_way_anova(g)
    ref = stats.f_oneway(g[0][~np.isnan(g[0])], g[1])
    assert a.f == pytest.approx(ref.statistic) and a.df_within == 4


def test_too_little_data_is_refused():
    with pytest.raises(ValueError, match="two non-empty groups"):
        one_way_anova([np.array([1.0, 2.0])])
    with pytest.raises(ValueError, match="more observations"):
        one_way_anova([np.array([1.0]), np.array([2.0])])


@pytest.mark.parametrize("f, d1, d2", [(1.03, 2, 102), (0.01, 3, 7), (80.0, 2, 102), (2.5, 1, 1)])
def test_f_tail_and_incomplete_beta(f, d1, d2):
    assert f_sf(f, d1, d2) == pytest.approx(stats.f.sf(f, d1, d2), rel=1e-9)
    for a, b, x in [(0.5, 0.5, 0.2), (51, 1, 0.97), (3, 40, 0.05)]:
        assert betainc(a, b, x) == pytest.approx(special.betainc(a, b, x), rel=1e-10)
