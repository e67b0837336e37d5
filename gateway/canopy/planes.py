"""The left and right planes (seed II-B): each scan is one column, each row a height cell.

A cell holds the lateral distance of the nearest point that fell in it (inf:
empty), so the plane is at once the image (coloured by distance) and the
canopy surface the volume is measured from.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gateway.canopy.params import CanopyParams
from gateway.canopy.projection import ScanProjector, near_row_cells


@dataclass
class Plane:
    side: str                 # "left" | "right"
    near_m: np.ndarray        # (scans, rows) float32, lateral distance of the nearest point, inf = empty

    @property
    def occupied(self) -> np.ndarray:
        return np.isfinite(self.near_m)

    def counts(self) -> np.ndarray:
        """Occupied cells per column (scan)."""
        return self.occupied.sum(axis=1, dtype=np.int32)

    def section_counts(self) -> np.ndarray:
        """Occupied cells per column in each of the three equal height sections, (scans, 3)."""
        occ = self.occupied
        edges = section_edges(occ.shape[1])
        return np.stack([occ[:, a:b].sum(axis=1, dtype=np.int32) for a, b in zip(edges[:-1], edges[1:])],
                        axis=1)


def section_edges(rows: int) -> np.ndarray:
    """Row indices splitting the plane into three equal horizontal sections."""
    return (np.arange(4) * rows) // 3


def build_planes(ranges: np.ndarray, sin_p: np.ndarray, cos_p: np.ndarray,
                 params: CanopyParams) -> dict[str, Plane]:
    """Both planes of a whole log (scans x beams) in one vectorised pass."""
    ranges = np.atleast_2d(ranges)
    scans, beams = ranges.shape
    rows = params.rows
    idx, row, right, lateral = near_row_cells(ranges, sin_p, cos_p, params)
    cell = (idx // beams).astype(np.int64) * rows + row
    planes = {}
    for side, mask in (("right", right), ("left", ~right)):
        near = np.full(scans * rows, np.inf, np.float32)
        np.minimum.at(near, cell[mask], lateral[mask])   # cells come sorted by scan: fast path
        planes[side] = Plane(side, near.reshape(scans, rows))
    return planes


def fill_column(column_right: np.ndarray, column_left: np.ndarray, ranges: np.ndarray,
                projector: ScanProjector) -> None:
    """One scan into one column of each plane, in place (preallocated columns)."""
    row, right, lateral = projector.cells(ranges)
    column_right.fill(np.inf)
    column_left.fill(np.inf)
    np.minimum.at(column_right, row[right], lateral[right])
    np.minimum.at(column_left, row[~right], lateral[~right])
