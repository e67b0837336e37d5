"""The demo's water-sensitive papers: cards on the first trees of the right row, wetted by what
each pass's nozzles sprayed (sim_plc.wsp.deposits on the plant's spray per step), scanned, and
measured by the analyser (gateway.wsp), so saving liquid is shown next to what it does to the
coverage."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gateway.wsp.cards import analyze_image
from gateway.wsp.image_io import ScanImage, write_png
from gateway.wsp.outputs import contact_sheet
from sim_plc.plant.course import Course
from sim_plc.plant.params import PlantParams
from sim_plc.wsp.deposits import ROWS, deposits_l_per_m2, spots_on
from sim_plc.wsp.field import wet_card
from sim_plc.wsp.scan import SCANNER, compose, write_image

POSITIONS = ("A2", "B1", "B2", "B3", "C2")   # column + row (1 upper): the leading edge, the column, the tail
TREES = 2
CARD_DPI = 300.0                             # enough for coverage; keeps the demo quick


def _position(spot) -> str:
    return f"{spot.column}{ROWS.index(spot.row) + 1}"


def pass_cards(passes, course: Course, params: PlantParams, out: Path, seed: int = 3, progress=print) -> dict:
    """`passes`: the demo's PassResults (label, litres, t, x, spray). Writes cards_<pass>.png (the
    scan), cards.png (every card, a row per pass) and returns the coverage table's data."""
    canopies = [tg for tg in course.targets if tg.side == "right"][:TREES]
    spots = [(k + 1, s) for k, tg in enumerate(canopies) for s in spots_on(tg) if _position(s) in POSITIONS]
    if not spots:
        raise ValueError("pass_cards: no tree on the right row to hang cards on")
    conv = passes[0].litres
    table, items = [], []
    for res in passes:
        litres = deposits_l_per_m2(res.t, res.x, res.spray, params, [s for _, s in spots])
        rng = np.random.default_rng(seed)
        cards = [wet_card(v, rng, dpi=CARD_DPI) for v in litres]
        img, truth = compose(cards, rng, SCANNER)
        slug = res.label.replace(",", "").replace(" ", "_")
        path = out / f"cards_{slug}.png"
        write_image(path, img, truth.dpi)
        found = analyze_image(ScanImage(path, img, truth.dpi))
        if len(found) != len(spots) or any(o.result is None for o in found):
            raise RuntimeError(f"pass_cards: the analyser did not measure every card of {path}: "
                               f"{[o.error for o in found if o.error]}")
        cover: dict[str, list[float]] = {p: [] for p in POSITIONS}
        for (tree, s), o, v in zip(spots, found, litres):
            cover[_position(s)].append(o.result.coverage_pct)
            items.append((f"{res.label} T{tree} {_position(s)}", o.card_rgb, f"{o.result.coverage_pct:.1f} %"))
        all_cov = [c for v in cover.values() for c in v]
        table.append({"pass": res.label, "litres": round(res.litres, 2),
                      "saving_pct": round(100.0 * (1.0 - res.litres / conv), 1) if conv > 0 else None,
                      "coverage_pct": {p: round(float(np.mean(v)), 1) for p, v in cover.items()},
                      "mean_coverage_pct": round(float(np.mean(all_cov)), 1),
                      "litres_per_m2": round(float(np.mean(litres)), 4)})
        progress(f"    cards, {res.label:16s} mean coverage {table[-1]['mean_coverage_pct']:5.1f} %")
    write_png(out / "cards.png", contact_sheet(items, thumb_h=300, per_row=len(spots)))
    return {"positions": list(POSITIONS), "trees": len(canopies), "dpi": CARD_DPI, "passes": table}


def cards_markdown(cards: dict) -> str:
    pos = cards["positions"]
    lines = [f"Water-sensitive papers on the first {cards['trees']} trees of the right row (coverage %, "
             f"measured on the scanned cards; position = column A-C from the leading edge, row 1 upper):", "",
             "| pass | litres | saving | " + " | ".join(pos) + " | mean |",
             "| --- | --- | --- | " + " | ".join("---" for _ in pos) + " | --- |"]
    for r in cards["passes"]:
        saving = "" if r["saving_pct"] is None else f"{r['saving_pct']:.1f} %"
        lines.append(f"| {r['pass']} | {r['litres']:.2f} | {saving} | "
                     + " | ".join(f"{r['coverage_pct'][p]:.1f}" for p in pos) + f" | {r['mean_coverage_pct']:.1f} |")
    return "\n".join(lines) + "\n"
