"""`sprayer lagtest`: seed 001's delay / spatial-lag protocol and consumption trial on the soft PLC."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

QUICK_REPLICATIONS = 4


def register(subparsers) -> None:
    p = subparsers.add_parser("lagtest", help="lab delay / spatial-lag protocol (seed 001) on the soft PLC",
                              description=__doc__)
    p.add_argument("--out", type=Path, required=True, help="directory for CSV, Markdown tables and PNG plots")
    p.add_argument("--quick", action="store_true",
                   help=f"a small run for CI: {QUICK_REPLICATIONS} replications per speed, 1 consumption replication")
    p.add_argument("--replications", type=int, help="replications per speed (default 35, the seed's)")
    p.add_argument("--consumption-reps", type=int, help="consumption trial replications (default 5, 0 = skip)")
    p.add_argument("--seed", type=int, default=2019, help="random seed of the plant (default 2019)")
    p.add_argument("--task-ms", type=float, help="PLC task interval in ms (default: the program's own)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim_plc.lab.protocol import LagProtocol
    from sim_plc.lab.run import passes_needed, run_lab
    from sim_plc.plant.params import ParamError

    reps = args.replications or (QUICK_REPLICATIONS if args.quick else 35)
    cons = args.consumption_reps if args.consumption_reps is not None else (1 if args.quick else 5)
    try:
        if cons < 0:
            raise ParamError(f"--consumption-reps = {cons}: must be >= 0")
        protocol = LagProtocol(replications=reps, seed=args.seed)
        with tqdm(total=passes_needed(protocol, cons), unit="pass", file=sys.stderr, desc="lagtest") as bar:
            result = run_lab(args.out, protocol, consumption_reps=cons, task_ms=args.task_ms, progress=bar.update)
    except (ParamError, FileNotFoundError) as exc:
        print(f"sprayer lagtest: {exc}", file=sys.stderr)
        return 2
    print(result.tables_md)
    print(f"wrote {args.out}/tables.md, lag_events.csv, consumption.csv, lag_per_speed.png, timeline_*.png; "
          f"{result.sim_s:.0f} s simulated in {result.wall_s:.1f} s")
    return 0
