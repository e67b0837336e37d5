"""What `sprayer wsp analyze` writes: cards.csv, cards.json, a PNG per card with its stains
outlined, and a contact sheet of every card."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np

from gateway.wsp.cards import CardOutcome
from gateway.wsp.image_io import write_png

CSV_FIELDS = ("card", "file", "width_mm", "height_mm", "scale_from", "coverage_pct", "stain_count",
              "stains_per_cm2", "regions", "merged_pct", "dv01_um", "dv05_um", "dv09_um", "relative_span",
              "reliable", "note", "error")
SINGLE_BGR = (0, 160, 0)     # outline of a single stain
MERGED_BGR = (0, 0, 230)     # outline of stains run together


def row(o: CardOutcome, file: str) -> dict:
    r = o.result
    if r is None:
        return {"card": o.name, "file": file, "error": o.error}
    um = lambda m: round(m * 1e6, 1) if math.isfinite(m) else None  # noqa: E731
    return {"card": o.name, "file": file, "width_mm": round(r.width_mm, 2), "height_mm": round(r.height_mm, 2),
            "scale_from": o.scale_from, "coverage_pct": round(r.coverage_pct, 3), "stain_count": r.stain_count,
            "stains_per_cm2": round(r.stains_per_cm2, 2), "regions": r.regions,
            "merged_pct": round(r.merged_pct, 1), "dv01_um": um(r.dv01_m), "dv05_um": um(r.dv05_m),
            "dv09_um": um(r.dv09_m),
            "relative_span": round(r.relative_span, 3) if math.isfinite(r.relative_span) else None,
            "reliable": r.reliable, "note": r.note, "error": ""}


def write_tables(rows: list[dict], details: list[dict], out: Path) -> None:
    with open(out / "cards.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in CSV_FIELDS})
    (out / "cards.json").write_text(json.dumps(details, indent=1))


def outlined(o: CardOutcome) -> np.ndarray:
    """The card with single stains outlined green and merged regions red (RGB)."""
    # a card that was read (result not None) has all of these
    assert o.card_rgb is not None and o.single is not None and o.labels is not None and o.stain_mask is not None
    bgr = np.ascontiguousarray(o.card_rgb[..., ::-1])
    merged_ids = np.nonzero(~o.single)[0] + 1
    merged = np.isin(o.labels, merged_ids) & o.stain_mask
    single = o.stain_mask & ~merged
    for m, colour in ((single, SINGLE_BGR), (merged, MERGED_BGR)):
        cnts, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(bgr, cnts, -1, colour, 1)
    return bgr[..., ::-1].copy()


def contact_sheet(items: list[tuple[str, np.ndarray | None, str]], thumb_h: int = 420, per_row: int = 8
                  ) -> np.ndarray:
    """Cards side by side in rows of `per_row`, each with its name and coverage (or its error) beneath."""
    cols = min(per_row, max(1, len(items)))
    rows = math.ceil(len(items) / cols)
    tw = int(thumb_h * 0.45)
    cell_w, cell_h = tw + 20, thumb_h + 60
    sheet = np.full((rows * cell_h, cols * cell_w, 3), 255, np.uint8)
    for i, (name, rgb, caption) in enumerate(items):
        y, x = (i // cols) * cell_h + 10, (i % cols) * cell_w + 10
        if rgb is not None:
            s = min(thumb_h / rgb.shape[0], tw / rgb.shape[1])
            t = cv2.resize(rgb, (max(1, int(rgb.shape[1] * s)), max(1, int(rgb.shape[0] * s))),
                           interpolation=cv2.INTER_AREA)
            sheet[y:y + t.shape[0], x:x + t.shape[1]] = t
        else:
            cv2.rectangle(sheet, (x, y), (x + tw, y + thumb_h), (200, 200, 200), 2)
        for j, text in enumerate((name[:22], caption[:22])):
            cv2.putText(sheet, text, (x, y + thumb_h + 18 + 18 * j), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                        cv2.LINE_AA)
    return sheet


def write_pictures(outcomes: list[CardOutcome], out: Path) -> None:
    items: list[tuple[str, np.ndarray | None, str]] = []
    for o in outcomes:
        if o.result is None:
            items.append((o.name, None, "ERROR"))
            continue
        pic = outlined(o)
        write_png(out / f"{o.name.replace('#', '_')}_stains.png", pic)
        items.append((o.name, pic, f"{o.result.coverage_pct:.1f} % cover"))
    if items:
        write_png(out / "contact_sheet.png", contact_sheet(items))


def detail(o: CardOutcome, file: str) -> dict:
    d = row(o, file)
    if o.result is not None:
        d["stain_hist"] = o.result.stain_hist
        d["spread_factor"] = "Zhu, Salyani & Fox 2011: D = 0.95 Ds^0.910 (um)"
    return d
