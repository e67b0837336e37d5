"""One card's figures from its straightened image: coverage, stains, droplet spectrum, and
whether the counts and sizes can be trusted."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gateway.wsp.droplets import droplet_diameter_m, spectrum
from gateway.wsp.overlap import Estimate, estimate
from gateway.wsp.segment import Segmentation, segment
from gateway.wsp.stains import Regions, find_regions

# Above this coverage stains run into each other so often that the count and sizes cannot be
# trusted: on simulated cards the count (Euler characteristic, overlap.py) is within 5 % and Dv0.5
# within 10 % up to here, Dv0.5 drifting high beyond (tests/gateway/test_wsp_accuracy.py);
# coverage stays valid at any coverage.
MERGE_LIMIT_PCT = 15.0
SIZE_BINS_M = tuple(x * 1e-6 for x in (0, 100, 200, 300, 400, 500, 700, 1000, 1500, 2000, 1e9))


@dataclass(frozen=True)
class CardResult:
    width_mm: float
    height_mm: float
    coverage_pct: float
    stain_count: int                  # stains on the card, overlaps accounted for (overlap.py)
    stains_per_cm2: float
    regions: int                      # blue regions seen, single or run together
    merged_pct: float                 # share of the regions that are stains run together (%)
    stain_hist: dict[str, int]        # estimated stains by diameter bin (um ranges)
    dv01_m: float
    dv05_m: float
    dv09_m: float
    relative_span: float
    reliable: bool                    # counts and sizes can be trusted
    note: str = ""
    stain_diameters_m: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)  # single stains
    weights: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)  # stains each stands for


def _hist(stain_m: np.ndarray, weights: np.ndarray) -> dict[str, int]:
    counts, _ = np.histogram(stain_m, bins=np.array(SIZE_BINS_M), weights=weights)
    out = {}
    for lo, hi, c in zip(SIZE_BINS_M[:-1], SIZE_BINS_M[1:], np.nan_to_num(counts)):
        key = f"{lo * 1e6:.0f}-{hi * 1e6:.0f}um" if hi < 1 else f">{lo * 1e6:.0f}um"
        out[key] = int(round(c))
    return out


def measure(card_rgb: np.ndarray, px_per_mm: float, card_mm: tuple[float, float] | None = None
            ) -> tuple[CardResult, Segmentation, Regions]:
    """`card_rgb` is the straightened card cropped inside its edges, `px_per_mm` its scale, `card_mm`
    the whole card's width and height (default: the crop's). Coverage and stains per area are the
    crop's; the stain count is for the whole card."""
    seg = segment(card_rgb)
    reg = find_regions(seg.mask, seg.alpha)
    h, w = seg.mask.shape
    crop_w_mm, crop_h_mm = w / px_per_mm, h / px_per_mm
    width_mm, height_mm = card_mm or (crop_w_mm, crop_h_mm)
    # the mean stain share, not the thresholded pixels: blur moves ink between pixels but keeps it, so
    # narrow gaps (high coverage) and small stains (low coverage) are not lost to the threshold
    coverage = float(np.clip(seg.alpha.mean(), 0.0, 1.0) * 100.0)
    stain_m = 2.0 * np.sqrt(np.maximum(reg.areas_px[reg.single], 0.0) / math.pi) / px_per_mm * 1e-3
    if stain_m.size == 0 or not 0.0 < coverage < 100.0:
        est = Estimate(0.0, np.empty(0))
    else:
        try:
            est = estimate(stain_m / 2.0, coverage / 100.0, seg.mask, crop_w_mm * 1e-3, crop_h_mm * 1e-3,
                           1e-3 / px_per_mm)
        except ValueError:   # so merged that the model has no answer (flagged below): the regions seen, a floor
            est = Estimate(reg.areas_px.size / (crop_w_mm * crop_h_mm * 1e-6),
                           np.full(stain_m.size, 1.0 / stain_m.size))
    spec = spectrum(droplet_diameter_m(stain_m), est.weights)
    inner = ~reg.at_edge
    merged_pct = float(100.0 * (~reg.single[inner]).mean()) if inner.any() else 0.0
    reliable = coverage <= MERGE_LIMIT_PCT
    note = "" if reliable else (
        f"counts and sizes unreliable: coverage {coverage:.1f} % is above {MERGE_LIMIT_PCT:g} %, where stains "
        f"run together ({merged_pct:.0f} % of the regions are several stains); coverage is valid")
    per_m2 = est.density_per_m2
    n = int(round(per_m2 * width_mm * height_mm * 1e-6))
    res = CardResult(width_mm, height_mm, coverage, n, per_m2 * 1e-4, int(reg.areas_px.size),
                     merged_pct, _hist(stain_m, est.weights * n), spec["dv01_m"], spec["dv05_m"], spec["dv09_m"],
                     spec["relative_span"], reliable, note, stain_m, est.weights)
    return res, seg, reg
