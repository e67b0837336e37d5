"""Each portable function block of plc/lib on its own, in the soft PLC."""
import math

import pytest

from rig import LIB
from scaling import TARGETS, Scaling
from sim_plc.runtime import SoftPLC


def harness(tmp_path, decls: str, body: str, interval: str = "T#10ms") -> SoftPLC:
    src = f"""
PROGRAM block_harness
  VAR
{decls}
  END_VAR
{body}
END_PROGRAM
CONFIGURATION c
  RESOURCE r ON PLC
    TASK k(INTERVAL := {interval}, PRIORITY := 0);
    PROGRAM p0 WITH k : block_harness;
  END_RESOURCE
END_CONFIGURATION
"""
    f = tmp_path / "harness.st"
    f.write_text(src)
    return SoftPLC.from_files([*LIB, f])


def analog_420(tmp_path, s: Scaling) -> SoftPLC:
    return harness(tmp_path, "a : FB_Analog420; raw : DINT;", f"a({s.call_420('raw', '0.0', '10.0')});")


@pytest.mark.parametrize("s", TARGETS, ids=[s.target for s in TARGETS])
def test_each_targets_fault_limits_are_ne43s(s):
    assert s.ma(3.6) == round(s.fault_low_420) and s.ma(21.0) == round(s.fault_high_420)


# (target, counts or mA, fault, value): the points a commissioning engineer checks, in counts
# where the target has a code of its own (S7: 32767 overflow / wire break, -32768 underflow,
# negative undershoot below 4 mA down to -4864 at 1.185 mA)
CASES_420 = [("openplc", 4.0, False, 0.0), ("openplc", 12.0, False, 5.0), ("openplc", 20.0, False, 10.0),
             ("openplc", 3.5, True, None), ("openplc", 3.7, False, 0.0), ("openplc", 20.9, False, 10.0),
             ("openplc", 21.2, True, None), ("openplc", 24.0, True, None), ("openplc", "0", True, None),
             ("s7-1200", 4.0, False, 0.0), ("s7-1200", 12.0, False, 5.0), ("s7-1200", 20.0, False, 10.0),
             ("s7-1200", 3.7, False, 0.0), ("s7-1200", 3.5, True, None), ("s7-1200", 21.2, True, None),
             ("s7-1200", "32511", True, None), ("s7-1200", "32767", True, None), ("s7-1200", "-32768", True, None),
             ("s7-1200", "-4864", True, None), ("s7-1200", "-500", False, 0.0), ("s7-1200", "0", False, 0.0)]


@pytest.mark.parametrize("target, reading, fault, value", CASES_420)
def test_analog_4_20_scales_and_faults_with_each_targets_scaling(tmp_path, target, reading, fault, value):
    s = next(s for s in TARGETS if s.target == target)
    plc = analog_420(tmp_path, s)
    raw = int(reading) if isinstance(reading, str) else s.ma(reading)
    plc.set("p0.raw", raw)
    plc.scan(1)
    assert bool(plc.get("p0.a.fault")) is fault, raw
    if not fault:
        assert math.isclose(plc.get("p0.a.value"), value, abs_tol=1e-3)
        ma = reading if not isinstance(reading, str) else 4.0 + 16.0 * (raw - s.at_4ma) / (s.at_20ma - s.at_4ma)
        assert math.isclose(plc.get("p0.a.current_ma"), ma, abs_tol=1e-3)


@pytest.mark.parametrize("s", TARGETS, ids=[s.target for s in TARGETS])
def test_analog_4_20_holds_last_good_value_on_fault(tmp_path, s):
    plc = analog_420(tmp_path, s)
    plc.set("p0.raw", s.ma(12.0))
    plc.scan(1)
    plc.set("p0.raw", 32767 if s.target == "s7-1200" else 0)     # each target's wire break
    plc.scan(1)
    assert plc.get("p0.a.fault") and math.isclose(plc.get("p0.a.value"), 5.0, abs_tol=1e-3)


def test_analog_4_20_without_a_scaling_is_a_fault_not_a_guess(tmp_path):
    plc = harness(tmp_path, "a : FB_Analog420; raw : DINT;", "a(raw := raw, lo := 0.0, hi := 10.0);")
    plc.set("p0.raw", 27648)
    plc.scan(1)
    assert plc.get("p0.a.fault")


def test_lookahead_shifts_by_distance_not_time(tmp_path):
    plc = harness(tmp_path, "q : FB_LookAhead; m : WORD; d : REAL;",
                  "q(mask_in := m, dist_m := d, ahead_m := 1.0, lead_on_m := 0.0, lead_off_m := 0.0);")
    plc.set("p0.m", 0b101)
    plc.set("p0.d", 0.0)
    plc.scan(50)                          # standing still: nothing reaches the nozzles
    assert plc.get("p0.q.mask_out") == 0
    plc.set("p0.d", 0.1)
    plc.scan(9)                           # 0.9 m travelled
    assert plc.get("p0.q.mask_out") == 0
    plc.scan(1)                           # 1.0 m
    assert plc.get("p0.q.mask_out") == 0b101
    plc.set("p0.m", 0)
    plc.set("p0.d", 0.02)                 # slower: the release still comes after 1.0 m
    plc.scan(49)
    assert plc.get("p0.q.mask_out") == 0b101
    plc.scan(3)                           # within one scan of the 1.0 m (float32 steps)
    assert plc.get("p0.q.mask_out") == 0


def test_lookahead_lead_longer_than_the_sensor_offset_is_limited(tmp_path):
    plc = harness(tmp_path, "q : FB_LookAhead; m : WORD;",
                  "q(mask_in := m, dist_m := 0.1, ahead_m := 0.5, lead_on_m := 0.8, lead_off_m := 0.0);")
    plc.set("p0.m", 1)
    plc.scan(1)
    assert plc.get("p0.q.lead_limited") and plc.get("p0.q.mask_out") == 1


def test_lookahead_queue_overflow_keeps_the_final_state(tmp_path):
    plc = harness(tmp_path, "q : FB_LookAhead; m : WORD;",
                  "q(mask_in := m, dist_m := 0.001, ahead_m := 5.0, lead_on_m := 0.0, lead_off_m := 0.0);")
    for i in range(200):                  # 200 changes within 0.2 m: more than the 128-entry queue
        plc.set("p0.m", i % 2)
        plc.scan(1)
    plc.set("p0.m", 1)
    plc.scan(1)
    assert plc.get("p0.q.overflow")
    plc.scan(5100)                        # past the 5 m offset
    assert plc.get("p0.q.mask_out") == 1


def test_pressure_guard_debounce_and_settle(tmp_path):
    plc = harness(tmp_path, "g : FB_PressureGuard; p : REAL;", "g(pressure_bar := p, sensor_fault := FALSE);")
    plc.set("p0.p", 2.0)
    plc.advance(0.49)
    assert not plc.get("p0.g.ok"), "ok only after the settle time"
    plc.advance(0.03)
    assert plc.get("p0.g.ok")
    plc.set("p0.p", 1.4)
    plc.advance(0.19)
    assert plc.get("p0.g.ok")
    plc.advance(0.03)
    assert not plc.get("p0.g.ok")


def test_heartbeat_goes_stale_after_300_ms_without_change(tmp_path):
    plc = harness(tmp_path, "h : FB_Heartbeat; c : UINT;", "h(counter := c);")
    plc.scan(5)
    assert not plc.get("p0.h.fresh")
    plc.set("p0.c", 1)
    plc.scan(1)
    assert plc.get("p0.h.fresh")
    plc.advance(0.28)
    assert plc.get("p0.h.fresh")
    plc.advance(0.04)
    assert not plc.get("p0.h.fresh")


def test_height_mask_follows_tree_height(tmp_path):
    plc = harness(tmp_path, "m : WORD; h : REAL;",
                  "m := FC_HeightMask(height_m := h, n_sections := 5, base_m := 0.5, pitch_m := 0.6, overlap_m := 0.1);")
    for h, want in [(0.0, 0), (0.55, 0), (0.65, 0b1), (2.0, 0b111), (3.05, 0b11111), (9.0, 0b11111)]:
        plc.set("p0.h", h)
        plc.scan(1)
        assert plc.get("p0.m") == want, h


def test_scan_clock_measures_the_task_interval(tmp_path):
    plc = harness(tmp_path, "c : FB_ScanClock;", "c();", interval="T#1ms")
    plc.scan(1000)
    assert math.isclose(plc.get("p0.c.dt_s"), 0.001, rel_tol=1e-4)
    assert plc.get("p0.c.uptime_ms") == 999
    plc.scan(25000)                       # across two 10 s laps of the TON: no step lost
    assert math.isclose(plc.get("p0.c.dt_s"), 0.001, rel_tol=1e-4)
    assert plc.get("p0.c.uptime_ms") == 25999


def test_totalizer_integrates_and_ignores_invalid_steps(tmp_path):
    plc = harness(tmp_path, "z : FB_Totalizer; tot : LREAL; run : BOOL := TRUE; f : REAL := 3600.0; step_s : REAL := 0.01;",
                  "z(flow_lph := f, dt_s := step_s, run := run, total_l := tot);")
    plc.scan(100)
    assert math.isclose(plc.get("p0.tot"), 1.0, rel_tol=1e-6)
    plc.set("p0.step_s", 5.0)               # a stalled clock is not flow
    plc.scan(1)
    plc.set("p0.f", -20.0)
    plc.set("p0.step_s", 0.01)
    plc.scan(10)
    assert math.isclose(plc.get("p0.tot"), 1.0, rel_tol=1e-6)


@pytest.mark.parametrize("s", TARGETS, ids=[s.target for s in TARGETS])
def test_analog_volt_scales_and_flags_a_wire_break(tmp_path, s):
    plc = harness(tmp_path, "a : FB_AnalogVolt; raw : DINT; h : FB_AnalogVolt;",
                  f"a({s.call_volt('raw')}, span := 3.0, min_valid_v := 0.1);\n"
                  f"h({s.call_volt('raw')}, span := 5.0, min_valid_v := 0.0);")
    plc.set("p0.raw", s.volts(5.0))
    plc.scan(1)
    assert math.isclose(plc.get("p0.a.value"), 1.5, abs_tol=1e-3) and not plc.get("p0.a.fault")
    plc.set("p0.raw", s.volts(10.0))
    plc.scan(1)
    assert math.isclose(plc.get("p0.a.value"), 3.0, abs_tol=1e-3) and not plc.get("p0.a.fault")
    plc.set("p0.raw", 0)
    plc.scan(1)
    assert plc.get("p0.a.fault") and not plc.get("p0.h.fault")      # 0 V: a break, or a true zero height
    if s.target == "s7-1200":
        for raw in (32767, -1, -32768):        # overflow and a negative reading: full span on neither
            plc.set("p0.raw", raw)
            plc.scan(1)
            assert plc.get("p0.a.fault") and plc.get("p0.h.fault"), raw
        plc.set("p0.raw", 32511)               # overshoot: a reading, clamped to the span
        plc.scan(1)
        assert not plc.get("p0.h.fault") and math.isclose(plc.get("p0.h.value"), 5.0, abs_tol=1e-3)


def test_optical_presence_window_and_fault(tmp_path):
    plc = harness(tmp_path, "o : FB_OpticalPresence; d : REAL; f : BOOL;", "o(distance_m := d, sensor_fault := f);")
    for d, want in [(0.1, False), (1.0, True), (2.6, True), (2.8, False), (2.6, False), (2.4, True)]:
        plc.set("p0.d", d)
        plc.scan(1)
        assert bool(plc.get("p0.o.present")) is want, d
    plc.set("p0.f", True)
    plc.scan(1)
    assert not plc.get("p0.o.present")


# ten scans a period: what a scan cannot give is carried, so the mean on-time is the duty
@pytest.mark.parametrize("duty, want", [(0.0, 0), (-1.0, 0), (float("nan"), 0), (0.3, 30), (0.35, 35),
                                        (0.55, 55), (0.04, 4), (1.0, 100), (2.0, 100)])
def test_pwm_bank_on_time_is_the_duty(tmp_path, duty, want):
    plc = harness(tmp_path, "c : FB_PwmClock; b : FB_PwmBank; d : T_SectionRates; duty : REAL;",
                  "c(dt_s := 0.01, period_s := 0.1); d[1] := duty; d[2] := duty;"
                  "b(want := 2#00011, duty := d, n_sections := 5, phase := c.phase, dt_s := 0.01, period_s := 0.1);")
    plc.set("p0.duty", duty)
    plc.scan(10)
    count = [0, 0]
    both = 0
    for _ in range(100):                  # ten periods of ten scans
        plc.scan(1)
        m = int(plc.get("p0.b.open_mask"))
        count[0] += m & 1
        count[1] += (m >> 1) & 1
        both += m & 3 == 3
    assert count == [want, want]
    if 0 < want <= 20:
        assert both == 0                  # staggered: the two pulses never overlap


def test_pwm_bank_keeps_shut_what_is_not_asked_for_and_starts_mid_period_pro_rata(tmp_path):
    plc = harness(tmp_path, "c : FB_PwmClock; b : FB_PwmBank; d : T_SectionRates; w : WORD;",
                  "c(dt_s := 0.01, period_s := 0.1); d[1] := 0.5; d[3] := 1.0;"
                  "b(want := w, duty := d, n_sections := 5, phase := c.phase, dt_s := 0.01, period_s := 0.1);")
    plc.set("p0.w", 0b00100)
    plc.scan(15)                          # mid-period
    assert int(plc.get("p0.b.open_mask")) == 0b00100     # section 1 not asked for: shut; 3 at duty 1: open
    plc.set("p0.w", 0b00101)
    on = 0
    for _ in range(5):                    # the rest of this period: half of it
        plc.scan(1)
        on += int(plc.get("p0.b.open_mask")) & 1
    assert on in (2, 3)


def test_flow_log_ring_window_statuses(tmp_path):
    plc = harness(tmp_path, "lg : FB_FlowLog; r : T_LogRecord; ms : UDINT; req : UDINT;",
                  "ms := ms + 10; r.flow_lph := UDINT_TO_REAL(ms); lg(uptime_ms := ms, period_ms := 100, rec := r, req_seq := req);")
    plc.scan(1000)                        # the first record one period after the first call (110 ms), the
    assert plc.get("p0.lg.head_seq") == 99 and plc.get("p0.lg.oldest_seq") == 36   # 99th at 9910 ms; 64 held
    seen = set()
    for pick in (lambda h, o: 0, lambda h, o: o - 1, lambda h, o: o, lambda h, o: h, lambda h, o: h + 1):
        req = pick(plc.get("p0.lg.head_seq"), plc.get("p0.lg.oldest_seq"))
        plc.set("p0.req", req)
        plc.scan(1)                       # the answer is for the ring as this scan left it
        head, oldest = plc.get("p0.lg.head_seq"), plc.get("p0.lg.oldest_seq")
        want = 0 if req == 0 else 3 if req > head else 2 if req < oldest else 1
        assert plc.get("p0.lg.win_status") == want and plc.get("p0.lg.win.seq") == req, (req, head, oldest)
        seen.add(want)
    assert seen == {0, 1, 2, 3}
    plc.set("p0.req", 80)
    plc.scan(1)
    assert plc.get("p0.lg.win.time_ms") == 8010 and plc.get("p0.lg.win.flow_lph") == 8010.0


def test_flow_log_keeps_one_record_per_period_across_the_millisecond_wrap(tmp_path):
    # a board left on for 49.7 days: the UDINT millisecond clock wraps to 0
    plc = harness(tmp_path, "lg : FB_FlowLog; r : T_LogRecord; ms : UDINT := 4294962296;",
                  "ms := ms + 10; lg(uptime_ms := ms, period_ms := 100, rec := r);")
    plc.scan(1000)                        # 10 s, the wrap 5 s in
    assert plc.get("p0.ms") == (4294962296 + 10_000) % 2**32
    assert plc.get("p0.lg.head_seq") == 99          # as without a wrap: not one record per scan
    times = [plc.get(f"p0.lg.ring[{k}].time_ms") for k in range(64)]
    assert any(t < 10_000 for t in times) and any(t > 4_294_900_000 for t in times)
