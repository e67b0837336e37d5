"""Whole-block surveys: one log driving every alley, split into passes, both faces of a tree fused.

A pass is a stretch of the smoothed track whose heading holds within max_turn_deg over
+-turn_window_m of travel for at least min_pass_m; what lies between passes is a headland
turn, and its scans are no trees. Each tree row is seen from the alleys on both its sides,
one face per pass (seed 000 measures the depth from the canopy surface to the tree's
centre plane and doubles it for the unseen side). Detections of different passes within
fuse_radius_m of each other on the map are one tree: its position the mean, its height
the highest seen, its volume the sum of its faces (each face half of what its pass
measured; a tree seen from one side only keeps the seed's doubling), with the number of
passes that saw it. Trees are then grouped into rows across the rows' direction.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from gateway.geo.georef import PlacedTree
from gateway.geo.track import Track
from gateway.geo.utm import UtmFrame

DEFAULT_MIN_PASS_M = 10.0
DEFAULT_MAX_TURN_DEG = 6.0
DEFAULT_TURN_WINDOW_M = 1.0
DEFAULT_FUSE_RADIUS_M = 0.8      # well under a tree spacing, well over the GNSS + trunk error of RTK / DGPS
ROW_GAP_M = 1.0                  # trees further apart than this across the rows are in different rows


@dataclass(frozen=True)
class Pass:
    index: int
    t0_s: float
    t1_s: float
    length_m: float
    grid_heading_deg: float      # mean direction of travel


def _unwrap_deg(h: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(h)))


def split_passes(track: Track, min_pass_m: float = DEFAULT_MIN_PASS_M, max_turn_deg: float = DEFAULT_MAX_TURN_DEG,
                 turn_window_m: float = DEFAULT_TURN_WINDOW_M) -> list[Pass]:
    """The straight passes of a track, in time order."""
    if len(track) < 3:
        return []
    d = track.distance_m
    course = _unwrap_deg(track.course_grid_deg)
    ahead = np.interp(d + turn_window_m, d, course)
    behind = np.interp(d - turn_window_m, d, course)
    moving = track.speed_mps > 0.1
    straight = (np.abs(ahead - behind) <= max_turn_deg) & moving
    edges = np.diff(np.concatenate([[0], straight.view(np.int8), [0]]))
    out: list[Pass] = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1):
        length = float(d[b] - d[a])
        if length >= min_pass_m:
            h = np.radians(track.course_grid_deg[a:b + 1])
            mean = float(np.degrees(np.arctan2(np.sin(h).mean(), np.cos(h).mean())) % 360.0)
            out.append(Pass(len(out), float(track.t_s[a]), float(track.t_s[b]), length, mean))
    return out


@dataclass(frozen=True)
class BlockTree:
    """One tree of the block, fused from the passes that saw it (duck-types a Tree for the maps)."""

    index: int                   # along its row
    row: int
    east_m: float
    north_m: float
    height_m: float
    volume_m3: float             # both faces
    section_volumes_m3: tuple[float, ...]   # bottom, middle, top (m3), both faces
    length_m: float
    face_volumes_m3: tuple[float, ...]   # per face seen (m3), the measured half of the canopy
    passes: tuple[int, ...]      # the passes that saw it
    t_center_s: float            # of its first sighting
    start_m: float = 0.0         # along its row, from the row's first tree centre
    end_m: float = 0.0
    lateral_m: float = 0.0
    members: tuple = field(default=(), repr=False, compare=False)

    @property
    def side(self) -> str:
        return "both faces" if len(self.face_volumes_m3) >= 2 else "one face"

    @property
    def center_m(self) -> float:
        return 0.5 * (self.start_m + self.end_m)


def _face(p: PlacedTree, across_e: float, across_n: float) -> int:
    """+1 if the sensor saw the tree from the +across side, else -1."""
    assert p.heading_deg is not None        # only placed trees are fused
    h = np.radians(p.heading_deg + (90.0 if p.tree.side == "right" else -90.0))   # sensor -> tree
    return 1 if -(np.sin(h) * across_e + np.cos(h) * across_n) > 0 else -1


def fuse_passes(per_pass: Sequence[Sequence[PlacedTree]], row_heading_deg: float,
                fuse_radius_m: float = DEFAULT_FUSE_RADIUS_M) -> list[BlockTree]:
    """One tree per physical tree from the placed detections of every pass."""
    dets = [(k, p) for k, placed in enumerate(per_pass) for p in placed if p.placed]
    if not dets:
        return []
    e = np.array([p.east_m for _, p in dets])
    n = np.array([p.north_m for _, p in dets])
    parent = list(range(len(dets)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    # neighbours through a grid of fuse_radius cells: linear in the number of trees
    cells: dict[tuple[int, int], list[int]] = {}
    for i in range(len(dets)):
        cells.setdefault((int(e[i] // fuse_radius_m), int(n[i] // fuse_radius_m)), []).append(i)
    for (cx, cy), members in cells.items():
        near = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in cells.get((cx + dx, cy + dy), [])]
        for i in members:
            for j in near:
                if j > i and dets[i][0] != dets[j][0] and np.hypot(e[i] - e[j], n[i] - n[j]) <= fuse_radius_m:
                    parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(dets)):
        groups.setdefault(root(i), []).append(i)
    b = np.radians(row_heading_deg)
    across_e, across_n = np.cos(b), -np.sin(b)
    fused = []
    for members in groups.values():
        ps = [dets[i][1] for i in members]
        faces: dict[int, list[PlacedTree]] = {}
        for p in ps:
            faces.setdefault(_face(p, across_e, across_n), []).append(p)
        # each face: the half its passes measured (several logs of one face are averaged)
        face_v = tuple(float(np.mean([p.tree.volume_m3 for p in f])) / 2.0 for f in faces.values())
        face_s = [np.mean([p.tree.section_volumes_m3 for p in f], axis=0) / 2.0 for f in faces.values()]
        both = len(faces) >= 2
        sections = np.sum(face_s, axis=0) * (1.0 if both else 2.0)
        fused.append(BlockTree(
            index=0, row=0, east_m=float(np.mean(np.array([p.east_m for p in ps]))),
            north_m=float(np.mean(np.array([p.north_m for p in ps]))),
            height_m=float(max(p.tree.height_m for p in ps)), volume_m3=float(sum(face_v)) * (1.0 if both else 2.0),
            section_volumes_m3=tuple(float(v) for v in sections),
            length_m=float(np.mean([p.tree.length_m for p in ps])), face_volumes_m3=face_v,
            passes=tuple(sorted({dets[i][0] for i in members})), t_center_s=float(min(p.tree.t_center_s for p in ps)),
            members=tuple(ps)))
    return assign_rows(fused, row_heading_deg)


def assign_rows(trees: Sequence[BlockTree], row_heading_deg: float, row_gap_m: float = ROW_GAP_M) -> list[BlockTree]:
    """Rows by the trees' position across the rows, numbered from the -across side; trees by position along."""
    if not trees:
        return []
    b = np.radians(row_heading_deg)
    e = np.array([t.east_m for t in trees])
    n = np.array([t.north_m for t in trees])
    across = e * np.cos(b) - n * np.sin(b)
    along = e * np.sin(b) + n * np.cos(b)
    order = np.argsort(across)
    row_of = np.zeros(len(trees), int)
    row_of[order] = np.concatenate([[0], np.cumsum(np.diff(across[order]) > row_gap_m)])
    out = []
    for r in range(int(row_of.max()) + 1):
        ids = np.flatnonzero(row_of == r)
        ids = ids[np.argsort(along[ids])]
        a0 = along[ids[0]]
        for k, i in enumerate(ids):
            t = trees[int(i)]
            c = float(along[i] - a0)
            out.append(BlockTree(k, r, t.east_m, t.north_m, t.height_m, t.volume_m3, t.section_volumes_m3,
                                 t.length_m, t.face_volumes_m3, t.passes, t.t_center_s, c - t.length_m / 2.0,
                                 c + t.length_m / 2.0, float(across[i]), t.members))
    return out


def block_placed(trees: Sequence[BlockTree], frame: UtmFrame) -> list[PlacedTree]:
    """The fused trees as PlacedTree records for the maps (gateway.geo.maps)."""
    if not trees:
        return []
    lat, lon = frame.inverse([t.east_m for t in trees], [t.north_m for t in trees])
    return [PlacedTree(t, True, t.east_m, t.north_m, float(la), float(lo), None,
                       f"row {t.row}, {len(t.passes)} pass(es)") for t, la, lo in zip(trees, np.atleast_1d(lat),
                                                                                      np.atleast_1d(lon))]
