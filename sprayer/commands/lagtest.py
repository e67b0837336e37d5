"""`sprayer lagtest`: seed 001's delay / spatial-lag protocol and consumption trial on the soft PLC,
or (--sweep) a grid of the program's settings, speeds and task intervals."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

QUICK_REPLICATIONS = 4


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a comma-separated list of numbers") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("lagtest", help="lab delay / spatial-lag protocol (seed 001) on the soft PLC",
                              description=__doc__)
    p.add_argument("--out", type=Path, required=True, help="directory for CSV, Markdown tables and PNG plots")
    p.add_argument("--quick", action="store_true",
                   help=f"a small run for CI: {QUICK_REPLICATIONS} replications per speed, 1 consumption replication")
    p.add_argument("--replications", type=int, help="replications per speed (default 35, the seed's; sweep: 4 per point)")
    p.add_argument("--consumption-reps", type=int, help="consumption trial replications (default 5, 0 = skip)")
    p.add_argument("--seed", type=int, default=2019, help="random seed of the plant (default 2019)")
    p.add_argument("--task-ms", type=float, help="PLC task interval in ms (default: the program's own)")
    p.add_argument("--engine", choices=("python", "matiec", "numba"), default="python",
                   help="the soft PLC (python, default), the program as MatIEC compiles it (needs OPENPLC_SOURCE), "
                        "or the soft PLC's code compiled by numba (needs numba)")
    p.add_argument("--workers", type=int, help="processes (default: one per core)")
    g = p.add_argument_group("sweep (--sweep): comma-separated values per axis")
    g.add_argument("--sweep", action="store_true", help="run the grid instead of the protocol")
    g.add_argument("--open-s", type=_floats, help="valve opening delays given to the compensation (s)")
    g.add_argument("--close-s", type=_floats, help="valve closing delays given to the compensation (s)")
    g.add_argument("--lookahead-m", type=_floats, help="look-ahead distances of the sensors (m)")
    g.add_argument("--speeds-kmh", type=_floats, help="forward speeds (km/h)")
    g.add_argument("--tasks-ms", type=_floats, help="PLC task intervals (ms)")
    p.set_defaults(func=run)


def _spec(args):
    from sim_plc.lab.rig import PlcSpec
    text = None
    if args.engine == "matiec":
        from sprayer.plcbuild.build import load_sources
        from sprayer.plcbuild.openplc import program_file
        text = program_file(load_sources())
    return PlcSpec(args.engine, args.task_ms, text)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim_plc.lab.parallel import default_workers
    from sim_plc.plant.params import ParamError

    workers = args.workers if args.workers is not None else default_workers()
    try:
        if workers < 1:
            raise ParamError(f"--workers = {workers}: must be >= 1")
        spec = _spec(args)
        if args.sweep:
            return _sweep(args, spec, workers)
        from sim_plc.lab.protocol import LagProtocol
        from sim_plc.lab.run import passes_needed, run_lab
        reps = args.replications or (QUICK_REPLICATIONS if args.quick else 35)
        cons = args.consumption_reps if args.consumption_reps is not None else (1 if args.quick else 5)
        if cons < 0:
            raise ParamError(f"--consumption-reps = {cons}: must be >= 0")
        protocol = LagProtocol(replications=reps, seed=args.seed)
        with tqdm(total=passes_needed(protocol, cons), unit="pass", file=sys.stderr, desc="lagtest") as bar:
            result = run_lab(args.out, protocol, consumption_reps=cons, plc=spec, workers=workers,
                             progress=bar.update)
    except (ParamError, FileNotFoundError) as exc:
        print(f"sprayer lagtest: {exc}", file=sys.stderr)
        return 2
    print(result.tables_md)
    print(f"wrote {args.out}/tables.md, lag_events.csv, consumption.csv, lag_per_speed.png, timeline_*.png; "
          f"{result.sim_s:.0f} s simulated in {result.wall_s:.1f} s ({spec.engine} engine, {workers} workers)")
    return 0


def _sweep(args, spec, workers: int) -> int:
    import time

    from tqdm import tqdm

    from sim_plc.lab.sweep import SweepGrid, best_point, run_sweep

    given = {"open_delay_s": args.open_s, "close_delay_s": args.close_s, "lookahead_m": args.lookahead_m,
             "speed_kmh": args.speeds_kmh, "task_ms": args.tasks_ms}
    kw = {k: v for k, v in given.items() if v is not None}
    if "task_ms" in kw:
        kw["task_ms"] = tuple(int(x) if float(x).is_integer() else x for x in kw["task_ms"])
    elif args.task_ms is not None:
        kw["task_ms"] = (int(args.task_ms) if float(args.task_ms).is_integer() else args.task_ms,)
    if args.replications is not None:
        kw["replications"] = args.replications
    grid = SweepGrid(**kw)
    t0 = time.perf_counter()
    with tqdm(total=grid.passes, unit="pass", file=sys.stderr, desc="sweep") as bar:
        results = run_sweep(args.out, spec, grid, seed=args.seed, workers=workers, progress=bar.update)
    best = best_point(results)
    print(f"{len(results)} points x {grid.replications} passes = {grid.passes} passes in "
          f"{time.perf_counter() - t0:.1f} s ({spec.engine} engine, {workers} workers)")
    if best is not None:
        p = best.point
        print(f"best (smallest larger lag, {best.worst_lag_m:.3f} m: start {best.start_lag_m:+.3f} m, stop "
              f"{best.stop_lag_m:+.3f} m): open {p.open_delay_s:g} s, close {p.close_delay_s:g} s, look-ahead "
              f"{p.lookahead_m:g} m, {p.speed_kmh:g} km/h, task {p.task_ms} ms")
    print(f"wrote {args.out}/sweep.csv, sweep_lag.png")
    return 0
