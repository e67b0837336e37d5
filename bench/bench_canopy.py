"""Canopy pipeline speed: bulk scans/s over a long simulated log, and per-scan streaming latency.

    .venv/bin/python bench/bench_canopy.py [--trees 300] [--speed-kmh 6] [--repeat 3]

Floors from issue 4: 20,000 scans/s offline on one core, p99 < 2 ms per scan streaming.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from gateway.canopy.pipeline import StreamingCanopy, process_log
from gateway.lidar.scan import ScanLog
from sim_plc.orchard.model import OrchardConfig
from sim_plc.orchard.run import RunConfig, simulate_scans
from sim_plc.orchard.track import Drive


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trees", type=int, default=300, help="trees per row of the simulated orchard")
    ap.add_argument("--speed-kmh", type=float, default=6.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stream-scans", type=int, default=5000)
    args = ap.parse_args()

    t0 = time.perf_counter()
    cfg = replace(RunConfig(), orchard=replace(OrchardConfig(), trees=args.trees),
                  drive=Drive(speed_kmh=args.speed_kmh))
    sim = simulate_scans(cfg)
    t_sim = time.perf_counter() - t0
    log = ScanLog(sim.t_s, sim.ranges, cfg.mount.angle_min_rad, cfg.mount.angle_increment_rad,
                  sim.distance_m, sim.speed_mps)
    n = len(log)
    print(f"simulated log: {n} scans x {log.beams} beams ({sim.distance_m[-1]:.0f} m, {args.trees} trees/row) "
          f"ray-cast in {t_sim:.1f} s ({n / t_sim:,.0f} scans/s)")
    print(f"cpu: {os.cpu_count()} core(s) visible; numpy {np.__version__}; one process, one thread of work")

    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        result = process_log(log)
        best = min(best, time.perf_counter() - t0)
    trees = len(result.trees)
    print(f"offline (whole array): {n / best:,.0f} scans/s  ({best * 1e3:.0f} ms for {n} scans, {trees} trees)"
          f"  floor 20,000 scans/s: {'ok' if n / best >= 20000 else 'BELOW'}")

    m = min(args.stream_scans, n)
    stream = StreamingCanopy(log.beams, log.angle_min, log.angle_increment)
    lat = np.empty(m)
    found = 0
    for k in range(m):
        t0 = time.perf_counter()
        found += len(stream.push(float(log.t_s[k]), log.ranges[k], float(log.distance_m[k])))
        lat[k] = time.perf_counter() - t0
    p50, p90, p99, pmax = np.percentile(lat, [50, 90, 99, 100]) * 1e6
    print(f"streaming (scan by scan, {m} scans, {found} trees): p50 {p50:.0f} us, p90 {p90:.0f} us, "
          f"p99 {p99:.0f} us, max {pmax:.0f} us  floor p99 < 2000 us: {'ok' if p99 < 2000 else 'ABOVE'}")


if __name__ == "__main__":
    main()
