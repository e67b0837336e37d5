"""A track as CSV (t_s, lat_deg, lon_deg[, speed_mps]): what a simulated run writes as track.csv."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from gateway.gnss.fix import Fix

REQUIRED = ("t_s", "lat_deg", "lon_deg")


def read_track_csv(path: str | Path) -> tuple[list[Fix], int]:
    """Fixes of a track CSV and how many rows were refused (unreadable or out of range)."""
    path = Path(path)
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: track CSV lacks column(s) {', '.join(missing)}")
        fixes, bad = [], 0
        for row in reader:
            try:
                t, lat, lon = float(row["t_s"]), float(row["lat_deg"]), float(row["lon_deg"])
                speed = float(row["speed_mps"]) if row.get("speed_mps") not in (None, "") else None
            except ValueError:
                bad += 1
                continue
            if not (math.isfinite(t) and abs(lat) <= 90.0 and abs(lon) <= 180.0):
                bad += 1
                continue
            fixes.append(Fix(t_s=t, lat_deg=lat, lon_deg=lon, speed_mps=speed))
    return fixes, bad
