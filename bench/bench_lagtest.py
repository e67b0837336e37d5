"""Lab protocol speed: the full seed 001 protocol (3 speeds x 35 replications) on the real
sprayer program with a 1 ms PLC task, plant stepped every scan.

    .venv/bin/python bench/bench_lagtest.py [--task-ms 1] [--replications 35] [--compensate]

Issue 6 floor: 60 s or less on one core. Prints wall time, simulated time, the
simulated-time / real-time ratio and the cost of one scan (PLC + plant + rig).
"""
from __future__ import annotations

import argparse
import time

from sim_plc.lab.protocol import LagProtocol, run_lag_series
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.params import PlantParams


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task-ms", type=float, default=1.0, help="PLC task interval (default 1 ms)")
    ap.add_argument("--replications", type=int, default=35)
    ap.add_argument("--compensate", action="store_true", help="with look-ahead compensation on")
    args = ap.parse_args()

    t0 = time.perf_counter()
    plc = load_plc(args.task_ms)
    rig = LabRig(plc, PlantParams())
    t_load = time.perf_counter() - t0
    protocol = LagProtocol(replications=args.replications)
    sim0 = plc.time_s
    t1 = time.perf_counter()
    series = run_lag_series(rig, protocol, compensate=args.compensate, open_s=0.32, close_s=0.57)
    wall = time.perf_counter() - t1
    sim = plc.time_s - sim0
    scans = round(sim / plc.tick_s)
    passes = len(protocol.speeds_kmh) * protocol.replications
    print(f"program compiled and loaded in {t_load:.2f} s; PLC task {plc.tick_s * 1000:g} ms")
    print(f"protocol: {passes} passes, {len(series.events)} papers, {scans:,} scans, "
          f"{sim:.1f} s simulated in {wall:.1f} s wall")
    print(f"simulated / real time: {sim / wall:.1f}x; {wall / scans * 1e6:.1f} us per scan "
          f"(PLC + plant + rig); floor 60 s: {'met' if wall <= 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
