"""LiDAR section geometry for the PLC, one scan at a time (pure functions).

The boom sprays bands of height: section k (1 = lowest) covers
base_m + (k-1) * pitch_m .. base_m + k * pitch_m, as FB_Sprayer's height
mask assumes. A section is asked to spray where the scan shows canopy in its
band on its side, and is given the canopy's cross-section in that band, in
m2: for each plane row of the band with returns, the canopy's depth there
(how far its nearest return reaches out from the row centre towards the
sprayer) times the row's height, summed (seed 000's volume method without
the integration along the row, and without doubling for the far face, which
the sprayer reaches from the next alley). The PLC makes it flow = dose x cross-section
x ground speed, so the litres follow the canopy volume (seed 000, eq. 9) at
any speed; the gateway sends geometry, never a duty.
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

    def __post_init__(self) -> None:
        if not 1 <= self.sections <= 16:
            raise ValueError(f"Boom.sections must be 1..16, got {self.sections}")
        if self.pitch_m <= 0:
            raise ValueError(f"Boom.pitch_m must be > 0, got {self.pitch_m}")


@dataclass(frozen=True)
class SectionSetpoints:
    mask_left: int                  # bit k-1 = section k sees canopy
    mask_right: int
    areas_left: tuple[float, ...]   # canopy cross-section per band, m2, 0 where no canopy
    areas_right: tuple[float, ...]

    def as_plc_values(self) -> dict[str, float]:
        """The exchange-map variables these setpoints are written to."""
        out: dict[str, float] = {"lidar_mask_left": self.mask_left, "lidar_mask_right": self.mask_right}
        for side, areas in (("left", self.areas_left), ("right", self.areas_right)):
            for k, area in enumerate(areas, start=1):
                out[f"lidar_area_{side}_{k}"] = area
        return out


def band_of_rows(rows: np.ndarray, params: CanopyParams, boom: Boom) -> np.ndarray:
    """Boom section index (0-based) of each plane row, -1 outside the boom."""
    z = (rows.astype(np.float32) + 0.5) * np.float32(params.resolution_m)
    band = np.floor((z - boom.base_m) / boom.pitch_m).astype(np.int32)
    band[(band < 0) | (band >= boom.sections)] = -1
    return band


def trunk_centres(rows: np.ndarray, right: np.ndarray, lateral_m: np.ndarray,
                  params: CanopyParams) -> dict[str, float]:
    """Each side's tree centre line in this scan, from the trunk as the survey finds it
    (the farthest returns of the low trunk band, plus a trunk radius); nan where none."""
    z = (rows.astype(np.float32) + 0.5) * np.float32(params.resolution_m)
    low = (z >= params.trunk_band_m[0]) & (z < params.trunk_band_m[1])
    out = {}
    for side, on_side in (("right", right), ("left", ~right)):
        vals = lateral_m[low & on_side]
        if vals.size < 3:
            out[side] = float("nan")
            continue
        face = vals[vals > vals.max() - 0.10]    # the farthest returns: lower branches are nearer
        out[side] = float(np.median(face)) + params.trunk_radius_m
    return out


def section_setpoints(rows: np.ndarray, right: np.ndarray, lateral_m: np.ndarray,
                      params: CanopyParams, boom: Boom = Boom(),
                      row_center_m: float | dict[str, float] | None = None) -> SectionSetpoints:
    """Setpoints from one scan's near-row points (plane row, side, lateral distance);
    row_center_m: the tree centre line, one for both sides or per side (default: params')."""
    centres = row_center_m if isinstance(row_center_m, dict) else \
        dict.fromkeys(("left", "right"), params.row_center_m if row_center_m is None else row_center_m)
    band = band_of_rows(rows, params, boom)
    out = {}
    for side, on_side in (("right", right), ("left", ~right)):
        center = centres[side]
        sel = (band >= 0) & on_side
        b, lat = band[sel], lateral_m[sel]
        counts = np.bincount(b, minlength=boom.sections)
        # the depth of each plane row with returns, summed over the band's rows
        area = np.zeros(boom.sections)
        if b.size:
            cells, inv = np.unique(np.stack([b, rows[sel]]), axis=1, return_inverse=True)
            row_near = np.full(cells.shape[1], np.inf)
            np.minimum.at(row_near, inv.ravel(), lat)
            np.add.at(area, cells[0], np.clip(center - row_near, 0.0, None) * params.resolution_m)
        present = counts >= boom.min_points
        mask = int(sum(1 << k for k in range(boom.sections) if present[k]))
        out[side] = (mask, tuple(float(round(area[k], 4)) if present[k] else 0.0 for k in range(boom.sections)))
    return SectionSetpoints(out["left"][0], out["right"][0], out["left"][1], out["right"][1])
