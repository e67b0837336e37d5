"""The canopy pipeline: a whole log in bulk (process_log) or scan by scan (StreamingCanopy).

Both run the same functions (planes, boundaries, volume) and give the same
trees for the same scans.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from gateway.canopy.boundaries import BoundaryTracker, detect_segments, split_touching
from gateway.canopy.params import CanopyParams
from gateway.canopy.planes import Plane, build_planes, fill_column
from gateway.canopy.projection import ScanProjector, beam_trig
from gateway.canopy.trees import Tree
from gateway.canopy.volume import canopy_height, section_volumes, trunk_lateral
from gateway.lidar.scan import ScanLog

CHUNK_SCANS = 256    # scans per bulk step: temporaries stay in cache, memory stays bounded


@dataclass
class CanopyResult:
    trees: list[Tree]
    planes: dict[str, Plane]
    distance_m: np.ndarray
    t_s: np.ndarray
    segments: dict[str, list[tuple[int, int]]]

    def side(self, side: str) -> list[Tree]:
        return [t for t in self.trees if t.side == side]


def column_steps(distance_m: np.ndarray) -> np.ndarray:
    """Travel during each scan: backward differences, the first one copied from the second."""
    d = np.asarray(distance_m, float)
    step = np.empty(len(d))
    if len(d) > 1:
        step[1:] = np.diff(d)
        step[0] = step[1]
    elif len(d):
        step[0] = 0.0
    return step


class _TreeMaker:
    """Turns a closed segment into a Tree; remembers trunk centres per side for the fallback."""

    def __init__(self, params: CanopyParams):
        self.p = params
        self.centres: dict[str, list[float]] = {"left": [], "right": []}
        self.count = {"left": 0, "right": 0}

    def make(self, side: str, near: np.ndarray, step: np.ndarray, d_before: float, d_first: float,
             d_last: float, d_after: float, t_before: float, t_first: float, t_last: float,
             t_after: float, kind: str = "tree") -> Tree:
        lateral = trunk_lateral(near, self.p)
        if math.isnan(lateral):
            seen = self.centres[side]
            lateral = float(np.median(seen)) if seen else self.p.row_center_m
        else:
            self.centres[side].append(lateral)
        sections = section_volumes(near, step, lateral, self.p)
        idx = self.count[side]
        self.count[side] += 1
        return Tree(side=side, index=idx,
                    start_m=0.5 * (d_before + d_first), end_m=0.5 * (d_last + d_after),
                    t_start_s=0.5 * (t_before + t_first), t_end_s=0.5 * (t_last + t_after),
                    height_m=canopy_height(near, self.p), volume_m3=float(sum(sections)),
                    section_volumes_m3=sections, lateral_m=lateral, kind=kind)


def _log_distance(log: ScanLog) -> np.ndarray:
    if log.distance_m is not None:
        return np.asarray(log.distance_m, float)
    raise ValueError(f"{log.source or 'log'}: no odometry (distance_m, speed or GNSS) to place trees along the "
                     "track; give the ground speed")


def process_log(log: ScanLog, params: CanopyParams = CanopyParams(),
                progress: Callable[[int], object] | None = None) -> CanopyResult:
    """All trees of a log, vectorised over the whole array (in chunks of CHUNK_SCANS scans)."""
    d = _log_distance(log)
    t = np.asarray(log.t_s, float)
    sin_p, cos_p = beam_trig(log.beams, log.angle_min, log.angle_increment, params)
    parts: dict[str, list[np.ndarray]] = {"left": [], "right": []}
    for a in range(0, len(log), CHUNK_SCANS):
        chunk = build_planes(log.ranges[a:a + CHUNK_SCANS], sin_p, cos_p, params)
        for side in parts:
            parts[side].append(chunk[side].near_m)
        if progress:
            progress(min(CHUNK_SCANS, len(log) - a))
    planes = {s: Plane(s, np.concatenate(v) if v else np.zeros((0, params.rows), np.float32))
              for s, v in parts.items()}
    step = column_steps(d)
    maker = _TreeMaker(params)
    trees: list[Tree] = []
    segments = {}
    K = len(log)
    for side in ("left", "right"):
        near = planes[side].near_m
        segs = [(a + i, a + j, kind) for a, b in detect_segments(planes[side].counts(), d, params)
                for i, j, kind in split_touching(near[a:b + 1], d[a:b + 1], params)]
        segments[side] = [(a, b) for a, b, _ in segs]
        for a, b, kind in segs:
            before, after = max(a - 1, 0), min(b + 1, K - 1)
            tree = maker.make(side, near[a:b + 1], step[a:b + 1], d[before], d[a], d[b], d[after],
                              t[before], t[a], t[b], t[after], kind)
            trees.append(tree)
    trees.sort(key=lambda tr: (tr.start_m, tr.side))
    return CanopyResult(trees, planes, d, t, segments)


class StreamingCanopy:
    """Scan-by-scan pipeline with preallocated rings of plane columns.

    push() returns the trees whose end was just detected; the decision lags
    the canopy end by one scan (the first empty column) or by about W scans
    at a valley between touching canopies. A tree longer than `capacity`
    columns is measured on its last `capacity` columns only.
    """

    def __init__(self, beams: int, angle_min: float, angle_increment: float,
                 params: CanopyParams = CanopyParams(), capacity: int = 4096):
        self.p = params
        self.projector = ScanProjector(*beam_trig(beams, angle_min, angle_increment, params), params)
        self.cap = capacity
        self.cols = {s: np.full((capacity, params.rows), np.inf, np.float32) for s in ("left", "right")}
        self.d = np.zeros(capacity)
        self.t = np.zeros(capacity)
        self.step = np.zeros(capacity)
        self.trackers = {s: BoundaryTracker(params) for s in ("left", "right")}
        self.maker = _TreeMaker(params)
        self.k = -1

    def push(self, t_s: float, ranges: np.ndarray, distance_m: float) -> list[Tree]:
        self.k += 1
        k, i = self.k, self.k % self.cap
        fill_column(self.cols["right"][i], self.cols["left"][i], ranges, self.projector)
        self.d[i], self.t[i] = distance_m, t_s
        if k >= 1:
            self.step[i] = distance_m - self.d[(k - 1) % self.cap]
            if k == 1:
                self.step[0] = self.step[i]
        out = []
        for side in ("left", "right"):
            n = int(np.isfinite(self.cols[side][i]).sum())
            for a, b in self.trackers[side].push(n, distance_m):
                out += self._trees(side, a, b)
        return out

    def flush(self) -> list[Tree]:
        out = []
        for side in ("left", "right"):
            for a, b in self.trackers[side].flush():
                out += self._trees(side, a, b)
        return out

    def _trees(self, side: str, a: int, b: int) -> list[Tree]:
        a = max(a, b - self.cap + 2)   # keep the column before the start in the ring
        idx = np.arange(a, b + 1) % self.cap
        out = []
        for i, j, kind in split_touching(self.cols[side][idx], self.d[idx], self.p):
            out.append(self._tree(side, a + i, a + j, kind))
        return out

    def _tree(self, side: str, a: int, b: int, kind: str) -> Tree:
        idx = np.arange(a, b + 1) % self.cap
        before = (a - 1) % self.cap if a > 0 else idx[0]
        after = (b + 1) % self.cap if b < self.k else idx[-1]
        return self.maker.make(side, self.cols[side][idx], self.step[idx], self.d[before], self.d[idx[0]],
                               self.d[idx[-1]], self.d[after], self.t[before], self.t[idx[0]],
                               self.t[idx[-1]], self.t[after], kind)
