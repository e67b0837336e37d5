"""The as-applied record of a simulated pass: the plant's measured spray output (what
each section's nozzles gave, step by step) against the simulated trees, written as
GeoJSON, PNG and ISO 11783-10 TaskData (gateway/asapplied/). The wiring between the
simulator's records (truth.json, the rig's PassTrace) and the gateway's functions."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from gateway.asapplied.maps import geojson, plot_map
from gateway.asapplied.pertree import TreeDoses, TreeExtents, doses_per_tree, SprayOutput
from gateway.asapplied.taskdata import AsAppliedPass, write_taskdata
from sim_plc.orchard.track import LocalFrame, along_to_local
from sim_plc.plant.course import Course

FORMATS = ("geojson", "png", "isoxml")
LOG_STEP_S = 0.1               # a task controller's usual 10 Hz time log


def parse_formats(text: str) -> tuple[str, ...]:
    """'geojson,png,isoxml' (any of them) or 'none'."""
    if text.strip() == "none":
        return ()
    got = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in got if f not in FORMATS]
    if bad or not got:
        raise ValueError(f"--asapplied {text!r}: formats are {', '.join(FORMATS)} (comma separated) or none")
    return got


def truth_extents(truth: dict) -> tuple[TreeExtents, list[dict]]:
    """The present near-row trees of a run's truth.json as extents along the row, with their records."""
    trees = [t for t in truth["trees"] if t["present"]]
    ext = TreeExtents(side=np.array([1 if t["side"] == "right" else 0 for t in trees]),
                      start_m=np.array([t["start_m"] for t in trees], float),
                      end_m=np.array([t["end_m"] for t in trees], float),
                      volume_m3=np.array([t["volume_m3"] for t in trees], float))
    return ext, trees


def course_extents(course: Course, depth_m: float) -> TreeExtents:
    """A lab course's targets as trees. A target is a band of canopy (x_start.. x_end,
    z_low.. z_high) without a depth across the row, so its volume is that of a box
    depth_m deep from its face to the tree's centre plane, doubled for the far half
    (seed 000's V): length x height x 2 depth_m."""
    if not depth_m > 0:
        raise ValueError(f"course_extents depth_m = {depth_m}: must be > 0 m")
    tg = course.targets
    return TreeExtents(side=np.array([1 if t.side == "right" else 0 for t in tg], dtype=int),
                       start_m=np.array([t.x_start for t in tg], float),
                       end_m=np.array([t.x_end for t in tg], float),
                       volume_m3=np.array([t.length * (t.z_high - t.z_low) * 2.0 * depth_m for t in tg], float))


def interval_rates(t_s: np.ndarray, litres: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean flow (l/s) per side and section over each logging interval of step_s, and the
    index of the last plant step in each interval (where its record is placed)."""
    if t_s.size < 2:
        raise ValueError("interval_rates: a pass needs at least two plant steps")
    dt = np.diff(t_s, prepend=2 * t_s[0] - t_s[1])             # each step's own duration
    _, bins = np.unique(np.floor((t_s - t_s[0]) / step_s + 1e-9), return_inverse=True)
    summed = np.zeros((bins[-1] + 1,) + litres.shape[1:])
    np.add.at(summed, bins, litres)
    duration = np.bincount(bins, weights=dt)
    ends = np.r_[np.flatnonzero(np.diff(bins)), t_s.size - 1]
    return summed / duration[:, None, None], ends


def pass_facts(t_s: np.ndarray, x_m: np.ndarray, truth: dict, run_meta: dict) -> dict:
    """What the farm's as-applied record needs beside the trees (gateway/farmlink/files.py): the
    pass's start and end (Unix s: run.json's start is the pass's t_s[0], as in the TaskData), the
    distance driven along the row and the orchard's row spacing (left out where truth has none)."""
    t0 = float(run_meta["start_unix_s"])
    facts = {"started_at": t0, "ended_at": t0 + float(t_s[-1] - t_s[0]), "length_m": float(x_m[-1] - x_m[0])}
    spacing = truth.get("config", {}).get("orchard", {}).get("row_spacing_m")
    if spacing is not None:
        facts["row_spacing_m"] = float(spacing)
    return facts


def write_pass(out: Path, label: str, t_s: np.ndarray, x_m: np.ndarray, section_litres: np.ndarray,
               truth: dict, run_meta: dict, area_m2: float, formats: tuple[str, ...]) -> TreeDoses:
    """Attribute one pass to the trees and write the asked formats into out/<label's slug>/."""
    ext, trees = truth_extents(truth)
    doses = doses_per_tree(SprayOutput(t_s, x_m, section_litres), ext)
    folder = out / re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")
    folder.mkdir(parents=True, exist_ok=True)
    lf = run_meta["local_frame"]
    frame = LocalFrame(lf["origin_lat_deg"], lf["origin_lon_deg"])
    lat = np.array([t["lat_deg"] for t in trees])
    lon = np.array([t["lon_deg"] for t in trees])
    meta = {"pass": label, "measured": "the plant's nozzle output per section, attributed to the tree whose "
            "canopy extent along the row the nozzles were in", "volume": truth.get("volume_definition"),
            **pass_facts(t_s, x_m, truth, run_meta)}
    if "geojson" in formats:
        doc = geojson(lat, lon, ext.side, np.array([t["index"] for t in trees]), ext.volume_m3, doses, meta)
        (folder / "trees.geojson").write_text(json.dumps(doc, allow_nan=False))
    if "png" in formats:
        east = frame.e0 + np.array([t["east_m"] for t in trees])
        north = frame.n0 + np.array([t["north_m"] for t in trees])
        plot_map(east, north, doses, folder / "map.png", label)
    if "isoxml" in formats:
        t0 = float(run_meta["start_unix_s"])
        unix = t0 + (t_s - t_s[0])
        rate, ends = interval_rates(t_s, section_litres, LOG_STEP_S)
        e, n = along_to_local(x_m[ends], np.zeros(ends.size), float(lf["bearing_deg"]))
        log_lat, log_lon = frame.to_latlon(e, n)
        write_taskdata(AsAppliedPass(label, float(unix[0]), float(unix[-1]), section_litres.shape[2],
                                     section_litres.sum(axis=0), unix[ends], log_lat, log_lon, rate,
                                     t0 + (doses.t_center_s - t_s[0]), ext.side, lat, lon, doses.litres,
                                     doses.l_per_m3, area_m2=area_m2), folder)
    return doses
