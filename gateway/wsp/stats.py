"""The seed's statistics: a factorial analysis of variance and Duncan's multiple range test.

ANOVA: sequential (type I) sums of squares from least squares on dummy-coded factors, one
term after the other, as in statsmodels' anova_lm(typ=1); for a balanced layout the order
does not matter. Duncan (1955): means in order; two means p places apart differ when their
difference exceeds R_p = q(1 - alpha_p; p, df) * sqrt(MSE / n), alpha_p = 1 - (1 - alpha)^(p-1),
q the studentized range (SciPy) - and a range inside one that does not differ is not tested.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Term:
    name: str
    df: int
    ss: float
    ms: float
    f: float
    p: float


def _dummies(levels: np.ndarray) -> np.ndarray:
    u = np.unique(levels)
    return (levels[:, None] == u[None, 1:]).astype(float)


def anova(y: np.ndarray, factors: dict[str, np.ndarray], interactions: bool = False) -> list[Term]:
    """Terms of `factors` (main effects, then two- and three-way interactions when asked) and Error."""
    y = np.asarray(y, float)
    names = list(factors)
    cols = {n: _dummies(np.asarray(factors[n])) for n in names}
    terms = [(n, cols[n]) for n in names]
    if interactions:
        for k in (2, 3):
            for combo in combinations(names, k):
                block = cols[combo[0]]
                for n in combo[1:]:
                    block = np.einsum("ij,ik->ijk", block, cols[n]).reshape(len(y), -1)
                terms.append((":".join(combo), block))
    x = np.ones((len(y), 1))
    rss_prev = float(((y - y.mean()) ** 2).sum())
    rank_prev = 1
    rows = []
    for name, block in terms:
        x = np.hstack([x, block])
        beta, *_ = np.linalg.lstsq(x, y, rcond=None)
        rss = float(((y - x @ beta) ** 2).sum())
        rank = int(np.linalg.matrix_rank(x))
        rows.append((name, rank - rank_prev, rss_prev - rss))
        rss_prev, rank_prev = rss, rank
    df_e = len(y) - rank_prev
    if df_e <= 0:
        raise ValueError(f"anova: {len(y)} observations leave no degrees of freedom for the error")
    mse = rss_prev / df_e
    out = [Term(n, d, ss, ss / d, (ss / d) / mse, float(stats.f.sf((ss / d) / mse, d, df_e)))
           for n, d, ss in rows if d > 0]
    out.append(Term("Error", df_e, rss_prev, mse, float("nan"), float("nan")))
    return out


def duncan_ranges(k: int, df: int, mse: float, n: float, alpha: float = 0.05) -> np.ndarray:
    """Shortest significant ranges R_p for p = 2..k."""
    ps = np.arange(2, k + 1)
    q = np.array([stats.studentized_range.ppf((1 - alpha) ** (p - 1), p, df) for p in ps])
    return q * np.sqrt(mse / n)


def duncan_letters(means: dict[str, float], df: int, mse: float, n: float, alpha: float = 0.05) -> dict[str, str]:
    """Letters as the seed prints them: means sharing a letter do not differ at `alpha`;
    'a' goes to the smallest mean."""
    names = sorted(means, key=lambda name: means[name])
    m = np.array([means[k] for k in names])
    k = len(m)
    ranges = duncan_ranges(k, df, mse, n, alpha)
    same = np.eye(k, dtype=bool)
    # widest ranges first; a range inside one found not to differ is not tested (Duncan's rule)
    for span in range(k - 1, 0, -1):
        for i in range(0, k - span):
            j = i + span
            covered = any(same[a, b] for a in range(0, i + 1) for b in range(j, k) if (a, b) != (i, j))
            if covered or m[j] - m[i] <= ranges[span - 1]:
                same[i, j] = same[j, i] = True
    # maximal groups of consecutive means that do not differ, each a letter
    groups: list[tuple[int, int]] = []
    for i in range(k):
        j = i
        while j + 1 < k and same[i, j + 1]:
            j += 1
        if not any(g0 <= i and j <= g1 for g0, g1 in groups):
            groups.append((i, j))
    letters = {n: "" for n in names}
    for li, (g0, g1) in enumerate(groups):
        for idx in range(g0, g1 + 1):
            letters[names[idx]] += "abcdefghijklmnopqrstuvwxyz"[li]
    return letters
