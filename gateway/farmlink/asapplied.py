"""A pass's per-tree doses (gateway.asapplied.pertree) as the asapplied message's trees (pure)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from gateway.asapplied.pertree import SIDES, TreeDoses
from gateway.farmlink.messages import AppliedTree


def applied_trees(names: Sequence[str], side: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray,
                  doses: TreeDoses) -> list[AppliedTree]:
    """side 0 left / 1 right, as TreeExtents; one entry per tree of the doses, in their order."""
    n = doses.litres.shape[0]
    for what, arr in (("names", names), ("side", side), ("lat_deg", lat_deg), ("lon_deg", lon_deg)):
        if len(arr) != n:
            raise ValueError(f"applied_trees: {len(arr)} {what} for {n} trees")
    out = []
    for i in range(n):
        lpm3 = float(doses.l_per_m3[i])
        out.append(AppliedTree(str(names[i]), SIDES[int(side[i])], float(lat_deg[i]), float(lon_deg[i]),
                               float(doses.volume_m3[i]), float(doses.litres[i]),
                               lpm3 if math.isfinite(lpm3) else None))
    return out
