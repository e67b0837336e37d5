"""The survey of a whole block: logs split into passes, the faces of each tree fused.

A log whose track holds straight passes along more than one alley (or several logs of one
block) is surveyed pass by pass: the headland turns are left out, the canopy pipeline runs
on each pass's scans with the odometry of the smoothed track, every tree is placed on the
map, and the detections of both faces of a tree are fused into one tree (gateway.geo.block).
Writes the block's tree table, map (seed JSON per section, GeoJSON, PNG) and the Table-1
report per row and for the whole block.
"""
from __future__ import annotations

import csv
import io
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

from gateway.canopy.pipeline import process_log
from gateway.geo import maps
from gateway.geo.block import Pass, block_placed, fuse_passes, split_passes
from gateway.geo.georef import PlacedTree, place_trees
from gateway.geo.track import Track
from gateway.lidar.scan import ScanLog
from gateway.lidar.sources import open_log
from gateway.savings import DEFAULT_ROW_SPACING_M, side_savings
from gateway.survey.config import SurveyConfig, SurveyResult
from gateway.survey.inputs import GnssInputs, gnss_of, truth_facts
from gateway.survey.mapfiles import write_maps

ALLEY_GAP_M = 1.0     # passes further apart than this across the rows drove different alleys
TREE_FIELDS = ["row", "index", "lat_deg", "lon_deg", "east_m", "north_m", "along_m", "height_m", "volume_m3",
               "volume_bottom_m3", "volume_middle_m3", "volume_top_m3", "faces", "face_volumes_m3", "passes"]


@dataclass
class BlockLog:
    path: Path
    gnss: GnssInputs
    passes: list[Pass]


def _across(track: Track, p: Pass, heading_deg: float) -> float:
    sel = (track.t_s >= p.t0_s) & (track.t_s <= p.t1_s)
    b = np.radians(heading_deg)
    return float(np.mean(track.east_m[sel] * np.cos(b) - track.north_m[sel] * np.sin(b)))


def plan(logs: list[Path], cfg: SurveyConfig) -> tuple[bool, list[BlockLog]]:
    """Whether this is a block survey, and the logs with their GNSS and passes."""
    if not logs:
        return False, []
    entries = []
    for log in logs:
        g = gnss_of(log, cfg if len(logs) == 1 else _without_gnss(cfg), True)
        entries.append(BlockLog(log, g, split_passes(g.track)))
    passes = [(e, p) for e in entries for p in e.passes]
    if not passes:
        return False, entries
    heading = passes[0][1].grid_heading_deg
    across = np.sort([_across(e.gnss.track, p, heading) for e, p in passes])
    alleys = 1 + int(np.sum(np.diff(across) > ALLEY_GAP_M))
    return len(logs) > 1 or alleys >= 2, entries


def _without_gnss(cfg: SurveyConfig) -> SurveyConfig:
    """Several logs: each brings its own GNSS."""
    if cfg.gnss is not None:
        raise ValueError("survey: --gnss names the GNSS of one log; several logs bring their own")
    return cfg


def _pass_trees(log: BlockLog, scans: ScanLog, p: Pass, cfg: SurveyConfig) -> list:
    off = log.gnss.time_offset_s
    sel = (scans.t_s + off >= p.t0_s) & (scans.t_s + off <= p.t1_s)
    if sel.sum() < 2:
        return []
    d = log.gnss.track.distance_at(scans.t_s[sel] + off)
    sub = ScanLog(scans.t_s[sel], scans.ranges[sel], scans.angle_min, scans.angle_increment, d - d[0])
    trees = process_log(sub).trees
    return place_trees(trees, log.gnss.track, max_gap_s=cfg.max_gap_s, time_offset_s=off,
                       forward_m=cfg.lidar_forward_m)


def _row_table(trees: list, displacement_m: float, cfg: SurveyConfig, row_spacing_m: float) -> dict:
    s = side_savings([t.height_m for t in trees], [t.volume_m3 for t in trees], [t.start_m for t in trees],
                     [t.end_m for t in trees], [t.center_m for t in trees], displacement_m, k=cfg.k_l_per_m3,
                     row_width_m=cfg.row_width_m, row_spacing_m=row_spacing_m, row_height_m=cfg.row_height_m)
    out = {**asdict(s), "notes": list(s.notes)}
    out["both_faces"] = sum(len(t.face_volumes_m3) >= 2 for t in trees)
    return out


def _block_totals(rows: dict, row_spacing_m: float) -> dict:
    """The whole block: litres summed over the rows, over the area of all rows."""
    area = sum(r["displacement_m"] * row_spacing_m for r in rows.values())
    tot = {k: sum(r[k] or 0.0 for r in rows.values()) for k in ("on_l", "on_off_l", "tree_volume_l", "tree_volume_m3")}
    per_ha = (lambda v: v / area * 1e4 if area > 0 else None)    # noqa: E731  each row's band is one row spacing
    saving = (lambda v: 100.0 * (1.0 - v / tot["on_l"]) if tot["on_l"] > 0 else None)   # noqa: E731
    return {"rows": len(rows), "tree_count": sum(r["tree_count"] for r in rows.values()),
            "both_faces": sum(r["both_faces"] for r in rows.values()), "area_m2": area, **tot,
            "on_l_per_ha": per_ha(tot["on_l"]), "on_off_l_per_ha": per_ha(tot["on_off_l"]),
            "tree_volume_l_per_ha": per_ha(tot["tree_volume_l"]),
            "saving_on_off_pct": saving(tot["on_off_l"]), "saving_tree_volume_pct": saving(tot["tree_volume_l"])}


def survey_block(block: list[BlockLog], cfg: SurveyConfig) -> SurveyResult:
    """Each pass through the canopy pipeline and onto the map, the faces fused; table, maps and
    the report per row and for the block."""
    out = cfg.out
    out.mkdir(parents=True, exist_ok=True)
    per_pass: list[list[PlacedTree]] = []
    passes_doc: list[dict[str, object]] = []
    npasses = sum(len(b.passes) for b in block)
    with tqdm(total=npasses, desc="passes", file=sys.stderr, disable=not cfg.show_progress) as bar:
        for b in block:
            scans = open_log(b.path)
            for p in b.passes:
                placed = _pass_trees(b, scans, p, cfg)
                per_pass.append(placed)
                passes_doc.append({"log": str(b.path), "pass": len(passes_doc), "t0_s": p.t0_s, "t1_s": p.t1_s,
                                   "length_m": p.length_m, "grid_heading_deg": p.grid_heading_deg,
                                   "detections": len(placed)})
                bar.update()
    all_passes = [p for b in block for p in b.passes]
    heading = all_passes[0].grid_heading_deg
    trees = fuse_passes(per_pass, heading, cfg.fuse_radius_m)
    facts = truth_facts(block[0].path) if block[0].path.is_dir() else {}
    row_spacing = cfg.row_spacing_m or facts.get("row_spacing_m") or DEFAULT_ROW_SPACING_M
    # a row's displacement: the passes beside it (within a row spacing across)
    pass_across = [(_across(b.gnss.track, p, heading), p.length_m) for b in block for p in b.passes]
    rows: dict = {}
    for r in sorted({t.row for t in trees}):
        mine = [t for t in trees if t.row == r]
        centre = float(np.mean([t.lateral_m for t in mine]))
        beside = [length for a, length in pass_across if abs(a - centre) <= row_spacing] or \
            [length for _, length in pass_across]
        rows[f"row {r}"] = _row_table(mine, float(np.mean(beside)), cfg, row_spacing)
    track = Track.from_fixes(sorted((f for b in block for f in b.gnss.fixes), key=lambda f: f.t_s),
                             baseline_m=cfg.baseline_m)
    placed = block_placed(trees, track.frame)
    (out / "trees.csv").write_text(_tree_csv(placed))
    (out / "trees.geojson").write_text(json.dumps(maps.geojson(track.t_s, track.lat_deg, track.lon_deg, placed)))
    written = write_maps(out, track, placed)
    doc: dict[str, Any] = {"title": "Block survey: Tree Row Volume and the LiDAR algorithm per row (seed Table 1)",
           "block": _block_totals(rows, row_spacing), "rows": rows, "passes": passes_doc,
           "inputs": {"k_l_per_m3": cfg.k_l_per_m3, "row_width_m": cfg.row_width_m, "row_spacing_m": row_spacing,
                      "fuse_radius_m": cfg.fuse_radius_m},
           "sources": {str(b.path): b.gnss.source for b in block}}
    if "planted" in facts:
        doc["block"]["planted_trees"] = facts["planted"]
    (out / "report.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    (out / "report.md").write_text(report_markdown(doc))
    (out / "passes.json").write_text(json.dumps(passes_doc, indent=1))
    names = ["trees.csv", "trees.geojson", *written, "report.md", "report.json", "passes.json"]
    return SurveyResult(out, True, trees, placed, doc, [out / n for n in names])


def _tree_csv(placed: Sequence[PlacedTree]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TREE_FIELDS, lineterminator="\n")
    w.writeheader()
    for p in placed:
        t = p.tree
        w.writerow({"row": t.row, "index": t.index, "lat_deg": f"{p.lat_deg:.8f}", "lon_deg": f"{p.lon_deg:.8f}",
                    "east_m": f"{t.east_m:.3f}", "north_m": f"{t.north_m:.3f}", "along_m": f"{t.center_m:.3f}",
                    "height_m": f"{t.height_m:.3f}", "volume_m3": f"{t.volume_m3:.4f}",
                    "volume_bottom_m3": f"{t.section_volumes_m3[0]:.4f}",
                    "volume_middle_m3": f"{t.section_volumes_m3[1]:.4f}",
                    "volume_top_m3": f"{t.section_volumes_m3[2]:.4f}", "faces": len(t.face_volumes_m3),
                    "face_volumes_m3": " ".join(f"{v:.4f}" for v in t.face_volumes_m3),
                    "passes": " ".join(str(k) for k in t.passes)})
    return buf.getvalue()


def _f(v: float | None, digits: int = 1) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def report_markdown(doc: dict) -> str:
    b = doc["block"]
    lines = [f"# {doc['title']}", "",
             f"{len(doc['passes'])} passes, {b['tree_count']} trees ({b['both_faces']} seen from both sides)"
             + (f", {b['planted_trees']} planted" if "planted_trees" in b else "") + ".", "",
             "| row | trees | both faces | D (m) | RH (m) | TV (m3) | ON (l/ha) | ON/OFF (l/ha) | saved | "
             "tree volume (l/ha) | saved |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in doc["rows"].items():
        lines.append(f"| {name} | {r['tree_count']} | {r['both_faces']} | {r['displacement_m']:.1f} | "
                     f"{_f(r['mean_height_m'], 2)} | {r['tree_volume_m3']:.1f} | {_f(r['on_l_per_ha'], 0)} | "
                     f"{_f(r['on_off_l_per_ha'], 0)} | {_f(r['saving_on_off_pct'])} % | "
                     f"{_f(r['tree_volume_l_per_ha'], 0)} | {_f(r['saving_tree_volume_pct'])} % |")
    lines.append(f"| block | {b['tree_count']} | {b['both_faces']} | | | {b['tree_volume_m3']:.1f} | "
                 f"{_f(b['on_l_per_ha'], 0)} | {_f(b['on_off_l_per_ha'], 0)} | {_f(b['saving_on_off_pct'])} % | "
                 f"{_f(b['tree_volume_l_per_ha'], 0)} | {_f(b['saving_tree_volume_pct'])} % |")
    lines += ["", f"k = {doc['inputs']['k_l_per_m3']} l/m3, RW = {doc['inputs']['row_width_m']} m, row spacing "
              f"{doc['inputs']['row_spacing_m']} m; a tree's volume is the sum of its two faces (one face seen: "
              "doubled, as seed 000 does); D of a row is the mean length of the passes beside it.", ""]
    return "\n".join(lines)
