"""Litres per tree from a pass's measured spray output (pure functions on arrays).

The spray output is what left the nozzles, step by step: litres per side and
section in each time step, with the nozzles' position along the row at that
step. A tree receives what its side's nozzles gave while they were within its
canopy's along-row extent [start_m, end_m); what was sprayed elsewhere on that
side is off target (gaps, missing trees, run-on). Litres per m3 divide by the
tree's canopy volume (seed 000's V, both halves of the tree), the figure
eq. 9's dose k is stated in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIDES = ("left", "right")


@dataclass(frozen=True)
class SprayOutput:
    """One pass as the plant measured it."""
    t_s: np.ndarray          # (n,) time of each step (s)
    x_m: np.ndarray          # (n,) nozzle position along the row at the end of the step (m)
    litres: np.ndarray       # (n, 2, sections) litres given in the step, side 0 left / 1 right


@dataclass(frozen=True)
class TreeExtents:
    """The trees the pass drove past (one entry per tree)."""
    side: np.ndarray         # (m,) 0 left, 1 right
    start_m: np.ndarray      # (m,) canopy start along the row (m)
    end_m: np.ndarray        # (m,) canopy end along the row (m)
    volume_m3: np.ndarray    # (m,) canopy volume (m3)


@dataclass(frozen=True)
class TreeDoses:
    litres_sections: np.ndarray   # (m, sections) litres per tree and section
    litres: np.ndarray            # (m,) litres per tree
    l_per_m3: np.ndarray          # (m,) litres per m3 of the tree's canopy (nan for a zero volume)
    t_center_s: np.ndarray        # (m,) when the nozzles passed the tree's centre (s; nan if never)
    off_target_l: np.ndarray      # (2,) litres per side sprayed outside every tree
    total_l: float                # everything the nozzles gave
    volume_m3: np.ndarray         # (m,) the trees' canopy volumes

    def l_per_m3_overall(self) -> float:
        """Litres on the trees per m3 of their canopy, all trees together (nan without volume)."""
        v = float(self.volume_m3.sum())
        return float(self.litres.sum()) / v if v > 0 else float("nan")


def validate_output(out: SprayOutput) -> None:
    n = out.x_m.shape[0]
    if out.t_s.shape != (n,):
        raise ValueError(f"SprayOutput.t_s: shape {out.t_s.shape}, expected ({n},) like x_m")
    if out.litres.ndim != 3 or out.litres.shape[:2] != (n, 2):
        raise ValueError(f"SprayOutput.litres: shape {out.litres.shape}, expected ({n}, 2, sections)")
    if not np.all(np.isfinite(out.litres)) or np.any(out.litres < 0):
        bad = int(np.flatnonzero(~(np.isfinite(out.litres) & (out.litres >= 0)).reshape(n, -1).any(1))[0])
        raise ValueError(f"SprayOutput.litres: step {bad} holds a negative or non-finite value")
    if not np.all(np.isfinite(out.x_m)):
        raise ValueError(f"SprayOutput.x_m: step {int(np.flatnonzero(~np.isfinite(out.x_m))[0])} is not finite")


def validate_trees(trees: TreeExtents) -> None:
    m = trees.side.shape[0]
    for name in ("start_m", "end_m", "volume_m3"):
        if getattr(trees, name).shape != (m,):
            raise ValueError(f"TreeExtents.{name}: shape {getattr(trees, name).shape}, expected ({m},)")
    if np.any((trees.side != 0) & (trees.side != 1)):
        raise ValueError(f"TreeExtents.side: tree {int(np.flatnonzero((trees.side != 0) & (trees.side != 1))[0])}"
                         " is neither 0 (left) nor 1 (right)")
    bad = np.flatnonzero(~(trees.end_m > trees.start_m))
    if bad.size:
        raise ValueError(f"TreeExtents: tree {int(bad[0])} ends at {trees.end_m[bad[0]]} m, "
                         f"not after its start {trees.start_m[bad[0]]} m")
    bad = np.flatnonzero(~(trees.volume_m3 >= 0))
    if bad.size:
        raise ValueError(f"TreeExtents.volume_m3: tree {int(bad[0])} has {trees.volume_m3[bad[0]]} m3")
    for s in (0, 1):
        idx = np.flatnonzero(trees.side == s)
        order = idx[np.argsort(trees.start_m[idx])]
        clash = np.flatnonzero(trees.start_m[order][1:] < trees.end_m[order][:-1])
        if clash.size:
            a, b = order[clash[0]], order[clash[0] + 1]
            raise ValueError(f"TreeExtents: trees {int(a)} and {int(b)} on the {SIDES[s]} side overlap "
                             f"({trees.start_m[b]:.3f} m < {trees.end_m[a]:.3f} m): a step's litres "
                             "would belong to both")


def tree_of_step(x_m: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Index into (sorted, non-overlapping) starts/ends of the extent holding each x; -1 for none."""
    i = np.searchsorted(starts, x_m, side="right") - 1
    inside = (i >= 0) & (x_m < ends[np.clip(i, 0, None)])
    return np.where(inside, i, -1)


def doses_per_tree(out: SprayOutput, trees: TreeExtents) -> TreeDoses:
    """Attribute every step's litres, side by side, to the tree its nozzles were at."""
    validate_output(out)
    validate_trees(trees)
    m, sections = trees.side.shape[0], out.litres.shape[2]
    per = np.zeros((m, sections))
    off = np.zeros(2)
    t_center = np.full(m, np.nan)
    for s in (0, 1):
        idx = np.flatnonzero(trees.side == s)
        order = idx[np.argsort(trees.start_m[idx], kind="stable")]
        hit = tree_of_step(out.x_m, trees.start_m[order], trees.end_m[order])
        on = hit >= 0
        np.add.at(per, order[hit[on]], out.litres[on, s, :])
        off[s] = float(out.litres[~on, s, :].sum())
        # the pass's time at each tree's centre: x is monotonic in a forward pass
        centre = 0.5 * (trees.start_m[order] + trees.end_m[order])
        if out.x_m.size:
            reached = centre <= out.x_m.max()
            t_center[order[reached]] = np.interp(centre[reached], np.maximum.accumulate(out.x_m), out.t_s)
    litres = per.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lpm3 = np.where(trees.volume_m3 > 0, litres / trees.volume_m3, np.nan)
    return TreeDoses(per, litres, lpm3, t_center, off, float(out.litres.sum()), trees.volume_m3.copy())
