"""A survey's figures in a few lines of text, as `sprayer survey` and the demo print them."""
from __future__ import annotations

from gateway.survey.config import SurveyResult


def _fmt(v: float | None, digits: int = 0) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def summary_lines(result: SurveyResult) -> list[str]:
    """Per side (one alley) or per row and block: trees, litres per hectare and what was saved."""
    doc = result.report
    if result.block:
        b = doc["block"]
        lines = [f"{name}: {r['tree_count']} trees ({r['both_faces']} from both sides), tree volume "
                 f"{_fmt(r['tree_volume_l_per_ha'])} l/ha ({_fmt(r['saving_tree_volume_pct'], 1)} % saved vs TRV)"
                 for name, r in doc["rows"].items()]
        return lines + [f"block: {len(doc['passes'])} passes, {b['tree_count']} trees, ON/OFF "
                        f"{_fmt(b['saving_on_off_pct'], 1)} % and tree volume {_fmt(b['saving_tree_volume_pct'], 1)} "
                        "% saved vs TRV"]
    lines = []
    for side in ("right", "left"):
        s = doc["sides"][side]
        lines.append(f"{side}: {s['tree_count']} trees, ON {_fmt(s['on_l_per_ha'])} l/ha, ON/OFF "
                     f"{_fmt(s['on_off_l_per_ha'])} l/ha ({_fmt(s['saving_on_off_pct'], 1)} % saved), tree volume "
                     f"{_fmt(s['tree_volume_l_per_ha'])} l/ha ({_fmt(s['saving_tree_volume_pct'], 1)} % saved)")
    if doc["empty"]:
        lines.append("survey: empty run, no trees detected (the report says so)")
    if doc["trees_unplaced"]:
        lines.append(f"survey: {doc['trees_unplaced']} tree(s) in GNSS gaps are not on the map")
    return lines
