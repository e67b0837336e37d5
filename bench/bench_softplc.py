"""Soft-PLC speed: microseconds per scan and simulated/real time for plc/examples/bench.st.

    .venv/bin/python bench/bench_softplc.py [--scans N] [--file FILE.st]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_plc.runtime import SoftPLC  # noqa: E402
from sim_plc.st import ast as A  # noqa: E402


def count_statements(stmts, expand: bool = False) -> int:
    """Statements in a body; with expand, as executed per scan: FB calls count their body, FOR loops
    with literal bounds count each iteration, IF/CASE count every branch (an upper bound)."""
    n = 0
    for s in stmts:
        n += 1
        if isinstance(s, A.If):
            n += sum(count_statements(b, expand) for _, b in s.branches) + count_statements(s.else_body or [], expand)
        elif isinstance(s, A.Case):
            n += sum(count_statements(c.body, expand) for c in s.clauses) + count_statements(s.else_body or [], expand)
        elif isinstance(s, A.For):
            reps = 1
            if expand and isinstance(s.start, A.Literal) and isinstance(s.end, A.Literal):
                reps = abs(s.end.value - s.start.value) + 1
            n += reps * count_statements(s.body, expand)
        elif isinstance(s, (A.While, A.Repeat)):
            n += count_statements(s.body, expand)
        elif expand and isinstance(s, A.CallStmt) and s.call.sym is not None and s.call.sym.kind == "fb":
            n += count_statements(s.call.sym.pou.pou.body, expand)
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", default=str(ROOT / "plc" / "examples" / "bench.st"))
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    t0 = time.perf_counter()
    plc = SoftPLC.from_files([args.file])
    t_compile = time.perf_counter() - t0
    user = [p for p in plc.model.pous.values() if not p.builtin]
    n_stmts = sum(count_statements(p.pou.body) for p in user)
    n_exec = sum(count_statements(i.pou.pou.body, expand=True) for i in plc.model.instances)
    set_p = plc.accessor("%IW0")[1]
    set_auto = plc.accessor("%IX0.0")[1]
    set_p(8000)
    set_auto(True)
    plc.scan(10)
    per_scan = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        plc.scan(args.scans)
        per_scan.append((time.perf_counter() - t) / args.scans)
    if plc.fault:
        print(f"FAULT: {plc.fault}")
        return 1
    best, med = min(per_scan), statistics.median(per_scan)
    # a plant model touching the PLC every scan through pre-resolved accessors
    get_v = plc.accessor("%QX0.0")[0]
    t = time.perf_counter()
    for k in range(args.scans):
        set_p(8000 + (k & 255))
        get_v()
        plc.scan(1)
    with_plant = (time.perf_counter() - t) / args.scans
    print(f"program: {Path(args.file).name}, {n_stmts} statements in {len(user)} POUs "
          f"(<= {n_exec} executed per scan, FB bodies and FOR iterations included), tick {plc.tick_ms} ms, "
          f"compile {t_compile * 1000:.0f} ms")
    print(f"us/scan: median {med * 1e6:.1f}, best {best * 1e6:.1f} ({args.repeats} x {args.scans} scans)")
    print(f"us/scan with per-scan set/get/scan(1) calls: {with_plant * 1e6:.1f}")
    print(f"simulated/real time at the {plc.tick_ms} ms task: {plc.tick_s / med:.1f}x "
          f"(1e6 scans of this program: {med * 1e6:.0f} s)")
    print(f"check: total_l = {float(plc.get('instance0.total_l')):.4f} l, valve0 = {plc.get('%QX0.0')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
