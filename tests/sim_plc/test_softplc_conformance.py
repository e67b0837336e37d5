"""Conformance of the soft PLC with MatIEC/OpenPLC semantics: small programs over scripted scans."""
import numpy as np
import pytest

from sim_plc.runtime import SoftPLC


def prog(body: str, decls: str = "", interval: str = "T#10ms") -> SoftPLC:
    src = f"""
PROGRAM Main
  VAR
{decls}
  END_VAR
{body}
END_PROGRAM
FUNCTION_BLOCK Inner
  VAR_OUTPUT RETAIN k : INT; END_VAR
  k := k + 1;
END_FUNCTION_BLOCK
CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK t (INTERVAL := {interval}, PRIORITY := 0);
    PROGRAM instance0 WITH t : Main;
  END_RESOURCE
END_CONFIGURATION
"""
    return SoftPLC.from_source(src, "t.st")


# ------------------------------------------------------------------ timers
def test_ton_q_exactly_when_et_reaches_pt():
    plc = prog("t(IN := go, PT := T#50ms); q := t.Q; et := t.ET;", "go : BOOL; t : TON; q : BOOL; et : TIME;")
    plc.scan(2)
    plc.set("instance0.go", True)
    trace = []
    for _ in range(7):
        plc.scan(1)
        trace.append((plc.get("instance0.et"), plc.get("instance0.q")))
    assert trace == [(0, False), (10, False), (20, False), (30, False), (40, False), (50, True), (50, True)]
    plc.set("instance0.go", False)
    plc.scan(1)
    assert (plc.get("instance0.et"), plc.get("instance0.q")) == (0, False)


def test_ton_restarts_only_on_a_new_rising_edge():
    plc = prog("t(IN := go, PT := T#30ms); q := t.Q;", "go : BOOL; t : TON; q : BOOL;")
    plc.set("instance0.go", True)
    plc.scan(3)
    assert not plc.get("instance0.q")
    plc.set("instance0.go", False)
    plc.scan(1)
    plc.set("instance0.go", True)
    plc.scan(3)
    assert not plc.get("instance0.q")     # the timer started again at the new edge
    plc.scan(1)
    assert plc.get("instance0.q")


def test_tof_holds_q_for_pt_after_falling_edge():
    plc = prog("t(IN := go, PT := T#30ms); q := t.Q;", "go : BOOL; t : TOF; q : BOOL;")
    plc.set("instance0.go", True)
    plc.scan(1)
    assert plc.get("instance0.q")
    plc.set("instance0.go", False)
    qs = []
    for _ in range(5):
        plc.scan(1)
        qs.append(plc.get("instance0.q"))
    assert qs == [True, True, True, False, False]


def test_tp_pulse_length_is_pt_regardless_of_input():
    plc = prog("t(IN := go, PT := T#30ms); q := t.Q;", "go : BOOL; t : TP; q : BOOL;")
    plc.set("instance0.go", True)
    qs = []
    for k in range(6):
        if k == 1:
            plc.set("instance0.go", False)     # input drops during the pulse: pulse goes on
        plc.scan(1)
        qs.append(plc.get("instance0.q"))
    assert qs == [True, True, True, False, False, False]


# ------------------------------------------------------------------ edges, bistables, counters
def test_r_trig_and_f_trig_as_openplc():
    plc = prog("r(CLK := x); f(CLK := x); rq := r.Q; fq := f.Q;",
               "x : BOOL; r : R_TRIG; f : F_TRIG; rq : BOOL; fq : BOOL;")
    seq = [False, True, True, False, False]
    out = []
    for x in seq:
        plc.set("instance0.x", x)
        plc.scan()
        out.append((plc.get("instance0.rq"), plc.get("instance0.fq")))
    # F_TRIG does not fire on the first call with CLK FALSE: OpenPLC's library starts M TRUE
    assert out == [(False, False), (True, False), (False, False), (False, True), (False, False)]


def test_sr_set_dominant_rs_reset_dominant():
    plc = prog("i_sr(S1 := s, R := r); i_rs(S := s, R1 := r); a := i_sr.Q1; b := i_rs.Q1;",
               "s : BOOL; r : BOOL; i_sr : SR; i_rs : RS; a : BOOL; b : BOOL;")
    plc.set("instance0.s", True)
    plc.set("instance0.r", True)
    plc.scan()
    assert (plc.get("instance0.a"), plc.get("instance0.b")) == (True, False)
    plc.set("instance0.r", False)
    plc.scan()
    plc.set("instance0.s", False)
    plc.scan()
    assert (plc.get("instance0.a"), plc.get("instance0.b")) == (True, True)   # both latched


def test_ctu_stops_at_pv_and_ctd_loads_pv():
    plc = prog("up(CU := p, R := rst, PV := 3); dn(CD := p, LD := ld, PV := 2); "
               "cv := up.CV; q := up.Q; dcv := dn.CV; dq := dn.Q;",
               "p : BOOL; rst : BOOL; ld : BOOL; up : CTU; dn : CTD; cv : INT; q : BOOL; dcv : INT; dq : BOOL;")
    plc.set("instance0.ld", True)
    plc.scan()
    plc.set("instance0.ld", False)
    assert plc.get("instance0.dcv") == 2
    for _ in range(5):
        plc.set("instance0.p", True)
        plc.scan()
        plc.set("instance0.p", False)
        plc.scan()
    assert plc.get("instance0.cv") == 3 and plc.get("instance0.q")
    assert plc.get("instance0.dcv") == 0 and plc.get("instance0.dq")
    plc.set("instance0.rst", True)
    plc.scan()
    assert plc.get("instance0.cv") == 0 and not plc.get("instance0.q")


def test_ctud_counts_both_ways():
    plc = prog("c(CU := u, CD := d, R := FALSE, LD := FALSE, PV := 5); cv := c.CV;",
               "u : BOOL; d : BOOL; c : CTUD; cv : INT;")
    for u, d in [(True, False), (False, False), (True, False), (False, False), (False, True), (False, False)]:
        plc.set("instance0.u", u)
        plc.set("instance0.d", d)
        plc.scan()
    assert plc.get("instance0.cv") == 1


# ------------------------------------------------------------------ arithmetic
def test_integer_wrap_at_width():
    plc = prog("i := i + 1; u := u - 1; s := s * 2; b := NOT b;",
               "i : INT := 32767; u : UINT := 0; s : SINT := 100; b : BYTE := 16#0F;")
    plc.scan()
    assert plc.get("instance0.i") == -32768
    assert plc.get("instance0.u") == 65535
    assert plc.get("instance0.s") == -56
    assert plc.get("instance0.b") == 0xF0


def test_division_and_mod_follow_c():
    plc = prog("q := a / b; m := a MOD b; q2 := 7 / c; m2 := 7 MOD c;",
               "a : INT := -7; b : INT := 2; c : INT := -2; q : INT; m : INT; q2 : INT; m2 : INT;")
    plc.scan()
    assert (plc.get("instance0.q"), plc.get("instance0.m")) == (-3, -1)
    assert (plc.get("instance0.q2"), plc.get("instance0.m2")) == (-3, 1)


def test_real_is_float32_and_lreal_float64():
    plc = prog("r := a + b; l := c + d;", "a : REAL := 0.1; b : REAL := 0.2; r : REAL; "
                                          "c : LREAL := 0.1; d : LREAL := 0.2; l : LREAL;")
    plc.scan()
    assert float(plc.get("instance0.r")) == float(np.float32(np.float32(0.1) + np.float32(0.2)))
    assert abs(float(plc.get("instance0.r")) - 0.3000000119) < 1e-10
    assert plc.get("instance0.l") == 0.1 + 0.2


def test_real_to_int_rounds_half_to_even_trunc_toward_zero():
    plc = prog("a := REAL_TO_INT(x1); b := REAL_TO_INT(x2); c := REAL_TO_INT(x3); t := TRUNC(x4);",
               "x1 : REAL := 2.5; x2 : REAL := 3.5; x3 : REAL := -2.5; x4 : REAL := -2.7; "
               "a : INT; b : INT; c : INT; t : DINT;")
    plc.scan()
    assert [plc.get(f"instance0.{n}") for n in "abct"] == [2, 4, -2, -2]


def test_time_to_dint_gives_whole_seconds_as_openplc():
    plc = prog("d := TIME_TO_DINT(t); r := TIME_TO_REAL(t); t2 := DINT_TO_TIME(3);",
               "t : TIME := T#2s700ms; d : DINT; r : REAL; t2 : TIME;")
    plc.scan()
    assert plc.get("instance0.d") == 2
    assert float(plc.get("instance0.r")) == pytest.approx(2.7, abs=1e-6)
    assert plc.get("instance0.t2") == 3000


def test_precedence_expt_and_std_functions():
    plc = prog("a := 2 + 3 * 4 - 10 MOD 4; r := EXPT(x, 2.0) + SQRT(16.0); "
               "m := LIMIT(0, 150, 100) + MIN(3, 7) + MAX(3, 7); s := SEL(TRUE, 1, 2) + MUX(2, 10, 20, 30); "
               "w := SHL(w, 4) OR ROR(WORD#16#0001, 1); b := (a > 5) AND NOT (a = 0) XOR FALSE;",
               "a : INT; x : REAL := 3.0; r : REAL; m : INT; s : INT; w : WORD := 16#0F0F; b : BOOL;")
    plc.scan()
    assert plc.get("instance0.a") == 12
    assert float(plc.get("instance0.r")) == 13.0
    assert plc.get("instance0.m") == 110
    assert plc.get("instance0.s") == 32
    assert plc.get("instance0.w") == (0xF0F0 | 0x8000)
    assert plc.get("instance0.b") is True


# ------------------------------------------------------------------ control flow
def test_case_lists_ranges_and_else():
    plc = prog("CASE x OF 1, 2: y := 10; 3..5: y := 20; -3..-1: y := 30; ELSE y := 99; END_CASE;",
               "x : INT; y : INT;")
    got = {}
    for x in (1, 2, 3, 5, 6, -2, 0):
        plc.set("instance0.x", x)
        plc.scan()
        got[x] = plc.get("instance0.y")
    assert got == {1: 10, 2: 10, 3: 20, 5: 20, 6: 99, -2: 30, 0: 99}


def test_loops_exit_and_for_variable_after_loop():
    plc = prog("""
s := 0;
FOR i := 1 TO 10 BY 1 DO s := s + i; END_FOR;
after := i;
FOR j := 0 TO 100 DO IF j = 4 THEN EXIT; END_IF; END_FOR;
k := 0; WHILE k < 7 DO k := k + 2; END_WHILE;
n := 0; REPEAT n := n + 1; UNTIL n >= 3 END_REPEAT;
FOR d := 10 TO 1 BY -3 DO cnt := cnt + 1; END_FOR;
""", "i : INT; j : INT; k : INT; n : INT; s : INT; after : INT; d : INT; cnt : INT;")
    plc.scan()
    g = lambda n: plc.get(f"instance0.{n}")    # noqa: E731
    assert (g("s"), g("after"), g("j"), g("k"), g("n"), g("cnt"), g("d")) == (55, 11, 4, 8, 3, 4, -2)


def test_enum_struct_array_initialisers_and_multidim():
    src = """
TYPE
  Mode : (OFF, AUTO, MANUAL);
  Section : STRUCT rate : REAL := 1.5; on : BOOL; END_STRUCT;
END_TYPE
PROGRAM Main
  VAR
    m : Mode := AUTO;
    sec : Section;
    secs : ARRAY[1..3] OF Section;
    grid : ARRAY[0..1, 0..2] OF INT := [1, 2, 3, 2(7)];
    total : INT;
    i : INT; j : INT;
  END_VAR
  IF m = AUTO THEN m := MANUAL; END_IF;
  secs[2].on := TRUE;
  secs[2].rate := sec.rate * 2.0;
  total := 0;
  FOR i := 0 TO 1 DO FOR j := 0 TO 2 DO total := total + grid[i, j]; END_FOR; END_FOR;
END_PROGRAM
"""
    plc = SoftPLC.from_source(src, "e.st")
    assert plc.get("instance0.grid[1, 2]") == 0
    plc.scan()
    assert plc.get("instance0.m") == "MANUAL"
    assert plc.get("instance0.secs[2].on") is True
    assert float(plc.get("instance0.secs[2].rate")) == 3.0
    assert plc.get("instance0.total") == 1 + 2 + 3 + 7 + 7


def test_fb_instance_state_var_in_out_and_function():
    src = """
FUNCTION Clamp : REAL
  VAR_INPUT x : REAL; lo : REAL := 0.0; hi : REAL := 10.0; END_VAR
  IF x < lo THEN Clamp := lo; ELSIF x > hi THEN Clamp := hi; ELSE Clamp := x; END_IF;
END_FUNCTION
FUNCTION_BLOCK Acc
  VAR_INPUT incr : INT := 1; END_VAR
  VAR_IN_OUT total : INT; END_VAR
  VAR_OUTPUT calls : INT; END_VAR
  calls := calls + 1;
  total := total + incr;
END_FUNCTION_BLOCK
PROGRAM Main
  VAR a : Acc; b : Acc; t : INT; n : INT; c : REAL; END_VAR
  a(total := t);
  b(incr := 10, total := t, calls => n);
  c := Clamp(x := 12.5) + Clamp(-3.0);
END_PROGRAM
"""
    plc = SoftPLC.from_source(src, "fb.st")
    plc.scan(3)
    assert plc.get("instance0.t") == 33          # both instances update the caller's variable
    assert plc.get("instance0.a.calls") == 3 and plc.get("instance0.n") == 3
    assert float(plc.get("instance0.c")) == 10.0


def test_globals_and_external_and_two_tasks():
    src = """
PROGRAM Fast
  VAR_EXTERNAL shared : DINT; END_VAR
  VAR n : DINT; END_VAR
  n := n + 1; shared := shared + 1;
END_PROGRAM
PROGRAM Slow
  VAR_EXTERNAL shared : DINT; END_VAR
  VAR n : DINT; seen : DINT; END_VAR
  n := n + 1; seen := shared;
END_PROGRAM
CONFIGURATION C
  VAR_GLOBAL shared : DINT := 100; END_VAR
  RESOURCE R ON PLC
    TASK fast (INTERVAL := T#4ms, PRIORITY := 0);
    TASK slow (INTERVAL := T#10ms, PRIORITY := 1);
    PROGRAM f WITH fast : Fast;
    PROGRAM s WITH slow : Slow;
  END_RESOURCE
END_CONFIGURATION
"""
    plc = SoftPLC.from_source(src, "g.st")
    assert plc.tick_ms == 2
    plc.advance(0.1)
    assert plc.time_ms == 100
    assert plc.get("f.n") == 25 and plc.get("s.n") == 10
    assert plc.get("shared") == 125
    assert plc.get("s.seen") == 100 + 23      # last slow run at tick 90 ms, after fast at 88 ms


def test_retain_and_located_memory_survive_warm_restart_only():
    plc = prog("keep := keep + 1; lose := lose + 1; total := total + 0.5; fb();",
               "lose : INT; fb : Inner; END_VAR\n  VAR RETAIN\n keep : INT; END_VAR\n  VAR\n total AT %MD4 : REAL;")
    plc.scan(5)
    plc.warm_restart()
    assert (plc.get("instance0.keep"), plc.get("instance0.lose")) == (5, 0)
    assert plc.get("%MD4") == 2.5 and plc.get("instance0.fb.k") == 5   # RETAIN inside an FB too
    assert plc.time_ms == 0
    plc.scan(1)
    plc.cold_restart()
    assert (plc.get("instance0.keep"), plc.get("%MD4"), plc.get("instance0.fb.k")) == (0, 0.0, 0)


def test_located_addresses_and_input_image():
    plc = prog("out := inp; w := iw * 2; r2 := r * 2.0;",
               "inp AT %IX0.3 : BOOL; (* start button *)\n END_VAR VAR\n iw AT %IW2 : INT; END_VAR VAR\n"
               "out AT %QX1.0 : BOOL; w AT %QW0 : INT; END_VAR VAR\n r AT %MD12 : REAL; r2 AT %MD13 : REAL;")
    plc.set("%IX0.3", True)
    plc.set("%IW2", 21)
    plc.set("%MD12", 1.25)
    assert plc.get("instance0.inp") is False        # the image reaches the variable at the next scan
    plc.scan()
    assert plc.get("%QX1.0") is True and plc.get("%QW0") == 42 and float(plc.get("%MD13")) == 2.5
    recs = {r.address: r for r in plc.located()}
    assert recs["%IX0.3"].path == "instance0.inp" and recs["%IX0.3"].comment == "start button"
    assert recs["%MD12"].table == "holding_register" and recs["%MD12"].modbus_address == 2048 + 24
    assert recs["%QX1.0"].table == "coil" and recs["%QX1.0"].modbus_address == 8
    with pytest.raises(ValueError):
        plc.set("%IW2", 40000)
    with pytest.raises(KeyError):
        plc.get("instance0.nope")
    get, set_ = plc.accessor("instance0.iw")
    set_(7)
    assert get() == 7


# ------------------------------------------------------------------ faults
def test_division_by_zero_faults_with_position_and_safe_outputs():
    plc = prog("lamp := TRUE;\nIF go THEN\n  x := 10 / d;\nEND_IF;", "lamp AT %QX0.0 : BOOL; END_VAR VAR\n"
                                                                  "go : BOOL; d : INT; x : INT;")
    plc.scan(3)
    assert plc.get("%QX0.0") is True and plc.fault is None
    plc.set("instance0.go", True)
    plc.scan(5)
    f = plc.fault
    assert f is not None and "division by zero" in f.message
    assert (f.file, f.line, f.col) == ("t.st", 9, 3)
    assert plc.get("%QX0.0") is False
    t = plc.time_ms
    plc.scan(10)
    assert plc.time_ms == t                          # scanning stopped
    plc.warm_restart()
    assert plc.fault is None


def test_array_index_out_of_range_faults():
    plc = prog("a[i] := 1;", "a : ARRAY[0..9] OF INT; i : INT;")
    plc.set("instance0.i", 9)
    plc.scan()
    assert plc.fault is None
    plc.set("instance0.i", 10)
    plc.scan()
    assert plc.fault is not None and "index 10 outside 0..9" in plc.fault.message
    assert plc.fault.line == 6


def test_located_globals_and_real_reads_as_python_float():
    src = """
PROGRAM Main
  VAR_EXTERNAL start : BOOL; level : REAL; lamp : BOOL; END_VAR
  lamp := start AND level > 0.5;
END_PROGRAM
CONFIGURATION C
  VAR_GLOBAL start AT %IX2.0 : BOOL; END_VAR
  VAR_GLOBAL lamp AT %QX2.0 : BOOL; END_VAR
  VAR_GLOBAL level : REAL := 0.75; END_VAR
  RESOURCE R ON PLC
    TASK t (INTERVAL := T#20ms, PRIORITY := 0);
    PROGRAM p0 WITH t : Main;
  END_RESOURCE
END_CONFIGURATION
"""
    plc = SoftPLC.from_source(src, "glob.st")
    assert plc.tick_ms == 20
    plc.set("%IX2.0", True)
    plc.scan()
    assert plc.get("%QX2.0") is True and plc.get("lamp") is True
    level = plc.get("level")
    assert type(level) is float and level == 0.75
    assert {r.address: r.path for r in plc.located()} == {"%IX2.0": "start", "%QX2.0": "lamp"}


def test_typed_enum_literals_and_string_length_as_matiec_writes_them():
    src = """
TYPE Mode : (OFF, AUTO, MANUAL); END_TYPE
PROGRAM Main
  VAR m : Mode := Mode#AUTO; s : STRING[20] := 'a#b (* not a comment *)'; hits : INT; END_VAR
  IF m = Mode#AUTO THEN hits := hits + 1; m := Mode#MANUAL; END_IF;
  CASE m OF Mode#MANUAL: hits := hits + 10; END_CASE;
END_PROGRAM
"""
    plc = SoftPLC.from_source(src, "enum.st")
    plc.scan()
    assert plc.get("instance0.m") == "MANUAL" and plc.get("instance0.hits") == 11
    assert plc.get("instance0.s") == "a#b (* not a comment *)"
    from sim_plc.st import StError
    with pytest.raises(StError) as exc:
        SoftPLC.from_source(src.replace("m := Mode#MANUAL", "m := Mode#FAST"), "enum.st")
    assert "enum.st:5:" in str(exc.value) and "FAST is not a value of Mode" in str(exc.value)


def test_runaway_loop_faults_instead_of_hanging():
    plc = prog("WHILE TRUE DO\n  n := n + 1;\nEND_WHILE;", "n : DINT;")
    plc.scan()
    assert plc.fault is not None and "watchdog" in plc.fault.message
    assert plc.fault.line in (5, 6)


def test_a_for_loop_whose_variable_wraps_before_its_end_faults_instead_of_hanging():
    """C steps a SINT past 127 to -128 and goes on: without an EXIT the scan never ends. A loop whose
    last value plus the step still fits ends (1 TO 126 BY 3 stops at 127), one end further does not."""
    plc = prog("FOR i := 120 TO 127 DO\n  n := n + 1;\nEND_FOR;", "i : SINT; n : DINT;")
    plc.scan()
    assert plc.fault is not None and "FOR loop never ends" in plc.fault.message and plc.fault.line == 6
    plc = prog("FOR i := 1 TO e DO\n  n := n + 1;\nEND_FOR;", "i : SINT; e : SINT := 124; n : DINT;")
    plc.scan()
    assert plc.fault is None and plc.get("instance0.n") == 124 and plc.get("instance0.i") == 125
    plc = prog("FOR i := 1 TO e BY 3 DO\n  n := n + 1;\nEND_FOR;", "i : SINT; e : SINT := 126; n : DINT;")
    plc.scan()
    assert plc.fault is None and plc.get("instance0.n") == 42 and plc.get("instance0.i") == 127
    plc = prog("FOR i := 0 TO e BY 3 DO\n  n := n + 1;\nEND_FOR;", "i : SINT; e : SINT := 126; n : DINT;")
    plc.scan()
    assert plc.fault is not None and "FOR loop never ends" in plc.fault.message


def test_advance_carries_the_remainder_of_steps_shorter_than_a_tick():
    plc = SoftPLC.from_source("PROGRAM counter VAR n : DINT; END_VAR n := n + 1; END_PROGRAM")
    for _ in range(40):                      # 40 steps of 25 ms on a 10 ms task = 1 s
        plc.advance(0.025)
    assert plc.time_ms == 1000 and plc.get("instance0.n") == 100
    plc.warm_restart()
    plc.advance(0.025)
    assert plc.time_ms == 20


def test_task_interval_override_by_name():
    from sim_plc.program import load_sprayer, sprayer_sources
    plc = load_sprayer(task_ms=1)
    assert plc.tick_ms == 1
    plc.advance(0.5)
    assert plc.get("instance0.sprayer.clock.dt_s") == pytest.approx(0.001, rel=1e-3)
    with pytest.raises(KeyError, match="no_such_task"):
        SoftPLC.from_files(sprayer_sources(), task_ms={"no_such_task": 1})


def test_accessors_follow_the_instances_across_a_restart():
    plc = SoftPLC.from_source("PROGRAM counter VAR n : DINT; END_VAR n := n + 1; END_PROGRAM")
    get_n, set_n = plc.accessor("instance0.n")
    plc.scan(5)
    plc.cold_restart()
    plc.scan(2)
    assert get_n() == 2                       # not the old instance's 5
    set_n(40)
    plc.scan(1)
    assert plc.get("instance0.n") == 41


def test_mod_by_zero_is_zero_as_matiec_generates_it_and_division_by_zero_faults():
    plc = SoftPLC.from_source("PROGRAM modz VAR a : INT := 7; z : INT; r : INT := 5; q : INT; END_VAR\n"
                              "r := a MOD z;\nq := a / z;\nEND_PROGRAM", filename="m.st")
    plc.scan(1)
    assert plc.get("instance0.r") == 0
    assert plc.fault is not None and plc.fault.line == 3
