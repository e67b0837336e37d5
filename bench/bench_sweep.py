"""Lab sweep speed: `sprayer lagtest --sweep`'s grid (valve delays given to the compensation,
look-ahead, speed, task interval; default 162 points) with N passes per point.

    .venv/bin/python bench/bench_sweep.py [--engine matiec|python|numba] [--workers N] [--replications 6]

Prints the points, passes, wall time and passes per second; the MatIEC engine needs OPENPLC_SOURCE.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_plc.lab.parallel import default_workers  # noqa: E402
from sim_plc.lab.rig import ENGINES, PlcSpec  # noqa: E402
from sim_plc.lab.sweep import SweepGrid, best_point, run_sweep  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=ENGINES, default="matiec")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--replications", type=int, default=6)
    ap.add_argument("--out", type=Path, help="where sweep.csv / sweep_lag.png go (default: a temporary directory)")
    args = ap.parse_args()
    text = None
    if args.engine == "matiec":
        from sprayer.plcbuild.build import load_sources
        from sprayer.plcbuild.openplc import program_file
        text = program_file(load_sources())
    grid = SweepGrid(replications=args.replications)
    out = args.out or Path(tempfile.mkdtemp(prefix="sweep-"))
    done = [0]
    t0 = time.perf_counter()

    def tick(n):
        done[0] += n
        if done[0] % 100 < n:
            print(f"  {done[0]} / {grid.passes} passes, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    results = run_sweep(out, PlcSpec(args.engine, None, text), grid, workers=args.workers, progress=tick)
    wall = time.perf_counter() - t0
    best = best_point(results)
    print(f"{args.engine} engine, {args.workers} worker(s): {len(results)} points x {grid.replications} = "
          f"{grid.passes} passes in {wall:.1f} s ({grid.passes / wall:.1f} passes/s); floor 1,000 passes in "
          f"5 min: {'met' if wall * 1000 / grid.passes <= 300 else 'NOT met'}")
    if best is not None:
        p = best.point
        print(f"best point: open {p.open_delay_s:g} s, close {p.close_delay_s:g} s, look-ahead {p.lookahead_m:g} m, "
              f"{p.speed_kmh:g} km/h, {p.task_ms} ms: larger lag {best.worst_lag_m:.3f} m; written to {out}")


if __name__ == "__main__":
    main()
