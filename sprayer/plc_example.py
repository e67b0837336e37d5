"""`sprayer plc example`: run plc/examples/demo.st on the soft PLC for a few simulated seconds."""
from __future__ import annotations

import sys
from pathlib import Path

DEMO_ST = Path(__file__).resolve().parents[1] / "plc" / "examples" / "demo.st"


def _scenario(t: float) -> tuple[bool, int]:
    """Scripted world at time t (s): canopy in view, pressure in 1/1000 bar."""
    canopy = 0.5 <= t < 1.5 or 2.5 <= t < 2.7
    pressure = 0 if t < 0.2 else 2500 if t < 2.0 else 1200 if t < 2.4 else 2500
    return canopy, pressure


def run_demo(path: Path = DEMO_ST, seconds: float = 3.2, out=sys.stdout) -> list[tuple]:
    from sim_plc.runtime import SoftPLC
    plc = SoftPLC.from_files([path])
    set_canopy, _ = plc.accessor("%IX0.0")[1], None
    set_pulse = plc.accessor("%IX0.1")[1]
    set_pressure = plc.accessor("%IW0")[1]
    get_valve = plc.accessor("%QX0.0")[0]
    get_ok = plc.accessor("instance0.guard.ok")[0]
    get_pulses = plc.accessor("%MD0")[0]
    rows, last = [], None
    steps = int(round(seconds / plc.tick_s))
    print(f"soft PLC demo: {path.name}, tick {plc.tick_ms} ms, {seconds:.1f} s simulated", file=out)
    print(f"{'t [s]':>6} {'canopy':>6} {'p [bar]':>7} {'p ok':>5} {'valve':>5} {'pulses':>6}", file=out)
    for k in range(steps):
        t = k * plc.tick_s
        canopy, pressure = _scenario(t)
        set_canopy(canopy)
        set_pressure(pressure)
        set_pulse(get_valve() and k % 4 < 2)     # the flowmeter pulses while liquid flows
        plc.scan(1)
        row = (canopy, pressure / 1000.0, bool(get_ok()), bool(get_valve()), int(get_pulses()))
        if row[:4] != last or k == steps - 1:      # print when an input or output switches
            print(f"{t:6.2f} {row[0]!s:>6} {row[1]:7.2f} {row[2]!s:>5} {row[3]!s:>5} {row[4]:>6}", file=out)
            rows.append((round(t, 3),) + row)
            last = row[:4]
    print("valve = canopy (held 0.3 s by a TOF) AND pressure >= 1.5 bar for 0.2 s (TON); "
          "pulses counted by a CTU into %MD0", file=out)
    if plc.fault:
        print(f"FAULT: {plc.fault}", file=out)
    return rows


def cmd(args) -> int:
    run_demo(Path(args.file) if args.file else DEMO_ST, args.seconds)
    return 0


def register(sub) -> None:
    p = sub.add_parser("example", help="a small example program: a boom section with canopy sensor and pressure cutoff")
    p.add_argument("--file", default=None, help="ST program (default: plc/examples/demo.st)")
    p.add_argument("--seconds", type=float, default=3.2, help="simulated seconds")
    p.set_defaults(func=cmd)
