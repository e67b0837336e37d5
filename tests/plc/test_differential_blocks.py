"""Each block of plc/lib through a small program of its own, in the soft PLC and as
MatIEC compiles it for OpenPLC: every located variable after every scan, bit for bit."""
from __future__ import annotations

import random
import zlib

import pytest

from diffprog import Prog, random_trace
from rig import LIB
from scaling import TARGETS
from sim_plc.matiec.differential import compare
from sprayer.plcbuild.build import load_sources
from sprayer.plcbuild.openplc import program_file


def uniform(lo, hi, special=()):
    def gen(rng):
        if special and rng.random() < 0.15:
            return rng.choice(special)
        return rng.uniform(lo, hi)
    return gen


def ints(lo, hi):
    return lambda rng: rng.randint(lo, hi)


# counts a target gives at its edges: S7 overflow / underflow / undershoot, both targets' 4, 20 mA, 10 V
RAW_SPECIAL = (0, -1, 32767, -32768, -4864, -691, -692, 29376, 29377, 32511, 27648, 65535, 10922, 10923,
               9830, 9831, 54612, 54613, 57343, 57344)


def analog_420(p: Prog):
    p.inp("raw", "DINT")
    p.inp("lo", "REAL", "0.0")
    p.inp("hi", "REAL", "10.0")
    p.locals.append("blk : FB_Analog420;")
    p.inp("s7", "BOOL")
    openplc, s7 = TARGETS
    p.body.append(f"IF s7 THEN\n    blk({s7.call_420('raw', 'lo', 'hi')});\n"
                  f"  ELSE\n    blk({openplc.call_420('raw', 'lo', 'hi')});\n  END_IF;")
    for o, t in (("value", "REAL"), ("current_ma", "REAL"), ("fault", "BOOL")):
        p.out(f"o_{o}", t, f"blk.{o}")
    return {"lo": uniform(-5.0, 5.0, (0.0,)), "hi": uniform(1.0, 1000.0, (10.0, 1000.0)),
            "raw": lambda rng: rng.choice(RAW_SPECIAL) if rng.random() < 0.3 else rng.randint(-32768, 65535)}


def analog_volt(p: Prog):
    p.inp("raw", "DINT")
    p.inp("span", "REAL", "3.0")
    p.inp("min_v", "REAL", "0.1")
    p.locals.append("blk : FB_AnalogVolt;")
    p.inp("s7", "BOOL")
    openplc, s7 = TARGETS
    p.body.append(f"IF s7 THEN\n    blk({s7.call_volt('raw')}, span := span, min_valid_v := min_v);\n"
                  f"  ELSE\n    blk({openplc.call_volt('raw')}, span := span, min_valid_v := min_v);\n  END_IF;")
    for o, t in (("value", "REAL"), ("volts", "REAL"), ("fault", "BOOL")):
        p.out(f"o_{o}", t, f"blk.{o}")
    return {"span": uniform(0.5, 5.0, (3.0, 5.0)), "min_v": uniform(0.0, 0.5, (0.0, 0.1)),
            "raw": lambda rng: rng.choice(RAW_SPECIAL) if rng.random() < 0.3 else rng.randint(-32768, 65535)}


def pressure_guard(p: Prog):
    p.inp("bar", "REAL", "3.0")
    p.inp("fault", "BOOL")
    p.locals.append("blk : FB_PressureGuard;")
    p.body.append("blk(pressure_bar := bar, sensor_fault := fault);")
    p.out("o_ok", "BOOL", "blk.ok")
    p.out("o_low", "BOOL", "blk.low")
    return {"bar": uniform(1.0, 2.2, (1.5, 1.6, 1.4999999, 3.0)), "fault": lambda rng: rng.random() < 0.05}


def optical_presence(p: Prog):
    p.inp("dist", "REAL", "3.0")
    p.inp("fault", "BOOL")
    p.locals.append("blk : FB_OpticalPresence;")
    p.body.append("blk(distance_m := dist, sensor_fault := fault);")
    p.out("o_present", "BOOL", "blk.present")
    return {"dist": uniform(0.0, 3.0, (0.2, 2.5, 2.7)), "fault": lambda rng: rng.random() < 0.05}


def height_mask(p: Prog):
    p.inp("h", "REAL")
    p.inp("n", "INT", "5")
    p.inp("base", "REAL", "0.5")
    p.inp("pitch", "REAL", "0.6")
    p.inp("overlap", "REAL", "0.1")
    p.out("o_mask", "WORD", "FC_HeightMask(height_m := h, n_sections := n, base_m := base, pitch_m := pitch, "
                            "overlap_m := overlap)")
    return {"h": uniform(0.0, 5.0, (0.6, 1.2, 2.3)), "n": ints(-1, 18), "base": uniform(0.0, 1.0, (0.5,)),
            "pitch": uniform(0.0, 1.0, (0.6, 0.0)), "overlap": uniform(0.0, 0.3, (0.1,))}


def lookahead(p: Prog):
    p.inp("mask", "WORD")
    p.inp("dist", "REAL", "0.0167")
    p.inp("ahead", "REAL", "1.0")
    p.inp("lead_on", "REAL", "0.4")
    p.inp("lead_off", "REAL", "0.6")
    for k in range(1, 6):
        p.inp(f"rate{k}", "REAL")
    p.inp("n", "INT", "5")
    p.inp("with_rates", "BOOL", "TRUE")
    p.locals += ["blk : FB_LookAhead;", "rates : T_SectionRates;"]
    p.body += [f"rates[{k}] := rate{k};" for k in range(1, 6)]
    p.body.append("blk(mask_in := mask, dist_m := dist, ahead_m := ahead, lead_on_m := lead_on, "
                  "lead_off_m := lead_off, rates_in := rates, n_sections := n, with_rates := with_rates);")
    p.out("o_mask", "WORD", "blk.mask_out")
    for k in range(1, 6):
        p.out(f"o_rate{k}", "REAL", f"blk.rates_out[{k}]")
    p.out("o_overflow", "BOOL", "blk.overflow")
    p.out("o_limited", "BOOL", "blk.lead_limited")
    rate = uniform(0.0, 100.0, (25.0, 50.0, 100.0))
    return {"mask": lambda rng: rng.choice([0, 0b11111, rng.randint(0, 31), rng.randint(0, 65535)]),
            "dist": uniform(0.0, 0.05, (0.0, 0.0167, -0.01)), "ahead": uniform(0.0, 2.0, (1.0,)),
            "lead_on": uniform(0.0, 1.0, (0.4,)), "lead_off": uniform(0.0, 1.0, (0.6, 2.5)),
            **{f"rate{k}": rate for k in range(1, 6)}, "n": ints(0, 6), "with_rates": lambda rng: rng.random() < 0.8}


def pwm(p: Prog):
    p.inp("dt_s", "REAL", "0.01")
    p.inp("period", "REAL", "0.1")
    p.locals.append("clk : FB_PwmClock;")
    p.body.append("clk(dt_s := dt_s, period_s := period);")
    p.out("o_phase", "REAL", "clk.phase")
    return {"dt_s": uniform(0.0, 0.05, (0.01, 0.0)), "period": uniform(0.0, 0.5, (0.1, 0.0))}


def pwm_bank(p: Prog):
    p.inp("want", "WORD")
    for k in range(1, 6):
        p.inp(f"duty{k}", "REAL", "0.5")
    p.inp("n", "INT", "5")
    p.inp("dt_s", "REAL", "0.01")
    p.inp("period", "REAL", "0.1")
    p.locals += ["clk : FB_PwmClock;", "blk : FB_PwmBank;", "duty : T_SectionRates;"]
    p.body += [f"duty[{k}] := duty{k};" for k in range(1, 6)]
    p.body += ["clk(dt_s := dt_s, period_s := period);",
               "blk(want := want, duty := duty, n_sections := n, phase := clk.phase, dt_s := dt_s, period_s := period);"]
    p.out("o_open", "WORD", "blk.open_mask")
    duty = uniform(0.0, 1.0, (0.0, 1.0, 0.35, 0.05, -0.2, 1.2, float("nan")))
    return {"want": lambda rng: rng.choice([0, 0b11111, rng.randint(0, 31), rng.randint(0, 65535)]),
            **{f"duty{k}": duty for k in range(1, 6)}, "n": ints(-1, 7),
            "dt_s": uniform(0.0, 0.05, (0.01, 0.0, 0.001)), "period": uniform(0.0, 0.5, (0.1, 0.0))}


def flow_trim(p: Prog):
    p.inp("target", "REAL", "300.0")
    p.inp("measured", "REAL", "300.0")
    p.inp("run", "BOOL", "TRUE")
    p.inp("dt_s", "REAL", "0.01")
    p.locals.append("blk : FB_FlowTrim;")
    p.body.append("blk(target_lph := target, measured_lph := measured, run := run, dt_s := dt_s);")
    p.out("o_factor", "REAL", "blk.factor")
    p.out("o_limit", "BOOL", "blk.at_limit")
    return {"target": uniform(0.0, 900.0, (0.0, 10.0, 300.0, -5.0, float("nan"))),
            "measured": uniform(0.0, 1000.0, (0.0, 300.0, 345.0, float("nan"))),
            "run": lambda rng: rng.random() < 0.85, "dt_s": uniform(0.0, 0.05, (0.01, 0.0, 2.0))}


def totalizer(p: Prog):
    p.inp("flow", "REAL", "500.0")
    p.inp("dt_s", "REAL", "0.01")
    p.inp("run", "BOOL", "TRUE")
    p.out("total", "LREAL")
    p.locals.append("blk : FB_Totalizer;")
    p.body.append("blk(flow_lph := flow, dt_s := dt_s, run := run, total_l := total);")
    p.out("o_litres", "REAL", "blk.litres")
    return {"flow": uniform(-10.0, 1000.0, (0.0, 333.3)), "dt_s": uniform(0.0, 0.05, (0.01,)),
            "run": lambda rng: rng.random() < 0.9}


def flow_log(p: Prog):
    p.inp("uptime", "UDINT")
    p.inp("period", "UDINT", "50")
    p.inp("req", "UDINT")
    p.inp("flow", "REAL")
    p.inp("valves", "WORD")
    p.locals += ["blk : FB_FlowLog;", "rec : T_LogRecord;"]
    p.body += ["rec.flow_lph := flow;", "rec.pressure_bar := flow * 0.01;", "rec.valves := valves;",
               "rec.mode := 2;", "rec.left_l := flow / 3.0;",
               "blk(uptime_ms := uptime, period_ms := period, rec := rec, req_seq := req);"]
    p.out("o_head", "UDINT", "blk.head_seq")
    p.out("o_oldest", "UDINT", "blk.oldest_seq")
    p.out("o_status", "INT", "blk.win_status")
    for f, t in (("seq", "UDINT"), ("time_ms", "UDINT"), ("flow_lph", "REAL"), ("pressure_bar", "REAL"),
                 ("left_l", "REAL"), ("valves", "WORD"), ("mode", "INT")):
        p.out(f"o_win_{f}", t, f"blk.win.{f}")
    clock = {"t": 2**32 - 40_000}           # the millisecond clock wraps halfway through the trace

    def uptime(rng):
        clock["t"] = (clock["t"] + rng.randint(0, 40)) % 2**32
        return clock["t"]
    return {"uptime": uptime, "period": lambda rng: rng.choice([0, 10, 50, 50, 100]),
            "req": ints(0, 140), "flow": uniform(0.0, 1000.0)}


def heartbeat(p: Prog):
    p.inp("counter", "UINT")
    p.locals.append("blk : FB_Heartbeat;")
    p.body.append("blk(counter := counter);")
    p.out("o_fresh", "BOOL", "blk.fresh")
    return {"counter": lambda rng: rng.choice([0, 1, 65535, rng.randint(0, 4)])}


def scan_clock(p: Prog):
    p.locals.append("blk : FB_ScanClock;")
    p.body.append("blk();")
    p.out("o_dt", "REAL", "blk.dt_s")
    p.out("o_uptime", "UDINT", "blk.uptime_ms")
    return {}


def side(p: Prog):
    p.inp("present", "BOOL")
    p.inp("height", "REAL", "2.0")
    p.inp("mask", "WORD")
    for k in range(1, 6):
        p.inp(f"area{k}", "REAL")
    p.inp("dist", "REAL", "0.0167")
    p.inp("sensor_ahead", "REAL", "1.0")
    p.inp("lidar_ahead", "REAL", "0.5")
    p.inp("lead_on", "REAL", "0.2")
    p.inp("lead_off", "REAL", "0.3")
    for b in ("conventional", "sensor", "slow", "source_lidar", "enable"):
        p.inp(b, "BOOL")
    p.inp("dt_s", "REAL", "0.01")
    p.inp("dose_ok", "BOOL", "TRUE")
    p.inp("dose", "REAL", "0.033")
    p.inp("speed", "REAL", "1.67")
    p.inp("capacity", "REAL", "0.03")
    p.locals += ["blk : FB_Side;", "clk : FB_PwmClock;", "areas : T_SectionRates;"]
    p.body += [f"areas[{k}] := area{k};" for k in range(1, 6)]
    p.body += ["clk(dt_s := dt_s, period_s := 0.1);",
               "blk(opt_present := present, height_m := height, lidar_mask := mask, lidar_areas := areas, "
               "dist_m := dist, sensor_ahead_m := sensor_ahead, lidar_ahead_m := lidar_ahead, lead_on_m := lead_on, "
               "lead_off_m := lead_off, conventional := conventional, sensor := sensor, slow := slow, "
               "source_lidar := source_lidar, enable := enable, phase := clk.phase, dt_s := dt_s, period_s := 0.1, "
               "dose_ok := dose_ok, dose_l_m3 := dose, speed_mps := speed, capacity_lps := capacity);"]
    for o, t in (("valves", "WORD"), ("pwm_shut", "WORD"), ("n_open", "INT"), ("target_lps", "REAL"),
                 ("dose_short", "BOOL"), ("max_speed_mps", "REAL"), ("clamped", "BOOL"), ("overflow", "BOOL"),
                 ("lead_limited", "BOOL")):
        p.out(f"o_{o}", t, f"blk.{o}")
    # out-of-range and NaN cross-sections are clamped; most scans stay in range so the dose law has work
    rate = uniform(0.0, 0.8, (0.0, 0.15, 0.6, -5.0, 150.0, float("nan")))
    mostly = lambda rng: rng.random() < 0.8      # noqa: E731
    return {"height": uniform(0.0, 5.0, (0.6, 1.2, 2.3)),
            "mask": lambda rng: rng.choice([0, 0b11111, rng.randint(0, 31), rng.randint(0, 65535)]),
            **{f"area{k}": rate for k in range(1, 6)},
            "dose_ok": mostly, "dose": uniform(0.0, 0.2, (0.033,)), "speed": uniform(0.0, 3.0, (1.67, 0.0)),
            "capacity": uniform(0.0, 0.06, (0.0, 0.03)),
            "dist": uniform(0.0, 0.05, (0.0, 0.0167, -0.01)), "sensor_ahead": uniform(0.0, 2.0, (1.0,)),
            "lidar_ahead": uniform(0.0, 2.0, (0.5,)), "lead_on": uniform(0.0, 1.0, (0.2, 2.5)),
            "lead_off": uniform(0.0, 1.0, (0.3,)), "enable": mostly, "sensor": mostly,
            "conventional": lambda rng: rng.random() < 0.2, "slow": lambda rng: rng.random() < 0.1,
            "dt_s": uniform(0.0, 0.05, (0.01,))}


BLOCKS = [("FB_Analog420", analog_420, 2000), ("FB_AnalogVolt", analog_volt, 2000),
          ("FB_PressureGuard", pressure_guard, 5000), ("FB_OpticalPresence", optical_presence, 2000),
          ("FC_HeightMask", height_mask, 2000), ("FB_LookAhead", lookahead, 5000), ("FB_PwmClock", pwm, 3000),
          ("FB_PwmBank", pwm_bank, 5000), ("FB_FlowTrim", flow_trim, 5000),
          ("FB_Totalizer", totalizer, 3000), ("FB_FlowLog", flow_log, 5000), ("FB_Heartbeat", heartbeat, 3000),
          ("FB_ScanClock", scan_clock, 3000),
          ("FB_Side", side, 5000)]


@pytest.mark.parametrize("block,make,nscans", BLOCKS, ids=[b[0] for b in BLOCKS])
def test_block_equals_matiec(openplc, tmp_path, block, make, nscans):
    p = Prog(f"{block.lower()}_harness")
    domains = make(p)
    harness = tmp_path / "harness.st"
    harness.write_text(p.text())
    text = program_file(load_sources([*LIB, harness]))
    # a slow-changing trace for the blocks that time things, a lively one for the rest
    p_change = 0.02 if block in ("FB_PressureGuard", "FB_Heartbeat") else 0.3
    events = random_trace(random.Random(zlib.crc32(block.encode())), p.inputs, nscans, p_change, domains)
    report = compare(openplc, text, events, nscans, f"{block}.st")
    assert report.differences == 0, report.summary()
