"""A survey's inputs: the trees (tree JSON, or the canopy pipeline on a scan log), the GNSS of the
log (NMEA log, track CSV or bag) on the clock of its scans, and the field facts a simulated
run's truth.json holds.

The distance along the row comes from the GNSS odometry (gateway.geo.odometry), the same
smoothed track that places the trees.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from gateway.canopy.trees import Tree, trees_from_json
from gateway.geo.track import Track
from gateway.gnss.fix import Fix
from gateway.lidar.rosbag import is_ros1_bag
from gateway.survey.config import SurveyConfig


@dataclass
class SurveyInputs:
    trees: list[Tree]
    fixes: list[Fix]
    track: Track
    scan_span_s: tuple[float, float] | None = None   # first and last scan time, when scans were read
    planted: dict | None = None
    row_spacing_m: float | None = None
    tree_spacing_m: float | None = None
    sources: dict = field(default_factory=dict)
    gnss_dropped: dict = field(default_factory=dict)
    trees_from_log: bool = False
    time_offset_s: float = 0.0                       # scan time + this = GNSS time


def _is_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").exists()) or is_ros1_bag(path)


def _is_run_folder(path: Path) -> bool:
    return path.is_dir() and any((path / n).exists() for n in ("run.json", "scans.npz", "track.csv", "bag"))


def read_fixes(path: Path, topic: str, max_hdop: float) -> tuple[list[Fix], dict, str]:
    """Fixes from an NMEA log, a track CSV or a bag; with the counts of what was dropped."""
    if _is_bag(path):
        from gateway.gnss.bag import read_bag_fixes
        fixes, dropped = read_bag_fixes(path, topic)
        return fixes, dict(dropped), f"ROS {'1' if is_ros1_bag(path) else '2'} bag {path} {topic}"
    if path.suffix.lower() == ".csv":
        from gateway.gnss.track_csv import read_track_csv
        fixes, bad = read_track_csv(path)
        return fixes, ({"bad_rows": bad} if bad else {}), f"track CSV {path}"
    from gateway.gnss.log import read_nmea_log
    log = read_nmea_log(path, max_hdop=max_hdop)
    return log.fixes, dict(log.stats.dropped), f"NMEA log {path}"


def _run_gnss(run: Path) -> Path:
    """A run folder's GNSS on the clock of its scans: an NMEA log if one was recorded, else track.csv."""
    for cand in [run / "gnss.nmea", *sorted(run.glob("*.nmea")), run / "track.csv"]:
        if cand.exists():
            return cand
    raise ValueError(f"survey: {run} holds no GNSS (gnss.nmea or track.csv); give --gnss")


def _run_start_s(run: Path) -> float:
    """POSIX time of a run folder's t_s = 0 (run.json start_unix_s); NMEA carries UTC."""
    meta = run / "run.json"
    if meta.exists():
        start = json.loads(meta.read_text()).get("start_unix_s")
        if isinstance(start, (int, float)):
            return float(start)
    raise ValueError(f"survey: {run}/run.json has no start_unix_s to put its scan times on the UTC clock")


def truth_facts(run: Path) -> dict:
    """Planted trees per side and the orchard layout from a simulated run's truth.json."""
    path = run / "truth.json"
    if not path.exists():
        return {}
    doc = json.loads(path.read_text())
    trees = doc.get("trees", [])
    if doc.get("block"):
        return {"planted": sum(1 for t in trees), "rows": 1 + max((t["row"] for t in trees), default=-1),
                "row_spacing_m": float(doc["config"]["orchard"]["row_spacing_m"])}
    out: dict[str, object] = {"planted": {s: sum(1 for t in trees if t.get("side") == s) for s in ("right", "left")}}
    cfg = doc.get("config", {})
    cfg = cfg.get("orchard", cfg)   # a run's RunConfig nests the orchard layout
    for key in ("row_spacing_m", "tree_spacing_m"):
        if isinstance(cfg.get(key), (int, float)):
            out[key] = float(cfg[key])
    return out


def trees_from_scans(log_path: Path, track: Track | None = None, time_offset_s: float = 0.0,
                     show_progress: bool = True) -> tuple[list[Tree], tuple[float, float] | None, str]:
    """Run the canopy pipeline on a scan log (run folder, bag or NPZ / text log).

    With a GNSS track, the distance along the row is the track's odometry (smoothed fixes),
    the same that places the trees on the map, whatever odometry the log carries.
    """
    from gateway.canopy.pipeline import process_log
    from gateway.lidar.sources import open_log

    log = open_log(log_path)
    odometry = "the log's own"
    if track is not None and len(track) >= 2 and len(log):
        d = track.distance_at(log.t_s + time_offset_s)
        log.distance_m = d - d[0]
        odometry = "GNSS"
    with tqdm(total=len(log), desc="canopy", unit="scan", file=sys.stderr, disable=not show_progress) as bar:
        trees = process_log(log, progress=bar.update).trees if len(log) else []
    span = (float(log.t_s[0]), float(log.t_s[-1])) if len(log) else None
    return trees, span, (f"scan log {log.source or log_path} ({len(log)} scans, {log.skipped} skipped; "
                         f"distance from {odometry} odometry)")


@dataclass
class GnssInputs:
    fixes: list[Fix]
    dropped: dict
    source: str
    track: Track
    time_offset_s: float     # scan time + this = GNSS time


def gnss_of(log: Path | None, cfg: SurveyConfig, from_log: bool) -> GnssInputs:
    """The GNSS of a log (or cfg.gnss) on the log's clock, smoothed into a track.

    A bag gives scans and /fix with the same stamps. A run folder's scans count from 0
    like its track.csv; an NMEA log there is UTC, so run.json's start time is added to
    the scan times (unless cfg.time_offset_s says otherwise).
    """
    gnss = cfg.gnss
    run_folder = log is not None and _is_run_folder(log) and not _is_bag(log)
    if gnss is None and log is not None:
        gnss = _run_gnss(log) if run_folder else log if _is_bag(log) else None
    if gnss is None:
        raise ValueError("survey: no GNSS input; give --gnss (NMEA log, track CSV or bag)")
    fixes, dropped, source = read_fixes(gnss, cfg.fix_topic, cfg.max_hdop)
    offset = cfg.time_offset_s
    if offset is None:
        utc_gnss = gnss.suffix.lower() != ".csv"   # NMEA and bag stamps are UTC; track.csv counts from 0
        offset = _run_start_s(log) if log is not None and run_folder and from_log and utc_gnss else 0.0
    return GnssInputs(fixes, dropped, source, Track.from_fixes(fixes, baseline_m=cfg.baseline_m), offset)


def load_inputs(cfg: SurveyConfig, log: Path | None, gnss: GnssInputs | None = None) -> SurveyInputs:
    """Trees (tree JSON, or the canopy pipeline on the log) and GNSS fixes on the same clock
    (gnss: already read for the log)."""
    if log is not None and not log.exists():
        raise FileNotFoundError(f"survey: {log} does not exist")
    if cfg.trees is None and log is None:
        raise ValueError("survey: give a LOG, --trees or --simulate")
    from_log = cfg.trees is None
    g = gnss if gnss is not None else gnss_of(log, cfg, from_log)
    sources: dict = {"gnss": g.source}
    span = None
    if cfg.trees is not None:
        trees = trees_from_json(cfg.trees)
        sources["trees"] = f"tree JSON {cfg.trees}"
    else:
        assert log is not None          # refused above: no trees and no log
        trees, span, sources["trees"] = trees_from_scans(log, g.track, g.time_offset_s,
                                                         show_progress=cfg.show_progress)
    facts = truth_facts(log) if log is not None and log.is_dir() else {}
    return SurveyInputs(trees, g.fixes, g.track, span, facts.get("planted"), facts.get("row_spacing_m"),
                        facts.get("tree_spacing_m"), sources, g.dropped, from_log, g.time_offset_s)
