"""The whole sprayer program in the soft PLC and as MatIEC compiles it for OpenPLC,
every located variable compared after every scan: scripted scenarios and random inputs.
Inputs are written by address, as OpenPLC's I/O image and the gateway's Modbus writes are."""
from __future__ import annotations

import math
import random

from sim_plc.matiec.differential import compare
from sim_plc.plant.signals import ma_counts, volt_counts
from sprayer.plcbuild.build import load_sources
from sprayer.plcbuild.openplc import program_file

SCAN_S = 0.01                   # the program's 10 ms task
IO = {"main": "%IX0.0", "estop_ok": "%IX0.1", "mode_sensor": "%IX0.2", "pressure": "%IW0", "flow": "%IW1",
      "opt_l": "%IW2", "opt_r": "%IW3", "h_l": "%IW4", "h_r": "%IW5", "mode": "%MW0", "source": "%MW1",
      "comp": "%MW2", "hb": "%MW3", "mask_l": "%MW4", "mask_r": "%MW5", "speed": "%MD0", "sensor_ahead": "%MD1",
      "lidar_ahead": "%MD2", "open_s": "%MD3", "close_s": "%MD4", "log_req": "%MD5",
      "dose": "%MD16", "nozzle_lps": "%MD17", "nozzle_bar": "%MD18"}
AREAS = [f"%MD{6 + k}" for k in range(10)]       # LiDAR canopy cross-sections, m2


def bar(p: float) -> int:
    return ma_counts(4.0 + 16.0 * p / 10.0)


def lph(q: float) -> int:
    return ma_counts(4.0 + 16.0 * q / 1000.0)


def metres(d: float | None, full: float) -> int:
    return volt_counts(10.0 if d is None else d / full * 10.0)


class Script:
    """A timeline of input writes; `hold` lets scans pass, with the gateway's heartbeat ticking."""

    def __init__(self):
        self.events: list[tuple[int, str, object]] = []
        self.scan = 0
        self.hb = 0
        self.beating = True
        self.log_seq = 0

    def set(self, **values) -> "Script":
        for k, v in values.items():
            self.events.append((self.scan, IO[k], v))
        return self

    def areas(self, left: list[float], right: list[float]) -> "Script":
        for addr, v in zip(AREAS, left + right):
            self.events.append((self.scan, addr, v))
        return self

    def hold(self, seconds: float, read_log: bool = False) -> "Script":
        for _ in range(round(seconds / SCAN_S)):
            if self.beating and self.scan % 10 == 0:
                self.hb = (self.hb + 1) % 65536
                self.events.append((self.scan, IO["hb"], self.hb))
            if read_log and self.scan % 7 == 0:
                self.log_seq += 1
                self.events.append((self.scan, IO["log_req"], self.log_seq))
            self.scan += 1
        return self

    def ready(self, mode: int) -> "Script":
        self.set(main=True, estop_ok=True, mode=mode, speed=6.0 / 3.6, pressure=bar(3.0), flow=lph(400.0),
                 dose=0.033, nozzle_lps=0.025, nozzle_bar=1.72,
                 opt_l=metres(None, 3.0), opt_r=metres(None, 3.0), h_l=metres(2.0, 5.0), h_r=metres(1.2, 5.0))
        return self.hold(1.0)


def sprayer_text() -> str:
    return program_file(load_sources())


def assert_same(openplc, script: Script, name: str):
    report = compare(openplc, sprayer_text(), script.events, script.scan, name)
    assert report.differences == 0, report.summary()
    return report


def tree_row(s: Script, kmh: float, trees: int, side: str = "opt_l", gap_m: float = 1.0, crown_m: float = 1.6):
    """Trees passing the optical sensor at kmh: canopy at 1.2 m, gaps out of range."""
    v = kmh / 3.6
    s.set(speed=v)
    for _ in range(trees):
        s.set(**{side: metres(1.2, 3.0)}).hold(crown_m / v)
        s.set(**{side: metres(None, 3.0)}).hold(gap_m / v)


def test_pressure_cutoff_dips_wire_break_and_estop(openplc):
    s = Script().ready(mode=1)
    s.set(pressure=bar(1.4)).hold(0.1)           # a dip shorter than the 200 ms debounce
    s.set(pressure=bar(3.0)).hold(0.5)
    s.set(pressure=bar(1.2)).hold(0.6)           # below 1.5 bar: injection stops
    s.set(pressure=bar(1.55)).hold(0.6)          # inside the hysteresis: stays stopped
    s.set(pressure=bar(2.0)).hold(1.0)           # above 1.6 bar for 500 ms: resumes
    s.set(pressure=ma_counts(2.0)).hold(0.5)     # wire break (NE 43 below 3.6 mA)
    s.set(pressure=ma_counts(22.5)).hold(0.5)    # over-range
    s.set(pressure=bar(3.0), flow=ma_counts(0.5)).hold(0.5)
    s.set(flow=lph(600.0)).hold(0.3)
    s.set(estop_ok=False).hold(0.3)
    s.set(estop_ok=True).hold(0.5)
    s.set(main=False).hold(0.3).set(main=True).hold(0.3)
    assert_same(openplc, s, "sprayer_pressure.st")


def test_heartbeat_speed_mode_and_source_changes(openplc):
    s = Script().ready(mode=2)
    s.set(mask_l=0b00111, mask_r=0b11111).areas([0.24, 0.33, 0.42, 0.6, 0.15], [0.6] * 5).hold(1.0)
    s.beating = False
    s.hold(0.5)                                  # heartbeat stale: back to the optical sensors
    s.beating = True
    s.hold(0.5)
    for v in (0.0, 0.2, -1.0, 45.0, math.nan, math.inf, 1.7):
        s.set(speed=v).hold(0.3)                 # standstill and implausible speeds
    s.areas([-5.0, math.nan, 150.0, 1.0, 0.0], [0.075, 0.225, 0.375, 0.525, 0.6]).hold(0.5)
    # the dose law's settings: absurd, zero, NaN, a worn chart; then the flow far from the target
    for dose, lps, ref in ((2.0, 0.025, 1.72), (0.0, 0.025, 1.72), (math.nan, 0.025, 1.72), (0.033, 0.0, 1.72),
                           (0.033, 0.025, -1.0), (0.05, 0.02, 3.0), (0.033, 0.025, 1.72)):
        s.set(dose=dose, nozzle_lps=lps, nozzle_bar=ref).hold(0.3)
    for q in (50.0, 900.0, 990.0, 0.0, 400.0):
        s.set(flow=lph(q)).hold(1.5)                 # the trim pulled both ways, to its bounds and back
    for mode, source in ((1, 0), (2, 1), (0, 0), (2, 0), (2, 2), (3, 0), (-1, 0), (2, 7)):
        s.set(mode=mode, source=source).hold(0.3)
    s.set(mode_sensor=True).hold(0.3).set(mode_sensor=False).hold(0.3)
    assert_same(openplc, s, "sprayer_modes.st")


def test_trees_at_6_kmh_with_and_without_compensation_and_flow_log_reads(openplc):
    s = Script().ready(mode=2)
    s.set(source=1, open_s=0.25, close_s=0.35, sensor_ahead=0.8)
    for comp in (0, 1):
        s.set(comp=comp, opt_r=metres(1.0, 3.0))      # 2 sections right, 3 left: the flow splits 2:3
        tree_row(s, 6.0, trees=4)
        s.set(opt_r=metres(None, 3.0))
        tree_row(s, 3.0, trees=2, side="opt_r")
    s.set(source=0, lidar_ahead=1.5)
    for k in range(8):                           # LiDAR sections following a canopy profile
        s.set(mask_l=(0b11111 >> (k % 4)), mask_r=(0b00011 << (k % 3)))
        s.areas([0.12 + 0.06 * k] * 5, [0.6 - 0.045 * k] * 5).hold(0.4, read_log=True)
    s.hold(3.0, read_log=True)
    assert_same(openplc, s, "sprayer_trees.st")


def _random_inputs(rng: random.Random, nscans: int) -> list[tuple[int, str, object]]:
    """Mostly plausible inputs, with faults and nonsense often enough to reach every branch."""
    def analog(full: float, fault_p: float = 0.03):
        r = rng.random()
        if r < fault_p:
            return rng.choice([0, 65535, ma_counts(2.0), ma_counts(23.0), rng.randint(0, 65535)])
        return rng.randint(0, 65535) if r < 0.1 else None

    events = [(0, IO["dose"], 0.033), (0, IO["nozzle_lps"], 0.025), (0, IO["nozzle_bar"], 1.72)]
    state = {"p": 3.0, "q": 300.0, "ol": None, "or": None, "hl": 3.0, "hr": 2.0, "v": 1.6}
    hb = 0
    for s in range(nscans):
        if s % 10 == 0 and rng.random() < 0.97:
            hb += 1
            events.append((s, IO["hb"], hb % 65536))
        if rng.random() < 0.02:
            state["p"] = rng.choice([rng.uniform(0.0, 1.8), rng.uniform(1.4, 1.7), rng.uniform(2.0, 6.0)])
        if rng.random() < 0.05:
            state["ol"] = rng.choice([None, rng.uniform(0.2, 2.9)])
        if rng.random() < 0.05:
            state["or"] = rng.choice([None, rng.uniform(0.2, 2.9)])
        if rng.random() < 0.01:
            state["v"] = rng.choice([0.0, rng.uniform(0.0, 0.4), rng.uniform(0.5, 2.5), -1.0, 60.0, math.nan])
        for key, addr, val in (("p", "pressure", lambda x: bar(x)), ("q", "flow", lambda x: lph(x))):
            raw = analog(10.0)
            events.append((s, IO[addr], raw if raw is not None else val(state[key])))
        events.append((s, IO["opt_l"], analog(3.0) or metres(state["ol"], 3.0)))
        events.append((s, IO["opt_r"], analog(3.0) or metres(state["or"], 3.0)))
        if rng.random() < 0.02:
            state["hl"], state["hr"] = rng.uniform(0.0, 5.0), rng.uniform(0.0, 5.0)
            events.append((s, IO["h_l"], metres(state["hl"], 5.0)))
            events.append((s, IO["h_r"], metres(state["hr"], 5.0)))
        if rng.random() < 0.1:
            events.append((s, IO["speed"], state["v"] + rng.uniform(-0.02, 0.02)))
        if rng.random() < 0.005:
            events.append((s, IO["main"], rng.random() < 0.9))
            events.append((s, IO["estop_ok"], rng.random() < 0.95))
            events.append((s, IO["mode_sensor"], rng.random() < 0.5))
        if rng.random() < 0.003:
            events.append((s, IO["mode"], rng.choice([0, 1, 2, 2, 2, 5])))
            events.append((s, IO["source"], rng.choice([0, 0, 1])))
            events.append((s, IO["comp"], rng.choice([0, 1, 1])))
        if rng.random() < 0.002:
            for k in ("open_s", "close_s"):
                events.append((s, IO[k], rng.uniform(0.0, 0.6)))
            events.append((s, IO["sensor_ahead"], rng.uniform(0.0, 1.5)))
            events.append((s, IO["lidar_ahead"], rng.uniform(0.0, 3.0)))
        if rng.random() < 0.03:
            events.append((s, IO["mask_l"], rng.randint(0, 31)))
            events.append((s, IO["mask_r"], rng.choice([rng.randint(0, 31), rng.randint(0, 65535)])))
        if rng.random() < 0.02:
            for addr in AREAS:
                r = rng.random()
                events.append((s, addr, rng.uniform(0.0, 0.8) if r < 0.9 else
                               rng.choice([-10.0, 250.0, math.nan, 3.0, 0.0])))
        if rng.random() < 0.002:
            events.append((s, IO["dose"], rng.choice([0.033, 0.033, rng.uniform(0.0, 0.2), 0.0, -1.0, 5.0, math.nan])))
            events.append((s, IO["nozzle_lps"], rng.choice([0.025, 0.025, rng.uniform(0.0, 0.1), 0.0])))
            events.append((s, IO["nozzle_bar"], rng.choice([1.72, 1.72, rng.uniform(0.5, 12.0)])))
        if rng.random() < 0.05:
            events.append((s, IO["log_req"], rng.randint(0, 2 + s // 50)))
    return events


def test_random_inputs_100k_scans(openplc):
    nscans = 100_000
    events = _random_inputs(random.Random(2026), nscans)
    report = assert_same_events(openplc, events, nscans, "sprayer_random.st")
    assert report.scans == nscans and report.variables >= 60     # every located variable of the program


def assert_same_events(openplc, events, nscans, name):
    report = compare(openplc, sprayer_text(), events, nscans, name)
    assert report.differences == 0, report.summary()
    return report
