"""The plain scan log formats, for anyone without ROS: NPZ and text.

NPZ (numpy.savez), keys:
  format           "orchard-sprayer-scans/1"
  t_s              (scans,) float64, scan times (s)
  ranges           (scans, beams) float32, metres, 0 = no return
  angle_min        scalar, rad, angle of beam 0 from the sensor's x axis (+ towards the y axis)
  angle_increment  scalar, rad
  distance_m       (scans,) float64, odometry along the track (optional if speed_mps is there)
  speed_mps        (scans,) float64, ground speed (optional)

Text (UTF-8), one scan per line:
  # orchard-sprayer scans v1
  # angle_min_rad -2.356194 angle_increment_rad 0.004363323 beams 1081
  # t_s distance_m speed_mps r_0 ... r_{beams-1}
  0.0000 0.0000 1.6667 0.000 2.345 ...
Lines starting with # are comments after the two header lines; "nan" stands
for an unknown distance or speed.

A scan whose record is corrupt (wrong beam count, not a number, negative or
non-finite range, time going backwards) is skipped and counted; a file that
cannot be read at all is refused with a message naming the file and record.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from gateway.lidar.scan import ScanLog, distance_from_speed

NPZ_FORMAT = "orchard-sprayer-scans/1"
TEXT_MAGIC = "# orchard-sprayer scans v1"
MAX_PROBLEMS = 20


class LogError(ValueError):
    """A log that cannot be read at all."""


def finish_log(path: Path, t: np.ndarray, ranges: np.ndarray, angle_min: float, angle_inc: float,
            distance: np.ndarray | None, speed: np.ndarray | None, skipped: int,
            problems: list[str]) -> ScanLog:
    """Drop records out of time order (corrupt), derive odometry from speed if needed."""
    good = np.ones(len(t), bool)
    if len(t):
        run_max = np.maximum.accumulate(np.where(np.isfinite(t), t, -np.inf))
        good[1:] = (t[1:] > run_max[:-1]) & np.isfinite(t[1:])
        good[0] = np.isfinite(t[0])
        for i in np.flatnonzero(~good)[:MAX_PROBLEMS - len(problems)]:
            problems.append(f"{path}: record {i}: time {t[i]} does not follow the previous scans")
        skipped += int((~good).sum())
    t, ranges = t[good], ranges[good]
    distance = distance[good] if distance is not None else None
    speed = speed[good] if speed is not None else None
    if distance is not None and np.isnan(distance).any():
        distance = None
    if distance is None and speed is not None and not np.isnan(speed).any():
        distance = distance_from_speed(t, speed)
    return ScanLog(t, ranges, angle_min, angle_inc, distance, speed, skipped, str(path), problems)


def _bad_ranges(ranges: np.ndarray) -> np.ndarray:
    return ~np.isfinite(ranges).all(axis=1) | (ranges < 0).any(axis=1)


def read_npz(path: str | Path) -> ScanLog:
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        raise LogError(f"{path}: not a readable NPZ scan log ({e})") from e
    with z:
        if "format" in z.files and str(z["format"]) != NPZ_FORMAT:
            raise LogError(f"{path}: NPZ format {str(z['format'])!r}, this reader knows {NPZ_FORMAT!r}")
        missing = [k for k in ("t_s", "ranges", "angle_min", "angle_increment") if k not in z.files]
        if missing:
            raise LogError(f"{path}: NPZ scan log lacks {', '.join(missing)}")
        try:
            t = np.asarray(z["t_s"], float)
            ranges = np.asarray(z["ranges"], np.float32)
            angle_min, angle_inc = float(z["angle_min"]), float(z["angle_increment"])
            distance = np.asarray(z["distance_m"], float) if "distance_m" in z.files else None
            speed = np.asarray(z["speed_mps"], float) if "speed_mps" in z.files else None
        except (ValueError, zipfile.BadZipFile, OSError) as e:
            raise LogError(f"{path}: NPZ member unreadable ({e})") from e
    if ranges.ndim != 2 or len(t) != len(ranges):
        raise LogError(f"{path}: ranges must be scans x beams with one t_s per scan "
                       f"(got {ranges.shape} and {t.shape})")
    for name, arr in (("distance_m", distance), ("speed_mps", speed)):
        if arr is not None and arr.shape != t.shape:
            raise LogError(f"{path}: {name} has {arr.shape}, expected {t.shape}")
    bad = _bad_ranges(ranges)
    problems = [f"{path}: record {i}: negative or non-finite range" for i in np.flatnonzero(bad)[:MAX_PROBLEMS]]
    keep = ~bad
    return finish_log(path, t[keep], ranges[keep], angle_min, angle_inc,
                   distance[keep] if distance is not None else None,
                   speed[keep] if speed is not None else None, int(bad.sum()), problems)


def read_text(path: str | Path) -> ScanLog:
    path = Path(path)
    try:
        f = path.open("r", encoding="utf-8", errors="strict")
    except OSError as e:
        raise LogError(f"{path}: cannot open ({e})") from e
    with f:
        try:
            first, second = f.readline().strip(), f.readline().strip()
        except UnicodeDecodeError as e:
            raise LogError(f"{path}:1: not a UTF-8 text scan log") from e
        if first != TEXT_MAGIC:
            raise LogError(f"{path}:1: expected {TEXT_MAGIC!r}, found {first[:40]!r}")
        head = second.lstrip("#").split()
        try:
            meta = dict(zip(head[0::2], head[1::2]))
            angle_min, angle_inc = float(meta["angle_min_rad"]), float(meta["angle_increment_rad"])
            beams = int(meta["beams"])
        except (KeyError, ValueError) as e:
            raise LogError(f"{path}:2: header needs angle_min_rad, angle_increment_rad and beams ({e})") from e
        rows: list[np.ndarray] = []
        problems: list[str] = []
        skipped = 0
        for lineno, line in enumerate(f, start=3):
            if not line.strip() or line.startswith("#"):
                continue
            try:
                vals = np.array(line.split(), float)
            except ValueError:
                vals = None
            if vals is None or len(vals) != beams + 3 or not np.isfinite(vals[0]) \
                    or not np.isfinite(vals[3:]).all() or (vals[3:] < 0).any():
                skipped += 1
                if len(problems) < MAX_PROBLEMS:
                    n = "unparsable" if vals is None else f"{len(vals) - 3} ranges (expected {beams}) or bad values"
                    problems.append(f"{path}:{lineno}: corrupt scan record: {n}")
                continue
            rows.append(vals)
    if not rows:
        data = np.zeros((0, beams + 3))
    else:
        data = np.stack(rows)
    return finish_log(path, data[:, 0], data[:, 3:].astype(np.float32), angle_min, angle_inc,
                   data[:, 1], data[:, 2], skipped, problems)
