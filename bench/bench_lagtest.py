"""Lab protocol speed: the full seed 001 protocol (3 speeds x 35 replications) on the real
sprayer program with a 1 ms PLC task, plant stepped every scan, on either engine and on
one or more processes.

    .venv/bin/python bench/bench_lagtest.py [--task-ms 1] [--replications 35] [--compensate]
        [--engine python|matiec|numba] [--workers N]

Prints wall time, simulated time, the simulated-time / real-time ratio and the cost of one
scan (PLC + plant + rig). The MatIEC engine needs OPENPLC_SOURCE.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_plc.lab.protocol import LagProtocol  # noqa: E402
from sim_plc.lab.rig import ENGINES, PlcSpec  # noqa: E402
from sim_plc.lab.run import lag_series  # noqa: E402
from sim_plc.plant.params import PlantParams  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task-ms", type=float, default=1.0, help="PLC task interval (default 1 ms)")
    ap.add_argument("--replications", type=int, default=35)
    ap.add_argument("--compensate", action="store_true", help="with look-ahead compensation on")
    ap.add_argument("--engine", choices=ENGINES, default="python")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()

    text = None
    if args.engine == "matiec":
        from sprayer.plcbuild.build import load_sources
        from sprayer.plcbuild.openplc import program_file
        text = program_file(load_sources())
    spec = PlcSpec(args.engine, args.task_ms, text)
    t0 = time.perf_counter()
    from sim_plc.lab.parallel import fresh_rig
    fresh_rig(spec, PlantParams(), 0)            # load (and compile) once; the workers fork from it
    t_load = time.perf_counter() - t0
    protocol = LagProtocol(replications=args.replications)
    t1 = time.perf_counter()
    series, sim, tick_s = lag_series(spec, PlantParams(), protocol, compensate=args.compensate, open_s=0.32,
                                     close_s=0.57, workers=args.workers)
    wall = time.perf_counter() - t1
    scans = round(sim / tick_s)
    passes = len(protocol.speeds_kmh) * protocol.replications
    print(f"{args.engine} engine, {args.workers} worker(s): program loaded in {t_load:.2f} s; PLC task {tick_s * 1000:g} ms")
    print(f"protocol: {passes} passes, {len(series.events)} papers, {scans:,} scans, "
          f"{sim:.1f} s simulated in {wall:.1f} s wall")
    print(f"simulated / real time: {sim / wall:.1f}x; {wall / scans * 1e6:.1f} us per scan (PLC + plant + rig, "
          f"wall / scans)")


if __name__ == "__main__":
    main()
