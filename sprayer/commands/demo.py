"""`sprayer demo`: the main job on embedded defaults (sprayer.field_demo)."""
from __future__ import annotations

import sys
from pathlib import Path


def _cmd(args) -> int:
    from sprayer import asapplied, field_demo
    from sprayer.field_cards import cards_markdown
    out = Path(args.out)
    try:
        formats = asapplied.parse_formats(args.asapplied)
    except ValueError as exc:
        print(f"demo: error: {exc}", file=sys.stderr)
        return 2
    summary = field_demo.run(out, run_dir=Path(args.run) if args.run else None,
                             progress=lambda msg: print(msg, file=sys.stderr, flush=True), asapplied=formats)
    print(field_demo.summary_markdown(summary), end="")
    print()
    print(cards_markdown(summary["cards"]), end="")
    print(f"\nwritten to {out}/: run/ (simulated LiDAR + GNSS), survey/ (trees, maps, report.md), "
          f"logbook.sqlite, spray_passes.png, cards.png, summary.md"
          + (f", asapplied/<pass>/ ({', '.join(formats)})" if formats else ""))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="the whole system on simulated sensors: survey an orchard run, "
                                           "then spray it in closed loop with the soft PLC")
    p.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    p.add_argument("--run", default=None, help="use this simulated run folder instead of simulating one")
    p.add_argument("--asapplied", default="geojson,png,isoxml", metavar="FORMATS",
                   help="what each tree received, per pass, into OUT/asapplied/<pass>/: any of geojson "
                        "(trees.geojson), png (map.png), isoxml (TASKDATA/, ISO 11783-10), comma separated, "
                        "or none (default: all three)")
    p.set_defaults(func=_cmd)
