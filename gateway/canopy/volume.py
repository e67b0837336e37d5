"""Per-tree measures from the plane columns between its start and end (seed II-D).

Volume: each occupied cell's depth, the lateral distance from the canopy
point to the tree's centre line, times the cell's area (its height, the plane
resolution, times the travel during that scan from the odometry), summed per
horizontal section and doubled for the unseen side. Seed 000 multiplies by a
fixed square cell; that equals the travel per scan only at one speed (about
6 km/h at 40 Hz with 4 cm cells), so the odometry is used instead.

The centre line is found from the trunk: below the canopy the farthest
returns in a low band are the trunk's face, one trunk radius short of the
centre.
"""
from __future__ import annotations

import math

import numpy as np

from gateway.canopy.params import CanopyParams
from gateway.canopy.planes import section_edges


def trunk_lateral(near: np.ndarray, params: CanopyParams) -> float:
    """Tree centre's lateral distance from the trunk cells of its columns (nan if no trunk seen)."""
    r0 = int(math.ceil(params.trunk_band_m[0] / params.resolution_m))
    r1 = int(params.trunk_band_m[1] / params.resolution_m)
    band = near[:, r0:r1]
    vals = band[np.isfinite(band)]
    if vals.size < 3:
        return math.nan
    face = vals[vals > vals.max() - 0.10]    # the farthest returns: lower branches are nearer
    return float(np.median(face)) + params.trunk_radius_m


def section_volumes(near: np.ndarray, step_m: np.ndarray, lateral_m: float,
                    params: CanopyParams) -> tuple[float, float, float]:
    """Volume of the three height sections (m3), both sides of the tree."""
    depth = np.clip(np.float32(lateral_m) - near, 0.0, None)          # inf (empty) -> 0
    per_row = (depth * step_m[:, None].astype(np.float32)).sum(axis=0, dtype=np.float64)
    per_row *= 2.0 * params.resolution_m
    e = section_edges(near.shape[1])
    return tuple(float(per_row[a:b].sum()) for a, b in zip(e[:-1], e[1:]))  # type: ignore[return-value]


def canopy_height(near: np.ndarray, params: CanopyParams) -> float:
    """Top of the highest occupied cell (m above the ground)."""
    rows = np.flatnonzero(np.isfinite(near).any(axis=0))
    return float((rows[-1] + 1) * params.resolution_m) if rows.size else 0.0
