"""LiDAR section setpoints for the PLC, one scan at a time (pure functions).

The boom sprays bands of height: section k (1 = lowest) covers
base_m + (k-1) * pitch_m .. base_m + k * pitch_m, as FB_Sprayer's height
mask assumes. A section is asked to spray where the scan shows canopy in its
band on its side, at a rate proportional to the canopy's depth there (how
far the canopy reaches out from the row centre towards the sprayer): the
spray volume follows the canopy volume (seed 000, eq. 9), so a thin band of
leaves gets a short PWM duty and a full one 100 %.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gateway.canopy.params import CanopyParams


@dataclass(frozen=True)
class Boom:
    sections: int = 5
    base_m: float = 0.5             # bottom of section 1 (seed 001: boom at 0.5 m)
    pitch_m: float = 0.6
    min_points: int = 3             # returns in a band that make it canopy
    full_depth_m: float = 1.0       # canopy half-width that gets 100 %
    min_rate_pct: float = 25.0      # canopy seen is never sprayed below this

    def __post_init__(self) -> None:
        if not 1 <= self.sections <= 16:
            raise ValueError(f"Boom.sections must be 1..16, got {self.sections}")
        if self.pitch_m <= 0 or self.full_depth_m <= 0:
            raise ValueError("Boom.pitch_m and Boom.full_depth_m must be > 0")


@dataclass(frozen=True)
class SectionSetpoints:
    mask_left: int                  # bit k-1 = section k sees canopy
    mask_right: int
    rates_left: tuple[float, ...]   # % of full flow, 0 where no canopy
    rates_right: tuple[float, ...]

    def as_plc_values(self) -> dict[str, float]:
        """The exchange-map variables these setpoints are written to."""
        out: dict[str, float] = {"lidar_mask_left": self.mask_left, "lidar_mask_right": self.mask_right}
        for side, rates in (("left", self.rates_left), ("right", self.rates_right)):
            for k, rate in enumerate(rates, start=1):
                out[f"lidar_rate_{side}_{k}"] = rate
        return out


def band_of_rows(rows: np.ndarray, params: CanopyParams, boom: Boom) -> np.ndarray:
    """Boom section index (0-based) of each plane row, -1 outside the boom."""
    z = (rows.astype(np.float32) + 0.5) * np.float32(params.resolution_m)
    band = np.floor((z - boom.base_m) / boom.pitch_m).astype(np.int32)
    band[(band < 0) | (band >= boom.sections)] = -1
    return band


def section_setpoints(rows: np.ndarray, right: np.ndarray, lateral_m: np.ndarray,
                      params: CanopyParams, boom: Boom = Boom(), row_center_m: float | None = None
                      ) -> SectionSetpoints:
    """Setpoints from one scan's near-row points (plane row, side, lateral distance)."""
    center = params.row_center_m if row_center_m is None else row_center_m
    band = band_of_rows(rows, params, boom)
    out = {}
    for side, on_side in (("right", right), ("left", ~right)):
        sel = (band >= 0) & on_side
        b, lat = band[sel], lateral_m[sel]
        counts = np.bincount(b, minlength=boom.sections)
        nearest = np.full(boom.sections, np.inf)
        np.minimum.at(nearest, b, lat)
        depth = np.clip(center - nearest, 0.0, None)
        rate = np.clip(100.0 * depth / boom.full_depth_m, boom.min_rate_pct, 100.0)
        present = counts >= boom.min_points
        mask = int(sum(1 << k for k in range(boom.sections) if present[k]))
        out[side] = (mask, tuple(float(round(rate[k], 1)) if present[k] else 0.0 for k in range(boom.sections)))
    return SectionSetpoints(out["left"][0], out["right"][0], out["left"][1], out["right"][1])
