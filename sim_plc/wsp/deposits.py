"""The litres per m2 that reach a card on a tree, from what the nozzles really sprayed in a pass.

A pass (sim_plc.lab.rig.PassTrace: nozzle position and the plant's spray bit per section, plant
step by plant step) is what the soft PLC's valve outputs made of the plant: late starts at a
canopy's leading edge, sections closed above a short tree, speed fluctuations. Each spraying
nozzle puts its flow on the canopy's face as a Gaussian footprint that widens with the distance
d to the face (sd SPREAD_X d along travel, SPREAD_Z d upwards: a fan standing upright), so the
liquid per area falls with distance (as 1 / d once swept along a pass). The canopy's cross-section is an ellipse:
its face at the card's height is farther away at the top and bottom than in the middle. A card
collects its footprint share times CAPTURE; air-blast penetration into the canopy falls with
speed too, hence the extra (v_ref / v)^0.5 (the seed's deposits fall faster than 1 / v).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_plc.plant.course import Target
from sim_plc.plant.params import PlantParams

ROWS = ("upper", "middle", "lower")
COLUMNS = ("A", "B", "C")
ROW_HEIGHT_SHARE = {"upper": 0.8, "middle": 0.5, "lower": 0.2}    # up the canopy from its bottom
COLUMN_LENGTH_SHARE = {"A": 0.15, "B": 0.5, "C": 0.85}           # along it from its leading edge
CANOPY_HALF_WIDTH_M = 0.7      # trunk to the face at the canopy's widest (the orchard simulator's trees)
SPREAD_X = 0.15                # footprint sd along travel per metre of distance (a fan standing upright)
SPREAD_Z = 0.30                # and upwards
CAPTURE = 1.6                  # share of the footprint a card collects: the seed's air blast carries the
                               # fine droplets of several overlapping nozzles into the canopy; this sets the
                               # deposits near the seed's coverage range (Table 8)
REF_SPEED_MPS = 3.0 / 3.6


@dataclass(frozen=True)
class CardSpot:
    x_m: float          # along travel, at the nozzles' path (m)
    z_m: float          # height (m)
    distance_m: float   # from the nozzles to the canopy's face at that height (m)
    side: str
    row: str
    column: str


def spots_on(target: Target, half_width_m: float = CANOPY_HALF_WIDTH_M) -> list[CardSpot]:
    """The seed's 3 x 3 card positions on one canopy, column A at its leading edge."""
    h = target.z_high - target.z_low
    out = []
    for row in ROWS:
        z = target.z_low + ROW_HEIGHT_SHARE[row] * h
        u = (z - (target.z_low + h / 2.0)) / (h / 2.0)
        recess = half_width_m * (1.0 - math.sqrt(max(0.0, 1.0 - u * u)))
        for col in COLUMNS:
            out.append(CardSpot(target.x_start + COLUMN_LENGTH_SHARE[col] * target.length, z,
                                target.lateral_m + recess, target.side, row, col))
    return out


def deposits_l_per_m2(t_s: np.ndarray, x_m: np.ndarray, spray: dict[str, np.ndarray], params: PlantParams,
                      spots: list[CardSpot]) -> np.ndarray:
    """Litres per m2 on each spot from a pass: `t_s`, `x_m` the nozzles' time and position per plant
    step, `spray` side -> spray bit mask per step (bit k = section k + 1)."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(x_m, dtype=float)
    if t.ndim != 1 or t.size < 2 or x.shape != t.shape:
        raise ValueError(f"deposits_l_per_m2: t_s and x_m must be equal 1-d arrays of >= 2 steps, "
                         f"got {t.shape} and {x.shape}")
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    v = np.diff(x) / np.diff(t)
    speed = float(np.median(v[v > 0])) if np.any(v > 0) else params.speed_mps
    q = params.nozzle_flow_lps * params.nozzles_per_section * 1e-3       # m3/s per spraying section
    heights = np.asarray(params.section_heights_m)
    penetration = math.sqrt(REF_SPEED_MPS / speed)
    out = np.zeros(len(spots))
    for i, s in enumerate(spots):
        bits = np.asarray(spray[s.side], dtype=np.int64)
        if bits.shape != t.shape:
            raise ValueError(f"deposits_l_per_m2: spray[{s.side!r}] has {bits.size} steps, t_s {t.size}")
        sx, sz = SPREAD_X * s.distance_m, SPREAD_Z * s.distance_m
        near = np.abs(x - s.x_m) < 5.0 * sx
        if not near.any():
            continue
        kx = np.exp(-0.5 * ((x[near] - s.x_m) / sx) ** 2) / (sx * math.sqrt(2 * math.pi))    # 1/m
        kz = np.exp(-0.5 * ((heights - s.z_m) / sz) ** 2) / (sz * math.sqrt(2 * math.pi))     # 1/m
        on = (bits[near, None] >> np.arange(heights.size)) & 1
        volume = q * float(((on * kz).sum(axis=1) * kx * dt[near]).sum())                   # m3/m2
        out[i] = volume * 1e3 * CAPTURE * penetration
    return out
