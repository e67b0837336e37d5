"""The survey report laid out as the seed's Table 1, as Markdown and as JSON.

Units at this edge: m, m3, l and l/ha. The report holds its inputs too, so each figure
can be recomputed from the equations it names.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

from gateway.savings import (DEFAULT_K_L_PER_M3, DEFAULT_ROW_SPACING_M, DEFAULT_ROW_WIDTH_M,
                             SideSavings, side_savings)

SIDES = ("right", "left")


@dataclass(frozen=True)
class FieldFacts:
    """What the grower knows of the block (Table 1 'Field Facts'); None when not known."""

    planted_trees: dict | None = None          # {"right": 45, "left": 45}
    tree_spacing_m: float | None = 2.0
    row_spacing_m: float = DEFAULT_ROW_SPACING_M
    typical_rate_l_per_ha: float | None = 700.0


@dataclass(frozen=True)
class SurveyReport:
    facts: FieldFacts
    displacement_m: float
    k_l_per_m3: float
    row_width_m: float
    sides: dict[str, SideSavings]    # side -> its figures
    trees_unplaced: int = 0
    notes: tuple[str, ...] = ()
    extra: dict = field(default_factory=dict)   # e.g. GNSS statistics, input paths

    @property
    def empty(self) -> bool:
        return all(s.tree_count + s.hedge_count == 0 for s in self.sides.values())


def build_report(trees: Sequence, displacement_m: float, facts: FieldFacts = FieldFacts(),
                 k: float = DEFAULT_K_L_PER_M3, row_width_m: float = DEFAULT_ROW_WIDTH_M,
                 row_height_m: float | None = None, trees_unplaced: int = 0,
                 extra: dict | None = None) -> SurveyReport:
    """Table 1 from the detected trees (gateway.canopy.trees.Tree) and the displacement D."""
    sides = {}
    for side in SIDES:
        ts = [t for t in trees if t.side == side]
        sides[side] = side_savings(
            [t.height_m for t in ts], [t.volume_m3 for t in ts], [t.start_m for t in ts],
            [t.end_m for t in ts], [t.center_m for t in ts], displacement_m, k=k,
            row_width_m=row_width_m, row_spacing_m=facts.row_spacing_m, row_height_m=row_height_m,
            kinds=[t.kind for t in ts])
    notes = []
    if not trees:
        notes.append("Empty run: no trees were detected, so there is nothing to save against the TRV.")
    if displacement_m <= 0:
        notes.append("No displacement: the run has no usable GNSS track, so no l/ha figures.")
    if trees_unplaced:
        notes.append(f"{trees_unplaced} tree(s) fell in GNSS gaps and are not on the map.")
    return SurveyReport(facts, displacement_m, k, row_width_m, sides, trees_unplaced, tuple(notes),
                        dict(extra or {}))


def report_to_json(r: SurveyReport) -> dict:
    return {
        "title": "Spray liquid by Tree Row Volume and by the LiDAR algorithm (seed Table 1)",
        "empty": r.empty,
        "field_facts": {**asdict(r.facts), "total_displacement_m": r.displacement_m},
        "inputs": {"k_l_per_m3": r.k_l_per_m3, "row_width_m": r.row_width_m,
                   "row_spacing_m": r.facts.row_spacing_m},
        "sides": {side: {**asdict(s), "notes": list(s.notes)} for side, s in r.sides.items()},
        "trees_unplaced": r.trees_unplaced,
        "notes": list(r.notes),
        **({"extra": r.extra} if r.extra else {}),
    }


def _f(v: float | None, digits: int = 2) -> str:
    if v is None:
        return "n/a"
    return f"{v:.{digits}f}" if digits else f"{v:.0f}"


def report_to_markdown(r: SurveyReport) -> str:
    R, L = r.sides["right"], r.sides["left"]
    planted = r.facts.planted_trees or {}

    def row(group: str, label: str, get: Callable[[SideSavings], float | None], digits: int = 2) -> str:
        return f"| {group} | {label} | {_f(get(R), digits)} | {_f(get(L), digits)} |"

    def fact(v: float | None) -> Callable[[SideSavings], float | None]:  # a field fact: the same on both sides
        return lambda s: v

    lines = [
        "# Survey report: spray liquid by TRV and by the LiDAR algorithm",
        "",
    ]
    if r.empty:
        lines += ["**Empty run: no trees were detected.** Litres per hectare and savings are n/a; "
                  "nothing was divided by zero.", ""]
    lines += [
        "| Methodology | Parameters | Right | Left |",
        "| --- | --- | ---: | ---: |",
        f"| Field Facts | Planted Trees | {planted.get('right', 'n/a')} | {planted.get('left', 'n/a')} |",
        row("", "Tree Step Spacing (m)", fact(r.facts.tree_spacing_m)),
        row("", "Distance between Rows (m)", fact(r.facts.row_spacing_m)),
        row("", "Total Displacement (m)", fact(r.displacement_m)),
        row("", "Typical Spraying Volume (l/ha)", fact(r.facts.typical_rate_l_per_ha), 0),
        row("Tree Row Volume (TRV)", "Total Row Volume (m3)", lambda s: s.row_volume_m3),
        row("", "Spray Liquid ON (l) (equation 7)", lambda s: s.on_l),
        row("", "Spray Liquid ON (l/ha) (equation 10)", lambda s: s.on_l_per_ha, 0),
        row("Perception algorithm", "Tree Count", lambda s: s.tree_count, 0),
        *([row("", "Hedge Segments", lambda s: s.hedge_count, 0), row("", "Hedge Length (m)", lambda s: s.hedge_length_m)]
          if R.hedge_count or L.hedge_count else []),
        row("", "Tree Average Spacing (m)", lambda s: s.mean_spacing_m),
        row("", "Tree Average Height (m)", lambda s: s.mean_height_m),
        row("Algorithm ON/OFF", "Displacement with Tree (m)", lambda s: s.displacement_with_trees_m),
        row("", "Spray Liquid ON/OFF (l) (equation 8)", lambda s: s.on_off_l),
        row("", "Spray Liquid ON/OFF (l/ha) (equation 10)", lambda s: s.on_off_l_per_ha, 0),
        row("", "Saving with ON/OFF (%)", lambda s: s.saving_on_off_pct),
        row("Algorithm with tree canopy volume", "Total Tree Row Canopy Volume (m3)", lambda s: s.tree_volume_m3),
        row("", "Spray Liquid Tree Volume (l) (equation 9)", lambda s: s.tree_volume_l),
        row("", "Spray Liquid Tree Volume (l/ha) (equation 10)", lambda s: s.tree_volume_l_per_ha, 0),
        row("", "Saving with Tree Volume (%)", lambda s: s.saving_tree_volume_pct),
        "",
        f"Inputs: k = {r.k_l_per_m3:g} l/m3, row width RW = {r.row_width_m:g} m, covered area per side "
        f"CA = D x {r.facts.row_spacing_m:g}/2 = {R.covered_area_m2:.1f} m2; RH is each side's mean tree height.",
    ]
    notes = list(r.notes) + [f"{side}: {n}" for side, s in r.sides.items() for n in s.notes]
    if notes:
        lines += ["", "Notes:", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"
