"""How many stains there are when some run together: the Boolean model of random discs.

Stains land at random places, so the stained set is a Boolean model of discs with centres at
lambda per area (Stoyan, Kendall & Mecke, Stochastic Geometry and its Applications, ch. 3.1).
Its covered share p and its Euler characteristic per area chi_A (regions less holes) obey
Miles' formulas for isotropic convex grains of mean area A and mean perimeter L:

    p = 1 - exp(-lambda A),      chi_A = exp(-lambda A) (lambda - lambda^2 L^2 / (4 pi)).

Both are measured on the whole card whatever the overlaps: p from the stain share, chi_A by
counting 2x2 pixel patterns (Gray's bit quads), a local count that needs no edge correction.
For discs L^2 / (4 pi A) = E[R]^2 / E[R^2] = kappa, a shape figure of the size spectrum that
the single stains give well (it hardly depends on the bias of which stains stay single). In
the scan two stains closer than a pixel share a border pixel (blur, threshold), so for the
topology each disc is c/2 wider: chi_A = exp(-lambda pi E[(R + c/2)^2]) lambda
(1 - lambda pi (E[R] + c/2)^2), solved for lambda by bisection with pi lambda E[R^2] = -ln(1 - p).

The size spectrum comes from the stains seen single, which are biased towards small ones: a
stain of radius r stays clear of the others with the probability that no other centre falls
within r + R + c of it, less the smaller ones hidden inside it (their centre within r - R + c
leaves its outline round) and less those under BUMP r, whose bump the single-stain test lets pass:
P(r) = exp(-lambda pi E[((r + R + c)^2 - max(r - R + c, 0)^2) 1(R >= BUMP r)]), and clear of the
card's edge with (W - 2r)(H - 2r) / (W H). Each single stain is weighted by 1 / P (Horvitz-Thompson).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gateway.wsp.stains import ROUNDNESS

CONTACT_PX = 1.0   # stains closer than about a pixel share a border pixel after blur and thresholding
# a stain touched by one of less than this times its radius still passes as single: the bump adds
# less than ROUNDNESS - 1 of its area (stains.py)
BUMP = math.sqrt(ROUNDNESS - 1.0)
AREA_TAPER = 0.05  # coverage up to which the area estimate shares in the count (estimate)


@dataclass(frozen=True)
class Estimate:
    density_per_m2: float
    weights: np.ndarray       # relative number of stains each single stain stands for


def euler_per_px2(mask: np.ndarray) -> float:
    """Euler characteristic (4-connected regions less their holes) per pixel area of `mask`, from
    the 2x2 patterns inside it: (n1 - n3 + 2 n_diagonal) / 4 per quad (Gray 1971)."""
    m = np.asarray(mask, dtype=np.int8)
    if m.ndim != 2 or min(m.shape) < 2:
        raise ValueError(f"euler_per_px2: need a 2-d mask at least 2 x 2, got shape {m.shape}")
    a, b, c, d = m[:-1, :-1], m[:-1, 1:], m[1:, :-1], m[1:, 1:]
    s = a + b + c + d
    n1 = np.count_nonzero(s == 1)
    n3 = np.count_nonzero(s == 3)
    nd = np.count_nonzero((s == 2) & (a == d))
    return (n1 - n3 + 2 * nd) / 4.0 / s.size


def _reach(r: np.ndarray, p: np.ndarray, c: float, chunk: int = 1024) -> np.ndarray:
    """E[((r_i + R + c)^2 - max(r_i - R + c, 0)^2) 1(R >= BUMP r_i)] over R with probabilities p."""
    out = np.empty_like(r)
    for i in range(0, r.size, chunk):
        ri = r[i:i + chunk, None]
        near = (ri + r[None, :] + c) ** 2 - np.maximum(ri - r[None, :] + c, 0.0) ** 2
        out[i:i + chunk] = (near * (r[None, :] >= BUMP * ri)) @ p
    return out


def _weights(lam: float, r: np.ndarray, edge: np.ndarray, c: float, rounds: int = 3) -> np.ndarray:
    w = 1.0 / edge
    for _ in range(rounds):      # the other stains' radii R follow the weighted spectrum itself
        w = np.exp(lam * math.pi * _reach(r, w / w.sum(), c)) / edge
    return w / w.sum()


def density_from_euler(chi_per_m2: float, coverage: float, kappa: float, contact_m: float) -> float:
    """Stain centres per m2 from Miles' formula (module doc); `kappa` = E[R] / sqrt(E[R^2])."""
    if not 0.0 < coverage < 1.0 or not 0.0 < kappa <= 1.0 or chi_per_m2 <= 0.0:
        raise ValueError(f"density_from_euler: coverage {coverage}, kappa {kappa}, Euler density "
                         f"{chi_per_m2}/m2; need 0 < coverage < 1, 0 < kappa <= 1, a positive Euler density")
    tau = -math.log1p(-coverage)
    h = contact_m / 2.0

    def excess(lam: float) -> float:
        m2 = tau / (math.pi * lam)
        m1 = kappa * math.sqrt(m2)
        return (math.exp(-tau - lam * math.pi * (2 * h * m1 + h * h))
                * lam * (1.0 - lam * math.pi * (m1 + h) ** 2) - chi_per_m2)

    # chi <= lambda, and the solution lies on the rising branch just above it
    lo = hi = chi_per_m2
    while excess(hi) < 0:
        lo, hi = hi, hi * 1.05
        if hi > 1e3 * chi_per_m2:
            raise ValueError(f"density_from_euler: no stain density explains coverage {coverage:.3f} with "
                             f"Euler density {chi_per_m2:.4g}/m2 (stains too merged to count)")
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def estimate(radii_m: np.ndarray, coverage: float, mask: np.ndarray, width_m: float, height_m: float,
             px_m: float, rounds: int = 3) -> Estimate:
    """`radii_m` of the single stains, `coverage` 0..1 and stain `mask` of the crop `width_m` x
    `height_m`, `px_m` the pixel size."""
    r = np.asarray(radii_m, dtype=float)
    if r.size == 0 or not 0.0 < coverage < 1.0:
        raise ValueError(f"estimate: coverage {coverage} with {r.size} single stains; need 0 < coverage < 1 and stains")
    c = CONTACT_PX * px_m
    edge = np.clip((width_m - 2 * r) * (height_m - 2 * r) / (width_m * height_m), 1e-3, 1.0)
    chi = euler_per_px2(mask) / (px_m * px_m)
    w = 1.0 / edge
    w = w / w.sum()
    lam = 0.0
    for _ in range(rounds):      # kappa from the weighted spectrum, the weights from lambda
        kappa = min(float(w @ r) / math.sqrt(float(w @ r ** 2)), 1.0)
        lam = density_from_euler(chi, coverage, kappa, c)
        w = _weights(lam, r, edge, c)
    # at low coverage -ln(1 - p) / A, A the weighted mean area of the single stains, is as good and
    # errs the other way on a card with more merges than expected (it sees them through their area,
    # the Euler count assumes the expected number): their mean halves the spread. Its share tapers
    # off by AREA_TAPER, where the single stains' mean area starts to run low.
    share = 0.5 * max(0.0, 1.0 - coverage / AREA_TAPER)
    if share > 0.0:
        lam = (1.0 - share) * lam + share * -math.log1p(-coverage) / float(w @ (math.pi * r ** 2))
    return Estimate(lam, w)
