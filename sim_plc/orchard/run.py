"""A simulated run down one alley, written as a run folder.

RUN/scans.npz   plain scan log (t_s from 0, ranges, angles, distance_m, speed_mps)
RUN/scans.txt   the same as text (only if RunConfig.text_log)
RUN/bag/        ROS 2 bag: /scan LaserScan, /fix NavSatFix (10 Hz), /vel TwistStamped; UNIX stamps
RUN/track.csv   t_s, east_m, north_m, lat_deg, lon_deg, speed_mps (GNSS antenna above the LiDAR)
RUN/truth.json  config + every near-row tree position (present or not), extent, height, volumes
RUN/run.json    meta: files, counts, time base, frame
t_s in scans.npz and track.csv count from the first scan; the bag's stamps are
start_unix_s + t_s. The truth volume is the canopy envelope of model.py
(integral of 2 R ds dz, per plane height section), what seed 000 II-D measures.
"""
from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim_plc.orchard.logwriters import write_bag, write_npz, write_text
from sim_plc.orchard.model import Orchard, OrchardConfig, build_orchard, canopy_extent, truth_volumes
from sim_plc.orchard.raycast import LidarErrors, LidarMount, cast_scans
from sim_plc.orchard.track import Drive, LocalFrame, along_to_local

# the seed's pear orchard at Alcobaca, Portugal (seed 000 II-A)
DEFAULT_ORIGIN = (39.551392, -8.959871)


@dataclass(frozen=True)
class RunConfig:
    orchard: OrchardConfig = field(default_factory=OrchardConfig)
    mount: LidarMount = field(default_factory=LidarMount)
    errors: LidarErrors = field(default_factory=LidarErrors)
    drive: Drive = field(default_factory=Drive)
    origin_lat_deg: float = DEFAULT_ORIGIN[0]
    origin_lon_deg: float = DEFAULT_ORIGIN[1]
    bearing_deg: float = 23.5               # rows along this bearing (clockwise from grid north)
    gnss_rate_hz: float = 10.0
    gnss_noise_m: float = 0.02              # RTK-grade fix noise, 1 sigma per axis
    start_unix_s: float = 1_680_000_000.0   # 2023-03-28 10:40 UTC
    text_log: bool = False


@dataclass(frozen=True)
class SimulatedScans:
    orchard: Orchard
    t_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    ranges: np.ndarray


@dataclass(frozen=True)
class RunPaths:
    root: Path
    scans_npz: Path
    scans_txt: Path | None
    bag: Path
    track_csv: Path
    truth_json: Path
    run_json: Path


def simulate_scans(config: RunConfig = RunConfig()) -> SimulatedScans:
    """The orchard and the LiDAR scans of one drive (no files)."""
    orchard = build_orchard(config.orchard)
    t = config.drive.times(config.mount.rate_hz, orchard.track_length_m)
    s = config.drive.distance(t)
    ranges = cast_scans(orchard, s, config.mount, config.errors)
    return SimulatedScans(orchard, t, s, config.drive.speed(t), ranges)


def truth_trees(orchard: Orchard, config: RunConfig, frame: LocalFrame) -> list[dict]:
    rows = orchard.rows
    out = []
    for i in np.flatnonzero(rows.row == 0):
        side = "right" if rows.side[i] > 0 else "left"
        present = bool(rows.present[i])
        e, n = along_to_local(rows.s_c[i], rows.side[i] * rows.y_c[i], config.bearing_deg)
        lat, lon = frame.to_latlon(e, n)
        if present:
            start, end = canopy_extent(rows, int(i))
            vol, sections = truth_volumes(rows, int(i), config.orchard.plane_height_m)
        else:
            start = end = None
            vol, sections = 0.0, (0.0, 0.0, 0.0)
        out.append({"side": side, "index": int(rows.index[i]), "present": present,
                    "start_m": start, "end_m": end, "center_along_m": float(rows.s_c[i]),
                    "lateral_m": float(rows.y_c[i]), "east_m": float(e), "north_m": float(n),
                    "lat_deg": float(lat), "lon_deg": float(lon),
                    "height_m": float(rows.height[i]) if present else 0.0,
                    "volume_m3": vol, "section_volumes_m3": list(sections)})
    return out


def simulate_run(config: RunConfig, out_dir: str | Path) -> RunPaths:
    """Simulate the drive and write the run folder; returns the paths written."""
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    sim = simulate_scans(config)
    m = config.mount
    frame = LocalFrame(config.origin_lat_deg, config.origin_lon_deg)

    npz = write_npz(root / "scans.npz", sim.t_s, sim.ranges, m.angle_min_rad, m.angle_increment_rad,
                    sim.distance_m, sim.speed_mps)
    txt = write_text(root / "scans.txt", sim.t_s, sim.ranges, m.angle_min_rad, m.angle_increment_rad,
                     sim.distance_m, sim.speed_mps) if config.text_log else None

    # GNSS: antenna above the LiDAR, fixes with RTK-grade noise, speed from the drive
    tg = config.drive.times(config.gnss_rate_hz, sim.orchard.track_length_m)
    along = config.drive.distance(tg)
    rng = np.random.default_rng(config.orchard.seed + 100)
    e, n = along_to_local(along, np.zeros_like(along), config.bearing_deg)
    e = e + rng.normal(0, config.gnss_noise_m, len(e))
    n = n + rng.normal(0, config.gnss_noise_m, len(n))
    lat, lon = frame.to_latlon(e, n)
    v = config.drive.speed(tg)
    b = np.deg2rad(config.bearing_deg)
    track = root / "track.csv"
    with track.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "east_m", "north_m", "lat_deg", "lon_deg", "speed_mps"])
        for row in zip(tg, e, n, lat, lon, v):
            w.writerow([f"{row[0]:.3f}", f"{row[1]:.4f}", f"{row[2]:.4f}", f"{row[3]:.9f}", f"{row[4]:.9f}",
                        f"{row[5]:.4f}"])

    bag = root / "bag"
    if bag.exists():
        for p in bag.iterdir():
            p.unlink()
        bag.rmdir()
    t0 = config.start_unix_s
    write_bag(bag, t0 + sim.t_s, sim.ranges, m.angle_min_rad, m.angle_increment_rad, m.range_min_m,
              m.range_max_m, m.rate_hz, fixes=(t0 + tg, lat, lon),
              velocity=(t0 + tg, v * np.sin(b), v * np.cos(b)), fix_sigma_m=config.gnss_noise_m)

    cfg = _jsonable(asdict(config))
    truth = root / "truth.json"
    trees = truth_trees(sim.orchard, config, frame)
    truth.write_text(json.dumps({"config": cfg, "plane_height_m": config.orchard.plane_height_m,
                                 "volume_definition": "canopy envelope: integral of 2*R(s,z) ds dz, "
                                 "R = lateral half-width about the tree centre line; sections split "
                                 "at thirds of plane_height_m", "trees": trees}, indent=1))
    run = root / "run.json"
    run.write_text(json.dumps({
        "format": "orchard-sprayer-run/1", "scans": int(len(sim.t_s)), "beams": int(m.beams),
        "duration_s": float(sim.t_s[-1]) if len(sim.t_s) else 0.0,
        "track_length_m": float(sim.orchard.track_length_m), "start_unix_s": t0,
        "time_base": "t_s from the first scan; bag stamps = start_unix_s + t_s",
        "local_frame": {"origin_lat_deg": config.origin_lat_deg, "origin_lon_deg": config.origin_lon_deg,
                        "utm_epsg": frame.epsg, "bearing_deg": config.bearing_deg,
                        "axes": "east_m, north_m: UTM grid metres from the origin"},
        "files": {"scans_npz": npz.name, "scans_txt": txt.name if txt else None, "bag": bag.name,
                  "track_csv": track.name, "truth_json": truth.name},
        "trees_present": {s: sum(1 for t in trees if t["side"] == s and t["present"]) for s in ("left", "right")},
        "config": cfg}, indent=1))
    return RunPaths(root, npz, txt, bag, track, truth, run)


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
