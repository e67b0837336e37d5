"""Spray liquid by the Tree Row Volume method and what the LiDAR saves (seed eqs. 7-10).

V[ON] = k RH RW D (7), V[ON/OFF] = k RH RW DWT (8), V[TreeVolume] = k TV (9),
V(l/ha) = (V(l) / 2) / CA * 10000 with CA = D * row_spacing / 2 (10): each side of the
sprayer covers half the inter-row and half its row's canopy. All pure functions.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

DEFAULT_K_L_PER_M3 = 0.033   # unit canopy volume: litres per m3 of canopy (seed ref. 20)
DEFAULT_ROW_WIDTH_M = 1.5    # seed Table 1: 522.91 m3 = 3.79 m * RW * 92 m gives RW = 1.50 m
DEFAULT_ROW_SPACING_M = 4.5  # seed orchard: 4.5 m x 2.0 m


def _nonneg(**values: float) -> None:
    for name, v in values.items():
        if not np.isfinite(v) or v < 0:
            raise ValueError(f"{name} must be a finite number >= 0, got {v}")


def row_volume_m3(rh_m: float, rw_m: float, d_m: float) -> float:
    """Tree Row Volume: the row as a parallelepiped RH x RW x D."""
    _nonneg(rh_m=rh_m, rw_m=rw_m, d_m=d_m)
    return rh_m * rw_m * d_m


def spray_on_l(k: float, rh_m: float, rw_m: float, d_m: float) -> float:
    """Equation 7: sprayer always on over the whole displacement D."""
    _nonneg(k=k)
    return k * row_volume_m3(rh_m, rw_m, d_m)


def spray_on_off_l(k: float, rh_m: float, rw_m: float, dwt_m: float) -> float:
    """Equation 8: sprayer on only over the displacement with trees DWT."""
    _nonneg(k=k)
    return k * row_volume_m3(rh_m, rw_m, dwt_m)


def spray_tree_volume_l(k: float, tv_m3: float) -> float:
    """Equation 9: liquid in proportion to the canopy volume TV of the trees detected."""
    _nonneg(k=k, tv_m3=tv_m3)
    return k * tv_m3


def covered_area_m2(d_m: float, row_spacing_m: float) -> float:
    """CA of one side: displacement times half the distance between rows."""
    _nonneg(d_m=d_m, row_spacing_m=row_spacing_m)
    return d_m * row_spacing_m / 2.0


def litres_per_hectare(v_l: float, ca_m2: float) -> float:
    """Equation 10: half the litres (half the row's canopy faces this side) over CA."""
    _nonneg(v_l=v_l)
    if not (np.isfinite(ca_m2) and ca_m2 > 0):
        raise ValueError(f"covered area must be > 0 m2, got {ca_m2}")
    return (v_l / 2.0) / ca_m2 * 10000.0


def saving_percent(v_l: float, reference_l: float) -> float:
    """How much less than the reference (always-on TRV) volume, in percent."""
    _nonneg(v_l=v_l)
    if not (np.isfinite(reference_l) and reference_l > 0):
        raise ValueError(f"reference volume must be > 0 l, got {reference_l}")
    return (1.0 - v_l / reference_l) * 100.0


def displacement_with_trees_m(start_m: ArrayLike, end_m: ArrayLike) -> float:
    """DWT: length of the union of the trees' [start, end] spans (overlaps counted once)."""
    s, e = np.asarray(start_m, float), np.asarray(end_m, float)
    if s.shape != e.shape:
        raise ValueError("start_m and end_m differ in length")
    if np.any(e < s):
        raise ValueError("a tree ends before it starts")
    total, cur_s, cur_e = 0.0, None, None
    for a, b in sorted(zip(s.tolist(), e.tolist())):
        if cur_e is None or a > cur_e:
            if cur_e is not None:
                total += cur_e - cur_s
            cur_s, cur_e = a, b
        else:
            cur_e = max(cur_e, b)
    if cur_e is not None:
        total += cur_e - cur_s
    return total


def mean_spacing_m(center_m: ArrayLike) -> float | None:
    """Mean distance between consecutive tree centres; None for fewer than two trees."""
    c = np.sort(np.asarray(center_m, float))
    return float(np.mean(np.diff(c))) if c.size >= 2 else None


@dataclass(frozen=True)
class SideSavings:
    """Every Table 1 figure of one side; None where the inputs cannot give it (see notes)."""

    tree_count: int                 # trees only: a hedge segment is not a tree
    hedge_count: int                # segments of touching canopies measured as one piece
    hedge_length_m: float
    mean_spacing_m: float | None
    mean_height_m: float | None
    displacement_m: float
    covered_area_m2: float
    row_volume_m3: float | None
    on_l: float | None
    on_l_per_ha: float | None
    displacement_with_trees_m: float
    on_off_l: float | None
    on_off_l_per_ha: float | None
    saving_on_off_pct: float | None
    tree_volume_m3: float
    tree_volume_l: float
    tree_volume_l_per_ha: float | None
    saving_tree_volume_pct: float | None
    notes: tuple[str, ...] = ()


def side_savings(heights_m: ArrayLike, volumes_m3: ArrayLike, start_m: ArrayLike, end_m: ArrayLike, center_m: ArrayLike,
                 displacement_m: float,
                 k: float = DEFAULT_K_L_PER_M3, row_width_m: float = DEFAULT_ROW_WIDTH_M,
                 row_spacing_m: float = DEFAULT_ROW_SPACING_M, row_height_m: float | None = None,
                 kinds: Sequence[str] | None = None) -> SideSavings:
    """Table 1 for one side from its canopy pieces (arrays) and the displacement D.

    `kinds` says of each piece whether it is a "tree" or a "hedge" segment (all trees when not
    given): a hedge's volume, height and extent count like a tree's, but it is not counted as
    a tree nor spaced like one. RH is the pieces' mean height unless row_height_m is given. With
    no trees or no displacement the figures that would divide by zero are None and a note says why.
    """
    heights, volumes = np.asarray(heights_m, float), np.asarray(volumes_m3, float)
    _nonneg(displacement_m=displacement_m, k=k, row_width_m=row_width_m, row_spacing_m=row_spacing_m)
    notes: list[str] = []
    n = int(heights.size)
    hedge = np.array([k == "hedge" for k in kinds], bool) if kinds is not None else np.zeros(n, bool)
    if hedge.size != n:
        raise ValueError(f"kinds: {hedge.size} given for {n} canopy pieces")
    rh = row_height_m if row_height_m is not None else (float(np.mean(heights)) if n else None)
    dwt = displacement_with_trees_m(start_m, end_m)
    tv = float(np.sum(volumes)) if n else 0.0
    ca = covered_area_m2(displacement_m, row_spacing_m)
    if n == 0:
        notes.append("no trees detected on this side")
    hedge_length = float(np.sum((np.asarray(end_m, float) - np.asarray(start_m, float))[hedge])) if hedge.any() else 0.0
    if hedge.any():
        notes.append(f"{int(hedge.sum())} hedge segment(s), {hedge_length:.1f} m of touching canopies: their volume "
                     f"is sprayed, but they are not counted as trees")
    if rh is None:
        notes.append("no row height (no trees): TRV volumes and savings cannot be computed")
    if ca <= 0:
        notes.append("no displacement: l/ha cannot be computed")
    trv = row_volume_m3(rh, row_width_m, displacement_m) if rh is not None else None
    v_on = spray_on_l(k, rh, row_width_m, displacement_m) if rh is not None else None
    v_onoff = spray_on_off_l(k, rh, row_width_m, dwt) if rh is not None else None
    v_tree = spray_tree_volume_l(k, tv)

    def per_ha(v: float | None) -> float | None:
        return litres_per_hectare(v, ca) if v is not None and ca > 0 else None

    def saving(v: float | None) -> float | None:
        return saving_percent(v, v_on) if v is not None and v_on else None

    if v_on == 0.0:
        notes.append("TRV volume is zero: savings cannot be computed")
    return SideSavings(
        tree_count=n - int(hedge.sum()), hedge_count=int(hedge.sum()), hedge_length_m=hedge_length,
        mean_spacing_m=mean_spacing_m(np.asarray(center_m, float)[~hedge]), mean_height_m=rh,
        displacement_m=displacement_m, covered_area_m2=ca, row_volume_m3=trv,
        on_l=v_on, on_l_per_ha=per_ha(v_on), displacement_with_trees_m=dwt,
        on_off_l=v_onoff, on_off_l_per_ha=per_ha(v_onoff), saving_on_off_pct=saving(v_onoff),
        tree_volume_m3=tv, tree_volume_l=v_tree, tree_volume_l_per_ha=per_ha(v_tree),
        saving_tree_volume_pct=saving(v_tree), notes=tuple(notes),
    )
