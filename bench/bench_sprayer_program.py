"""The sprayer program itself in the soft PLC: microseconds per scan in each
mode, with the inputs moving (canopy coming and going, LiDAR data changing).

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


def measure(mode: int, source: int, scans: int, repeats: int) -> tuple[float, float]:
    plc = load_sprayer()
    addr = {v.path.split(".", 1)[1]: v.address for v in plc.located()}
    for name, value in (("di_main_switch", True), ("di_estop_ok", True), ("ai_pressure", ma_raw(3.0, 10.0)),
                        ("ai_flow", ma_raw(500.0, 1000.0)), ("ai_height_left", volt_raw(2.3, 5.0)),
                        ("ai_height_right", volt_raw(2.3, 5.0))):
        plc.set(addr[name], value)
    for name, value in (("cmd_mode", mode), ("cmd_source", source), ("cmd_speed_mps", 1.67),
                        ("cfg_sensor_ahead_m", 1.0), ("cfg_lidar_ahead_m", 1.0), ("cmd_compensate", 1),
                        ("cfg_valve_open_s", 0.3), ("cfg_valve_close_s", 0.5)):
        plc.set(addr[name], value)
    set_opt = plc.accessor(addr["ai_optical_left"])[1]
    near, far = volt_raw(1.0, 3.0), volt_raw(3.0, 3.0)
    set_hb = plc.accessor(addr["gw_heartbeat"])[1]
    set_mask = plc.accessor(addr["lidar_mask_right"])[1]
    set_rate = plc.accessor(addr["lidar_rate_right_2"])[1]
    plc.advance(1.0)
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for k in range(scans):
            if k % 3 == 0:                     # the gateway at about 33 Hz
                set_hb(k & 0xFFFF)
                set_mask(0x1F if (k // 90) % 2 else 0x06)
                set_rate(40.0 + (k % 60))
            set_opt(near if (k // 70) % 2 else far)      # a tree every 1.4 s
            plc.scan(1)
        runs.append((time.perf_counter() - t) / scans)
    if plc.fault:
        raise SystemExit(f"FAULT: {plc.fault}")
    return statistics.median(runs), min(runs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"sprayer program (plc/lib + plc/openplc/sprayer_main.st), {args.repeats} x {args.scans} scans per mode")
    for label, mode, source in (("conventional", 1, 1), ("sensor, optical", 2, 1), ("sensor, LiDAR", 2, 0)):
        med, best = measure(mode, source, args.scans, args.repeats)
        print(f"{label:16s} us/scan: median {med * 1e6:6.1f}, best {best * 1e6:6.1f}  "
              f"({0.010 / med:5.0f}x real time at the 10 ms task)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
