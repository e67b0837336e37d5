"""`sprayer wsp`: water-sensitive paper cards (seed 001, 2.5 and 3.2.1).

  sprayer wsp analyze DIR --out OUT        every card in DIR's scans: cards.csv, cards.json, PNGs
  sprayer wsp trial --out DIR              simulated field trial: scans of the cards and layout.csv
  sprayer wsp report CARDS --layout CSV    seed 001 Tables 5-8 (+ Table 10) and Figure 8
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm


def _card_size(text: str) -> tuple[float, float]:
    try:
        w, h = (float(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--card-mm {text!r}: expected WIDTHxHEIGHT in mm, e.g. 26x76")
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"--card-mm {text!r}: sizes must be > 0")
    return (min(w, h), max(w, h))


def register(subparsers) -> None:
    p = subparsers.add_parser("wsp", help="water-sensitive paper cards: coverage, stains, droplets; field statistics")
    sub = p.add_subparsers(dest="wsp_command", metavar="ACTION", required=True)
    an = sub.add_parser("analyze", help="measure every card in a folder of scans or photos")
    an.add_argument("dir", type=Path, help="folder of PNG, JPEG or TIFF images")
    an.add_argument("--out", type=Path, required=True, help="output folder")
    an.add_argument("--card-mm", type=_card_size, default=None,
                    help="card size, WIDTHxHEIGHT mm, for images without a scanner's dpi (default 26x76)")
    an.add_argument("--dpi", type=float, default=None, help="scanner resolution, when the files do not carry it")
    an.add_argument("--no-pictures", action="store_true", help="skip the per-card PNGs and the contact sheet")
    an.set_defaults(func=_analyze)
    tr = sub.add_parser("trial", help="simulate seed 001's field trial on cards: scans and layout.csv")
    tr.add_argument("--out", type=Path, required=True)
    tr.add_argument("--trees", type=int, default=4, help="trees (replicates) per speed (default 4)")
    tr.add_argument("--dpi", type=float, default=600.0)
    tr.add_argument("--seed", type=int, default=2019)
    tr.set_defaults(func=_trial)
    rp = sub.add_parser("report", help="seed 001 Tables 5-8 and Figure 8 from measured cards and their layout")
    rp.add_argument("cards", type=Path, help="cards.csv from `sprayer wsp analyze`")
    rp.add_argument("--layout", type=Path, required=True,
                    help="CSV: card,tree,row,column,speed_kmh,replicate (row upper/middle/lower, column A/B/C)")
    rp.add_argument("--consumption", type=Path, help="consumption.csv from `sprayer lagtest` for Table 10")
    rp.add_argument("--out", type=Path, required=True)
    rp.set_defaults(func=_report)


def _trial(args: argparse.Namespace) -> int:
    import csv

    import numpy as np

    from sim_plc.wsp.field import trial_deposits, trial_layout, wet_card
    from sim_plc.wsp.scan import SCANNER, compose, write_image

    if args.trees < 2:
        print("sprayer wsp trial: --trees must be >= 2 (the ANOVA needs replicates)", file=sys.stderr)
        return 2
    out = args.out / "scans"
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    layout = trial_layout(trees=args.trees)
    print("spraying the trees: the sprayer program in the soft PLC drives the plant, one pass per speed ...",
          file=sys.stderr)
    deposits = trial_deposits(layout, args.seed, rng)
    rows = []
    trees = sorted({(p.speed_kmh, p.tree) for p in layout})
    for speed, tree in tqdm(trees, unit="tree", file=sys.stderr, desc="wsp trial"):
        here = [p for p in layout if (p.speed_kmh, p.tree) == (speed, tree)]
        cards = [wet_card(deposits[p], rng, dpi=args.dpi) for p in here]
        img, truth = compose(cards, rng, SCANNER)
        stem = f"speed{speed:g}_tree{tree}"
        write_image(out / f"{stem}.png", img, truth.dpi)
        for k, (p, t) in enumerate(zip(here, truth.cards)):
            rows.append({"card": f"{stem}#{k + 1}", "tree": p.tree, "row": p.row, "column": p.column,
                         "speed_kmh": f"{p.speed_kmh:g}", "replicate": p.replicate,
                         "litres_per_m2": round(deposits[p], 5), "true_coverage_pct": round(t.coverage_pct, 3)})
    with open(args.out / "layout.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {len(rows)} cards in {len(trees)} scans to {out}, layout {args.out}/layout.csv")
    return 0


def _report(args: argparse.Namespace) -> int:
    import json

    from gateway.wsp.report import LayoutError, consumption_table, field_tables, figure8, read_observations

    try:
        obs = read_observations(args.cards, args.layout)
        md, data = field_tables(obs)
        if args.consumption:
            md += "\n" + consumption_table(args.consumption)
    except (LayoutError, OSError) as exc:
        print(f"sprayer wsp report: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tables.md").write_text(md)
    (args.out / "tables.json").write_text(json.dumps(data, indent=1, default=float))
    figure8(args.out / "figure8.png", data)
    print(md)
    print(f"wrote {args.out}/tables.md, tables.json, figure8.png")
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from gateway.wsp.cards import DEFAULT_CARD_MM, analyze_image
    from gateway.wsp.image_io import WspError, list_images, read_image
    from gateway.wsp.outputs import detail, row, write_pictures, write_tables

    try:
        files = list_images(args.dir)
    except WspError as exc:
        print(f"sprayer wsp analyze: {exc}", file=sys.stderr)
        return 2
    if not files:
        print(f"sprayer wsp analyze: {args.dir}: no PNG, JPEG or TIFF images", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rows, details, outcomes, errors = [], [], [], 0
    for path in tqdm(files, unit="image", file=sys.stderr, desc="wsp analyze"):
        try:
            found = analyze_image(read_image(path), args.card_mm or DEFAULT_CARD_MM, args.dpi)
        except WspError as exc:
            rows.append({"card": path.stem, "file": path.name, "error": str(exc)})
            details.append(rows[-1])
            print(f"sprayer wsp analyze: {exc}", file=sys.stderr)
            errors += 1
            continue
        for o in found:
            rows.append(row(o, path.name))
            details.append(detail(o, path.name))
            if o.error:
                print(f"sprayer wsp analyze: {o.error}", file=sys.stderr)
                errors += 1
            outcomes.append(o)
    write_tables(rows, details, args.out)
    if not args.no_pictures:
        write_pictures(outcomes, args.out)
    good = len(rows) - errors
    print(f"{good} cards measured, {errors} not; wrote {args.out}/cards.csv, cards.json"
          + ("" if args.no_pictures else ", *_stains.png, contact_sheet.png"))
    return 0 if good else 1
