"""`sprayer survey`: trees + GNSS track -> tree table, maps (seed JSON, GeoJSON, PNG), Table-1 report.

    sprayer survey RUN --out DIR            # a simulated run folder, a ROS 2 bag, or a scan log
    sprayer survey --trees trees.json --gnss run.nmea --out DIR
    sprayer survey --simulate --out DIR     # simulate the default run first, then survey it
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from gateway.canopy.trees import Tree, trees_from_json, trees_to_json
from gateway.geo import maps
from gateway.geo.bearing import DEFAULT_BASELINE_M
from gateway.geo.georef import PlacedTree, place_trees, tree_table_csv
from gateway.geo.track import DEFAULT_MAX_GAP_S, Track
from gateway.gnss.fix import DEFAULT_MAX_HDOP, Fix
from gateway.report import FieldFacts, build_report, report_to_json, report_to_markdown
from gateway.savings import DEFAULT_K_L_PER_M3, DEFAULT_ROW_SPACING_M, DEFAULT_ROW_WIDTH_M

WHOLE_TREE_RANGE_M3 = (0.0, 3 * maps.SECTION_RANGE_M3[1])   # three sections of 0-1.5 m3


def register(subparsers) -> None:
    p = subparsers.add_parser("survey", help="tree map and spray-saving report (seed Table 1) for a run",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", nargs="?", help="run folder, ROS 2 bag (/scan, /fix) or scan log")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--simulate", action="store_true", help="simulate the default run into OUT/run first")
    p.add_argument("--trees", help="trees.json (instead of running the canopy pipeline on LOG)")
    p.add_argument("--gnss", help="NMEA log, track CSV or ROS 2 bag with /fix (default: from LOG)")
    p.add_argument("--fix-topic", default="/fix")
    g = p.add_argument_group("savings (seed eqs. 7-10)")
    g.add_argument("--k", type=float, default=DEFAULT_K_L_PER_M3, help="unit canopy volume, l/m3 (default 0.033)")
    g.add_argument("--row-width", type=float, default=DEFAULT_ROW_WIDTH_M, help="row width RW, m (default 1.5)")
    g.add_argument("--row-spacing", type=float, default=None, help="distance between rows, m (default 4.5)")
    g.add_argument("--tree-spacing", type=float, default=None, help="planted tree spacing, m (field fact)")
    g.add_argument("--planted", help="planted trees RIGHT,LEFT (field fact; default from the run's truth)")
    g.add_argument("--typical-rate", type=float, default=700.0, help="usual spray volume, l/ha (field fact)")
    g.add_argument("--row-height", type=float, default=None, help="RH, m (default: mean tree height per side)")
    h = p.add_argument_group("georeferencing")
    h.add_argument("--max-gap", type=float, default=DEFAULT_MAX_GAP_S, help="longest fix gap bridged, s")
    h.add_argument("--baseline", type=float, default=DEFAULT_BASELINE_M, help="heading baseline, m")
    h.add_argument("--max-hdop", type=float, default=DEFAULT_MAX_HDOP)
    h.add_argument("--time-offset", type=float, default=0.0, help="added to scan times to get GNSS time, s")
    h.add_argument("--lidar-forward", type=float, default=0.0, help="LiDAR ahead of the antenna, m")
    p.set_defaults(func=run)


@dataclass
class SurveyInputs:
    trees: list[Tree]
    fixes: list[Fix]
    scan_span_s: tuple[float, float] | None = None   # first and last scan time, when scans were read
    planted: dict | None = None
    row_spacing_m: float | None = None
    tree_spacing_m: float | None = None
    sources: dict = field(default_factory=dict)
    gnss_dropped: dict = field(default_factory=dict)
    trees_from_log: bool = False


# ---- inputs ---------------------------------------------------------------------------------

def _is_bag(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").exists()


def _is_run_folder(path: Path) -> bool:
    return path.is_dir() and any((path / n).exists() for n in ("run.json", "scans.npz", "track.csv", "bag"))


def read_fixes(path: Path, topic: str, max_hdop: float) -> tuple[list[Fix], dict, str]:
    """Fixes from an NMEA log, a track CSV or a bag; with the counts of what was dropped."""
    if _is_bag(path):
        from gateway.gnss.bag import read_bag_fixes
        fixes, dropped = read_bag_fixes(path, topic)
        return fixes, dict(dropped), f"ROS 2 bag {path} {topic}"
    if path.suffix.lower() == ".csv":
        from gateway.gnss.track_csv import read_track_csv
        fixes, bad = read_track_csv(path)
        return fixes, ({"bad_rows": bad} if bad else {}), f"track CSV {path}"
    from gateway.gnss.log import read_nmea_log
    log = read_nmea_log(path, max_hdop=max_hdop)
    return log.fixes, dict(log.stats.dropped), f"NMEA log {path}"


def _run_gnss(run: Path) -> Path | None:
    for cand in (run / "bag", run / "gnss.nmea", run / "track.csv"):
        if cand.exists() and (cand.suffix != "" or _is_bag(cand)):
            return cand
    nmea = sorted(run.glob("*.nmea"))
    return nmea[0] if nmea else None


def _truth_facts(run: Path) -> dict:
    """Planted trees per side and the orchard layout from a simulated run's truth.json."""
    path = run / "truth.json"
    if not path.exists():
        return {}
    doc = json.loads(path.read_text())
    trees = doc.get("trees", [])
    out = {"planted": {s: sum(1 for t in trees if t.get("side") == s) for s in ("right", "left")}}
    cfg = doc.get("config", {})
    for key, name in (("row_spacing_m", "row_spacing_m"), ("tree_spacing_m", "tree_spacing_m")):
        if isinstance(cfg.get(key), (int, float)):
            out[name] = float(cfg[key])
    return out


def trees_from_scans(log_path: Path, show_progress: bool = True) -> tuple[list[Tree], tuple[float, float] | None, str]:
    """Run the canopy pipeline on a scan log (run folder, bag or text log)."""
    from gateway.canopy.pipeline import process_log
    from gateway.lidar.logs import read_scan_log   # the LiDAR helper's reader for every log format

    log = read_scan_log(log_path)
    with tqdm(total=len(log), desc="canopy", unit="scan", file=sys.stderr, disable=not show_progress) as bar:
        result = process_log(log, progress=bar.update)
    span = (float(log.t_s[0]), float(log.t_s[-1])) if len(log) else None
    return result.trees, span, f"scan log {log_path} ({len(log)} scans, {log.skipped} skipped)"


def load_inputs(args) -> SurveyInputs:
    log = Path(args.log) if args.log else None
    if log is not None and not log.exists():
        raise FileNotFoundError(f"survey: {log} does not exist")
    sources: dict = {}
    span = None
    from_log = False
    if args.trees:
        trees = trees_from_json(Path(args.trees))
        sources["trees"] = f"tree JSON {args.trees}"
    elif log is not None:
        trees, span, sources["trees"] = trees_from_scans(log, show_progress=not getattr(args, "quiet", False))
        from_log = True
    else:
        raise ValueError("survey: give a LOG, --trees or --simulate")
    gnss = Path(args.gnss) if args.gnss else None
    if gnss is None and log is not None:
        gnss = _run_gnss(log) if _is_run_folder(log) and not _is_bag(log) else log if _is_bag(log) else None
    if gnss is None:
        raise ValueError("survey: no GNSS input; give --gnss (NMEA log, track CSV or bag)")
    fixes, dropped, sources["gnss"] = read_fixes(gnss, args.fix_topic, args.max_hdop)
    facts = _truth_facts(log) if log is not None and log.is_dir() else {}
    return SurveyInputs(trees, fixes, span, facts.get("planted"), facts.get("row_spacing_m"),
                        facts.get("tree_spacing_m"), sources, dropped, from_log)


# ---- outputs --------------------------------------------------------------------------------

def _write_maps(out: Path, track: Track, placed: list[PlacedTree]) -> list[str]:
    written = []
    ok = [p for p in placed if p.placed]
    lat = list(track.lat_deg) + [p.lat_deg for p in ok]
    lon = list(track.lon_deg) + [p.lon_deg for p in ok]
    if not lat:
        return written
    bounds = maps.map_bounds(lat, lon)
    for section in (None,) + maps.SECTIONS:
        vrange = WHOLE_TREE_RANGE_M3 if section is None else maps.SECTION_RANGE_M3
        values = maps.tree_values(placed, section)
        suffix = "" if section is None else f"_{section}"
        topic = "canopy_volume" + suffix
        png = maps.overlay_png(bounds, track.lat_deg, track.lon_deg, placed, values, vrange)
        (out / f"map{suffix}.json").write_text(json.dumps(maps.seed_map_document(png, bounds, topic), indent=1))
        if len(track):
            title = "whole trees" if section is None else f"{section} section"
            (out / f"map{suffix}.png").write_bytes(
                maps.figure_png(f"Canopy volume, {title}", track.east_m, track.north_m, placed, values, vrange))
            written.append(f"map{suffix}.png")
        written.append(f"map{suffix}.json")
    return written


def survey(inputs: SurveyInputs, out: Path, args) -> dict:
    """Place the trees, write table, maps and report; return the report JSON."""
    out.mkdir(parents=True, exist_ok=True)
    steps = tqdm(total=4, desc="survey", file=sys.stderr, disable=getattr(args, "quiet", False))
    track = Track.from_fixes(inputs.fixes, baseline_m=args.baseline)
    placed = place_trees(inputs.trees, track, max_gap_s=args.max_gap, time_offset_s=args.time_offset,
                         forward_m=args.lidar_forward)
    steps.update()
    if inputs.trees_from_log:
        trees_to_json(inputs.trees, out / "trees.json", meta={"source": inputs.sources.get("trees")})
    (out / "trees.csv").write_text(tree_table_csv(placed))
    (out / "trees.geojson").write_text(json.dumps(maps.geojson(track.t_s, track.lat_deg, track.lon_deg, placed)))
    steps.update()
    written = _write_maps(out, track, placed)
    steps.update()
    if inputs.scan_span_s is not None:
        t0, t1 = (t + args.time_offset for t in inputs.scan_span_s)
        displacement = track.displacement_m(t0, t1)
    else:
        displacement = track.displacement_m()
    planted = inputs.planted
    if args.planted:
        right, left = (int(v) for v in args.planted.split(","))
        planted = {"right": right, "left": left}
    facts = FieldFacts(planted_trees=planted,
                       tree_spacing_m=args.tree_spacing or inputs.tree_spacing_m,
                       row_spacing_m=args.row_spacing or inputs.row_spacing_m or DEFAULT_ROW_SPACING_M,
                       typical_rate_l_per_ha=args.typical_rate)
    extra = {"sources": inputs.sources, "gnss_fixes": len(track), "gnss_dropped": inputs.gnss_dropped,
             "gnss_gaps": [list(g) for g in track.gaps(args.max_gap)]}
    rep = build_report(inputs.trees, displacement, facts, k=args.k, row_width_m=args.row_width,
                       row_height_m=args.row_height, trees_unplaced=sum(not p.placed for p in placed),
                       extra=extra)
    doc = report_to_json(rep)
    (out / "report.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    (out / "report.md").write_text(report_to_markdown(rep))
    steps.update()
    steps.close()
    doc["written"] = ["trees.csv", "trees.geojson", *written, "report.md", "report.json"] + \
        (["trees.json"] if inputs.trees_from_log else [])
    return doc


def _simulate(out: Path) -> Path:
    from sim_plc.orchard import simulate_run   # sprayer may use the simulator; the gateway never does
    run = out / "run"
    print(f"survey: simulating the default run into {run}", file=sys.stderr)
    simulate_run(None, run)
    return run


def run(args) -> int:
    out = Path(args.out)
    try:
        if args.simulate:
            if args.log:
                raise ValueError("survey: give either LOG or --simulate")
            args.log = str(_simulate(out))
        inputs = load_inputs(args)
        doc = survey(inputs, out, args)
    except (OSError, ValueError) as exc:
        print(f"sprayer survey: {exc}", file=sys.stderr)
        return 1
    for side in ("right", "left"):
        s = doc["sides"][side]
        print(f"{side}: {s['tree_count']} trees, ON {_fmt(s['on_l_per_ha'])} l/ha, ON/OFF "
              f"{_fmt(s['on_off_l_per_ha'])} l/ha ({_fmt(s['saving_on_off_pct'], 1)} % saved), tree volume "
              f"{_fmt(s['tree_volume_l_per_ha'])} l/ha ({_fmt(s['saving_tree_volume_pct'], 1)} % saved)")
    if doc["empty"]:
        print("survey: empty run, no trees detected (the report says so)")
    if doc["trees_unplaced"]:
        print(f"survey: {doc['trees_unplaced']} tree(s) in GNSS gaps are not on the map")
    print(f"survey: wrote {', '.join(doc['written'])} to {out}")
    return 0


def _fmt(v, digits=0) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"
