"""Seed 001's field trial on water-sensitive papers: cards at 3 x 3 places on each tree
(rows upper / middle / lower, columns A, B, C with A where the sprayer reaches first),
wetted by what the nozzles really sprayed when the sprayer program in the soft PLC drove the
plant past the trees at each speed (sim_plc.wsp.deposits), and rendered as scans.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

import numpy as np

from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.course import orchard_row
from sim_plc.plant.params import PlantParams
from sim_plc.wsp.card import Card, Spectrum, render_card
from sim_plc.wsp.deposits import COLUMNS, ROWS, deposits_l_per_m2, spots_on

TREE_SD = 0.15                  # tree-to-tree spread of the deposit (canopy density, log scale)
TRIAL_SIDE = "right"            # the cards hang on the right row


@dataclass(frozen=True)
class Placement:
    tree: int
    row: str
    column: str
    speed_kmh: float
    replicate: int

    @property
    def position(self) -> str:
        return f"{self.column}{ROWS.index(self.row) + 1}"


def wet_card(litres_per_m2: float, rng: np.random.Generator, spectrum: Spectrum = Spectrum(),
             width_mm: float = 26.0, height_mm: float = 76.0, dpi: float = 600.0) -> Card:
    """Droplets carrying `litres_per_m2` onto a card (and its rim, so edge stains are cut)."""
    spectrum.validate()
    sample = spectrum.draw(rng, 20000)
    mean_v = float(np.mean(math.pi / 6.0 * sample ** 3))
    rim = 1.0
    area_m2 = (width_mm + 2 * rim) * (height_mm + 2 * rim) * 1e-6
    n = rng.poisson(litres_per_m2 * 1e-3 * area_m2 / mean_v)
    return render_card(spectrum.draw(rng, n), rng, width_mm=width_mm, height_mm=height_mm, dpi=dpi)


def spray_trees(speed_kmh: float, trees: int, seed: int, params: PlantParams = PlantParams(),
                compensate: bool = False) -> dict[tuple[int, str, str], float]:
    """Litres per m2 on each card, (tree, row, column) -> l/m2, of one pass at `speed_kmh` past a
    row of `trees` trees, the soft PLC's sprayer program in sensor mode following the optical
    sensors (compensation off, as in the seed's field trial, unless asked)."""
    if trees < 1:
        raise ValueError(f"spray_trees trees = {trees}: must be >= 1")
    params = replace(params, speed_mps=speed_kmh / 3.6)
    rng = random.Random(f"wsp-trial-{seed}-{speed_kmh:g}")
    course = orchard_row(rng, trees=trees, missing=0.0)
    rig = LabRig(load_plc(), params, rng=rng)
    delays = dict(open_s=params.nominal_start_delay_s(), close_s=params.nominal_stop_delay_s()) if compensate else {}
    rig.configure(mode="sensor", compensate=compensate, **delays)
    rig.select_source("optical")
    rig.settle(2.0, rng)
    trace = rig.run_pass(course, rng)
    canopies = [tg for tg in course.targets if tg.side == TRIAL_SIDE]
    spots = [(k + 1, s) for k, tg in enumerate(canopies) for s in spots_on(tg)]
    litres = deposits_l_per_m2(trace.t, trace.x, trace.spray, params, [s for _, s in spots])
    return {(tree, s.row, s.column): float(v) for (tree, s), v in zip(spots, litres)}


def trial_layout(speeds_kmh: tuple[float, ...] = (3.0, 5.0, 6.0), trees: int = 4) -> list[Placement]:
    """Each speed on its own `trees` trees (the replicates), nine cards per tree."""
    out = []
    for s in speeds_kmh:
        for t in range(trees):
            for r in ROWS:
                for c in COLUMNS:
                    out.append(Placement(t + 1, r, c, s, t + 1))
    return out


def tree_factors(layout: list[Placement], rng: np.random.Generator) -> dict[tuple[float, int], float]:
    keys = sorted({(p.speed_kmh, p.tree) for p in layout})
    return {k: float(rng.lognormal(0.0, TREE_SD)) for k in keys}


def trial_deposits(layout: list[Placement], seed: int, rng: np.random.Generator,
                   params: PlantParams = PlantParams()) -> dict[Placement, float]:
    """Litres per m2 on every card of `layout`: one closed-loop pass per speed past its trees,
    times a tree-to-tree spread of canopy density."""
    factors = tree_factors(layout, rng)
    out = {}
    for speed in sorted({p.speed_kmh for p in layout}):
        here = [p for p in layout if p.speed_kmh == speed]
        litres = spray_trees(speed, max(p.tree for p in here), seed, params)
        for p in here:
            out[p] = litres[(p.tree, p.row, p.column)] * factors[(p.speed_kmh, p.tree)]
    return out
