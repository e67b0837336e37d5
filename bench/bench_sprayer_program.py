"""The sprayer program itself in the soft PLC: microseconds per scan in each
mode, with the inputs moving (canopy coming and going, LiDAR data changing),
on the python engine and on the numba engine (the same generated code
compiled by numba, driven scan by scan from Python as the lab drives it);
where OPENPLC_SOURCE is set, the same program and inputs as MatIEC compiles
it for OpenPLC (-O0, the reference engine) beside them, in the same run.

    .venv/bin/python bench/bench_sprayer_program.py [--scans N]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_plc.plant.signals import ma_raw, volt_raw  # noqa: E402
from sim_plc.program import load_sprayer  # noqa: E402


def inputs(mode: int, source: int) -> list[tuple[str, object]]:
    return [("di_main_switch", True), ("di_estop_ok", True), ("ai_pressure", ma_raw(3.0, 10.0)),
            ("ai_flow", ma_raw(500.0, 1000.0)), ("ai_height_left", volt_raw(2.3, 5.0)),
            ("ai_height_right", volt_raw(2.3, 5.0)), ("cmd_mode", mode), ("cmd_source", source),
            ("cmd_speed_mps", 1.67), ("cfg_sensor_ahead_m", 1.0), ("cfg_lidar_ahead_m", 1.0),
            ("cmd_compensate", 1), ("cfg_valve_open_s", 0.3), ("cfg_valve_close_s", 0.5),
            ("cfg_dose_l_m3", 0.033), ("cfg_nozzle_flow_lps", 0.025), ("cfg_nozzle_ref_bar", 1.72)]


NEAR, FAR = volt_raw(1.0, 3.0), volt_raw(3.0, 3.0)


def moving(k: int) -> list[tuple[str, object]]:
    """What changes in scan k: the gateway at about 33 Hz, a tree every 1.4 s."""
    out = [("ai_optical_left", NEAR if (k // 70) % 2 else FAR)]
    if k % 3 == 0:
        out += [("gw_heartbeat", k & 0xFFFF), ("lidar_mask_right", 0x1F if (k // 90) % 2 else 0x06),
                ("lidar_area_right_2", 0.2 + 0.005 * (k % 60))]
    return out


def measure(mode: int, source: int, scans: int, repeats: int, engine: str = "python") -> tuple[float, float]:
    plc = load_sprayer()
    if engine == "numba":
        from sim_plc.runtime.jit import NumbaPLC
        plc = NumbaPLC(plc)
    addr = {v.path.split(".", 1)[1]: v.address for v in plc.located()}
    for name, value in inputs(mode, source):
        plc.set(addr[name], value)
    setters = {n: plc.accessor(addr[n])[1] for n in ("ai_optical_left", "gw_heartbeat", "lidar_mask_right",
                                                       "lidar_area_right_2")}
    plan = [moving(k) for k in range(scans)]
    plc.advance(1.0)
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for changes in plan:
            for name, value in changes:
                setters[name](value)
            plc.scan(1)
        runs.append((time.perf_counter() - t) / scans)
    if plc.fault:
        raise SystemExit(f"FAULT: {plc.fault}")
    return statistics.median(runs), min(runs)


def measure_matiec(tc, text: str, addr: dict, mode: int, source: int, scans: int, repeats: int):
    """The same scans in the MatIEC-compiled C, the whole trace in one call (no Python per scan)."""
    from sim_plc.matiec.engine import ReferencePLC
    ref = ReferencePLC.build(tc, text, "sprayer.st")
    for name, value in inputs(mode, source):
        ref.set(addr[name], value)
    ref.scan(100)
    events = [(k, addr[n], v) for k in range(scans) for n, v in moving(k)]
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        ref.run_trace(events, scans)
        runs.append((time.perf_counter() - t) / scans)
    return statistics.median(runs), min(runs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"sprayer program (plc/lib + plc/openplc/sprayer_main.st), {args.repeats} x {args.scans} scans per mode")
    from sim_plc.matiec import toolchain
    reason = toolchain.unavailable_reason()
    tc = None if reason else toolchain.ensure()
    from sim_plc.runtime.jit import available
    numba_reason = available()
    if tc is not None:
        from sprayer.plcbuild.build import load_sources
        from sprayer.plcbuild.openplc import program_file
        text = program_file(load_sources())
        addr = {v.path.split(".", 1)[1]: v.address for v in load_sprayer().located()}
    for label, mode, source in (("conventional", 1, 1), ("sensor, optical", 2, 1), ("sensor, LiDAR", 2, 0)):
        med, best = measure(mode, source, args.scans, args.repeats)
        line = (f"{label:16s} python engine us/scan: median {med * 1e6:6.1f}, best {best * 1e6:6.1f}  "
                f"({0.010 / med:5.0f}x real time at the 10 ms task)")
        if numba_reason is None:
            nmed, nbest = measure(mode, source, args.scans, args.repeats, "numba")
            line += f" | numba engine: median {nmed * 1e6:5.2f}, best {nbest * 1e6:5.2f} ({med / nmed:4.1f}x faster)"
        if tc is not None:
            cmed, cbest = measure_matiec(tc, text, addr, mode, source, args.scans, args.repeats)
            line += f" | MatIEC C (-O0): median {cmed * 1e6:5.2f}, best {cbest * 1e6:5.2f} ({med / cmed:4.0f}x faster)"
        print(line)
    if tc is None:
        print(f"MatIEC C: not measured ({reason})")
    if numba_reason is not None:
        print(f"numba engine: not measured ({numba_reason})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
