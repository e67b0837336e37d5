"""What the sprayer drives past: papers on ropes (lab) or an orchard row (field).

A target occupies [x_start, x_end) along the path (m, measured at the point the
nozzles and sensors travel along), a vertical band [z_low, z_high] (m) and lies
`lateral_m` from the sensor on the `side` ("left" or "right"); a canopy reaches
`depth_m` from its near face to the row centre, so its volume on this side is
length x (z_high - z_low) x depth_m.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

from sim_plc.plant.params import ParamError

SIDES = ("left", "right")


@dataclass(frozen=True)
class Target:
    x_start: float     # leading edge along travel (m)
    length: float      # extent along travel (m)
    z_low: float       # bottom (m above ground)
    z_high: float      # top (m above ground)
    lateral_m: float   # distance from the optical sensor (m)
    side: str = "left"
    depth_m: float = 0.7  # canopy depth behind the near face, to the row centre (m)

    @property
    def x_end(self) -> float:
        return self.x_start + self.length


@dataclass(frozen=True)
class Course:
    targets: tuple[Target, ...]
    length_m: float    # nozzle travel from start (x = 0) to the end of the run (m)


def validate_course(course: Course, speed_mps: float, tick_s: float, *, where: str = "course") -> None:
    """Refuse targets the PLC cannot resolve or that overlap on one side."""
    step = speed_mps * tick_s
    last_end = {s: float("-inf") for s in SIDES}
    for i, t in enumerate(course.targets):
        name = f"{where}.targets[{i}]"
        if t.side not in SIDES:
            raise ParamError(f"{name}.side = {t.side!r}: must be 'left' or 'right'")
        if t.length <= step:
            raise ParamError(f"{name}.length = {t.length} m: not longer than one scan's travel "
                             f"({step:.4f} m at {speed_mps:.3f} m/s and a {tick_s * 1000:g} ms scan)")
        if t.z_high <= t.z_low:
            raise ParamError(f"{name}.z_high = {t.z_high} m: must be above z_low = {t.z_low} m")
        if not t.depth_m > 0:
            raise ParamError(f"{name}.depth_m = {t.depth_m} m: must be > 0")
        if t.lateral_m <= 0:
            raise ParamError(f"{name}.lateral_m = {t.lateral_m} m: must be > 0")
        if t.x_start < last_end[t.side]:
            raise ParamError(f"{name}.x_start = {t.x_start} m: overlaps the previous target on the "
                             f"{t.side} side (ends at {last_end[t.side]} m); targets must be sorted")
        last_end[t.side] = t.x_end
    if course.targets and course.length_m <= max(t.x_end for t in course.targets):
        raise ParamError(f"{where}.length_m = {course.length_m} m: the run ends before the last target")


# Seed 001 2.4: 600 x 300 mm papers on ropes 2 m above the ground, spacings 0.5 to 2 m.
PAPER_LENGTH_M = 0.6
PAPER_HEIGHT_M = 0.3
PAPER_CENTRE_M = 2.0
PAPER_GAPS_M = (0.5, 1.0, 1.5, 2.0)


def paper_course(gaps_m: tuple[float, ...] = PAPER_GAPS_M, *, run_in_m: float = 1.0,
                 run_out_m: float = 0.3, lateral_m: float = 1.5,
                 sides: tuple[str, ...] = SIDES) -> Course:
    """Papers separated by `gaps_m` (edge to edge along the path), after a run-in,
    ending with a short run-out (the rig drives on until the spray has stopped).

    The papers take the sides in turn (left, right, left, ...): the spacing along the
    path is the seed's, while on each side consecutive papers are far enough apart
    (>= 2 m) that every spray can be told apart, although at 6 km/h the stop lag is
    longer than the 0.5 m gap."""
    if run_in_m < 0:
        raise ParamError(f"paper_course run_in_m = {run_in_m}: must be >= 0")
    if run_out_m <= 0:
        raise ParamError(f"paper_course run_out_m = {run_out_m}: must be > 0")
    if not sides:
        raise ParamError("paper_course sides: need at least one side")
    for i, g in enumerate(gaps_m):
        if g <= 0:
            raise ParamError(f"paper_course gaps_m[{i}] = {g} m: must be > 0")
    x = run_in_m
    targets = []
    for k, gap in enumerate((0.0,) + tuple(gaps_m)):
        x += gap
        targets.append(Target(x, PAPER_LENGTH_M, PAPER_CENTRE_M - PAPER_HEIGHT_M / 2,
                              PAPER_CENTRE_M + PAPER_HEIGHT_M / 2, lateral_m, sides[k % len(sides)]))
        x += PAPER_LENGTH_M
    return Course(tuple(targets), x + run_out_m)


def orchard_row(rng: random.Random, *, trees: int = 10, spacing_m: float = 4.0,
                canopy_m: float = 2.4, canopy_sd_m: float = 0.3, missing: float = 0.1,
                height_m: float = 2.9, height_sd_m: float = 0.3, trunk_m: float = 0.6,
                lateral_m: float = 1.6, run_in_m: float = 2.0, run_out_m: float = 2.0) -> Course:
    """Trees on both sides of the alley, with gaps between canopies and missing trees.

    Each position holds a tree with probability 1 - `missing`; its canopy width and
    height vary (normal, clipped to physical values). Both rows use the same planting
    positions, as in an orchard block."""
    if trees < 1:
        raise ParamError(f"orchard_row trees = {trees}: must be >= 1")
    if not 0 <= missing < 1:
        raise ParamError(f"orchard_row missing = {missing}: must be in [0, 1)")
    if canopy_m <= 0 or canopy_m >= spacing_m:
        raise ParamError(f"orchard_row canopy_m = {canopy_m} m: must be in (0, spacing_m = {spacing_m})")
    targets = []
    for k in range(trees):
        centre = run_in_m + spacing_m * (k + 0.5)
        for side in SIDES:
            if rng.random() < missing:
                continue
            width = min(max(rng.gauss(canopy_m, canopy_sd_m), 0.5), spacing_m - 0.2)
            top = max(rng.gauss(height_m, height_sd_m), trunk_m + 0.5)
            # the canopy's depth grows with its width (no draw of its own: the rows stay as they were)
            targets.append(Target(centre - width / 2, width, trunk_m, top, lateral_m, side, 0.3 * width))
    targets.sort(key=lambda t: (t.x_start, t.side))
    return Course(tuple(targets), run_in_m + spacing_m * trees + run_out_m)
