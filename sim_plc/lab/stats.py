"""One-way analysis of variance and the F distribution's tail, without scipy at run time."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Anova:
    df_between: int
    df_within: int
    ss_between: float
    ss_within: float
    ms_between: float
    ms_within: float
    f: float
    p: float

    @property
    def df_total(self) -> int:
        return self.df_between + self.df_within

    @property
    def ss_total(self) -> float:
        return self.ss_between + self.ss_within


def one_way_anova(groups: list[np.ndarray]) -> Anova:
    """Classic one-way ANOVA of `groups` (NaNs dropped); F and its upper-tail p-value."""
    gs = [np.asarray(g, dtype=float) for g in groups]
    gs = [g[~np.isnan(g)] for g in gs]
    if len(gs) < 2 or any(len(g) == 0 for g in gs):
        raise ValueError("one_way_anova: need at least two non-empty groups")
    n = sum(len(g) for g in gs)
    if n <= len(gs):
        raise ValueError("one_way_anova: need more observations than groups")
    grand = np.concatenate(gs).mean()
    ss_b = float(sum(len(g) * (g.mean() - grand) ** 2 for g in gs))
    ss_w = float(sum(((g - g.mean()) ** 2).sum() for g in gs))
    df_b, df_w = len(gs) - 1, n - len(gs)
    ms_b, ms_w = ss_b / df_b, ss_w / df_w
    if ms_w == 0.0:
        f = math.inf if ms_b > 0 else math.nan
    else:
        f = ms_b / ms_w
    return Anova(df_b, df_w, ss_b, ss_w, ms_b, ms_w, f, f_sf(f, df_b, df_w))


def f_sf(f: float, d1: float, d2: float) -> float:
    """P(F > f) for an F(d1, d2) variable: I_{d2/(d2+d1 f)}(d2/2, d1/2)."""
    if math.isnan(f):
        return math.nan
    if f <= 0.0:
        return 1.0
    if math.isinf(f):
        return 0.0
    return betainc(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f))


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b), by its continued fraction (modified Lentz)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log1p(-x))
    # the fraction converges fast only below the mean; use the symmetry above it
    if x > (a + 1.0) / (a + b + 2.0):
        return 1.0 - betainc(b, a, 1.0 - x)
    return math.exp(log_front) * _beta_cf(a, b, x) / a


def _beta_cf(a: float, b: float, x: float) -> float:
    tiny, eps = 1e-300, 1e-15
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 1000):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),
                    -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < eps:
            break
    return h
