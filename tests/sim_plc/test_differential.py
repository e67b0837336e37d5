"""The differential suite: the soft PLC against the reference engine (MatIEC's C,
as OpenPLC compiles it), every located variable after every scan, bit for bit.

Programs: every standard function and function block the soft PLC provides,
the arithmetic that C evaluates its own way (REAL literals in double, integer
promotion and wrap), each block of plc/lib, and the whole sprayer program over
scripted scenarios and random inputs (tests/plc/test_differential_sprayer.py).
Each divergence found while building this suite is a case here.
"""
from __future__ import annotations

import random

from diffprog import Prog, random_trace
from sim_plc.matiec.differential import compare

INTS = ["SINT", "INT", "DINT", "LINT", "USINT", "UINT", "UDINT", "ULINT", "BYTE", "WORD", "DWORD", "LWORD"]
REALS = ["REAL", "LREAL"]
SIGNED = {"SINT", "INT", "DINT", "LINT"}
BITS = {"BYTE", "WORD", "DWORD", "LWORD"}
# REAL to integer is defined in C only where the value fits the destination: inputs stay there
FITS = {"SINT": (-120, 120), "INT": (-30000, 30000), "DINT": (-2e9, 2e9), "LINT": (-9e15, 9e15),
        "USINT": (0, 250), "UINT": (0, 65000), "UDINT": (0, 4e9), "ULINT": (0, 9e15),
        "BYTE": (0, 250), "WORD": (0, 65000), "DWORD": (0, 4e9), "LWORD": (0, 9e15)}


def assert_equal(report):
    assert report.differences == 0, report.summary()
    assert report.compared > 0


def run(openplc, prog: Prog, nscans: int, seed: int, domains=None, p_change=0.3, head: str = ""):
    """prog over a random trace of nscans from seed, through both engines; head: the blocks and
    types it uses, written before it."""
    rng = random.Random(seed)
    events = random_trace(rng, prog.inputs, nscans, p_change, domains)
    return compare(openplc, head + prog.text(), events, nscans, f"{prog.name}.st")


def _real_in(lo, hi):
    def gen(rng):
        if rng.random() < 0.3:
            return rng.randint(int(lo) * 2, int(hi) * 2) / 2.0          # exact halves: rounding ties
        return rng.uniform(lo, hi)
    return gen


# ------------------------------------------------------------------ conversions
def test_every_conversion_between_numeric_types(openplc):
    p = Prog("conversions")
    domains = {}
    for t in INTS:
        p.inp(f"i_{t.lower()}", t)
    for dst in INTS:                               # REAL/LREAL -> integer, inside the destination's range
        lo, hi = FITS[dst]
        for src in REALS:
            name = p.inp(f"r_{src.lower()}_{dst.lower()}", src)
            domains[name] = _real_in(lo, hi)
            p.out(f"o_{src.lower()}_{dst.lower()}", dst, f"{src}_TO_{dst}({name})")
    p.inp("r_real", "REAL")
    p.inp("r_lreal", "LREAL")
    for src in INTS:
        for dst in INTS + REALS:
            if src != dst:
                p.out(f"o_{src.lower()}_{dst.lower()}", dst, f"{src}_TO_{dst}(i_{src.lower()})")
    p.out("o_real_lreal", "LREAL", "REAL_TO_LREAL(r_real)")
    p.out("o_lreal_real", "REAL", "LREAL_TO_REAL(r_lreal)")
    for t in INTS:
        p.out(f"o_bool_{t.lower()}", t, f"BOOL_TO_{t}(i_int > 0)")
        p.out(f"o_{t.lower()}_bool", "BOOL", f"{t}_TO_BOOL(i_{t.lower()})")
    domains = {k + ("_w" if k.startswith("i_") and k[2:].upper() in ("SINT", "USINT", "BYTE") else ""): v
               for k, v in domains.items()}
    assert_equal(run(openplc, p, 400, seed=1, domains=domains))


def test_time_conversions_and_trunc(openplc):
    p = Prog("time_conversions")
    p.inp("i", "INT")
    p.inp("d", "DINT")
    p.inp("r", "REAL")
    p.inp("x", "LREAL")
    p.locals += ["t1 : TIME;", "t2 : TIME;"]
    p.body += ["t1 := INT_TO_TIME(i);", "t2 := DINT_TO_TIME(d);"]
    p.out("o_t1_real", "REAL", "TIME_TO_REAL(t1)")
    p.out("o_t2_lreal", "LREAL", "TIME_TO_LREAL(t2 + T#250ms)")
    p.out("o_t_dint", "DINT", "TIME_TO_DINT(t2 - T#1500ms)")
    p.out("o_t_int", "INT", "TIME_TO_INT(T#2700ms + t1)")
    p.out("o_t_ms", "REAL", "TIME_TO_REAL(T#1h2m3s40ms) * 1000.0")
    p.out("o_cmp", "BOOL", "t1 > t2")
    p.out("o_trunc_r", "DINT", "TRUNC(r)")
    p.out("o_trunc_x", "LINT", "TRUNC(x)")
    domains = {"i": lambda rng: rng.randint(-3000, 3000), "d": lambda rng: rng.randint(-100000, 100000),
               "r": _real_in(-1e6, 1e6), "x": _real_in(-1e12, 1e12)}
    assert_equal(run(openplc, p, 300, seed=2, domains=domains))


# ------------------------------------------------------------------ numeric functions
def test_numeric_functions_on_real_and_lreal(openplc):
    p = Prog("numeric_functions")
    for t in REALS:
        k = t.lower()
        a = p.inp(f"a_{k}", t)
        b = p.inp(f"b_{k}", t)
        c = p.inp(f"c_{k}", t)
        u = p.inp(f"u_{k}", t)        # in [-1, 1] for ASIN / ACOS, positive for SQRT / LN / LOG
        for fn in ("ABS", "SQRT", "LN", "LOG", "EXP", "SIN", "COS", "TAN", "ATAN"):
            arg = u if fn in ("SQRT", "LN", "LOG") else a
            arg = f"{arg} * 0.001" if fn == "EXP" else arg
            p.out(f"o_{fn.lower()}_{k}", t, f"{fn}({arg})")
        for fn in ("ASIN", "ACOS"):
            p.out(f"o_{fn.lower()}_{k}", t, f"{fn}({u} - 1.0)")
        p.out(f"o_expt_{k}", t, f"EXPT({u}, {c} * 0.01)")
        p.out(f"o_min_{k}", t, f"MIN({a}, {b}, {c})")
        p.out(f"o_max_{k}", t, f"MAX({a}, {b})")
        p.out(f"o_limit_{k}", t, f"LIMIT({b}, {a}, {c})")
        p.out(f"o_sel_{k}", t, f"SEL({a} > {b}, {a}, {c})")
        p.out(f"o_mux_{k}", t, f"MUX(REAL_TO_INT(ABS(LREAL_TO_REAL({'REAL_TO_LREAL' if t == 'REAL' else ''}({u})))) MOD 3, {a}, {b}, {c})")
        p.out(f"o_move_{k}", t, f"MOVE({a})")
        p.out(f"o_arith_{k}", t, f"({a} + {b}) * {c} - {a} / ({b} + 0.5)")
    domains = {}
    for k in ("real", "lreal"):
        domains[f"u_{k}"] = lambda rng: rng.uniform(0.0, 2.0)
        domains[f"a_{k}"] = lambda rng: rng.uniform(-50.0, 50.0)
        domains[f"c_{k}"] = lambda rng: rng.uniform(-200.0, 200.0)
    assert_equal(run(openplc, p, 400, seed=3, domains=domains))


def test_integer_functions_shifts_and_bit_strings(openplc):
    p = Prog("integer_functions")
    for t in INTS:
        k = t.lower()
        a = p.inp(f"a_{k}", t)
        b = p.inp(f"b_{k}", t)
        p.out(f"o_min_{k}", t, f"MIN({a}, {b})")
        p.out(f"o_max_{k}", t, f"MAX({a}, {b}, {t}#7)")
        p.out(f"o_limit_{k}", t, f"LIMIT({t}#3, {a}, {t}#100)")
        p.out(f"o_sel_{k}", t, f"SEL({a} < {b}, {b}, {a})")
        if t not in BITS:                          # bit strings have no arithmetic in MatIEC
            p.out(f"o_add_{k}", t, f"{a} + {b} - {t}#1")
            p.out(f"o_mul_{k}", t, f"{a} * {b}")
            p.out(f"o_div_{k}", t, f"{a} / SEL({b} = 0, {b}, {t}#3)")
            p.out(f"o_mod_{k}", t, f"{a} MOD {b}")
            p.out(f"o_cmp_{k}", "BOOL", f"{a} + {b} > {a}")
            p.out(f"o_sub_cmp_{k}", "BOOL", f"{a} - {t}#1 < {a}")
        if t in SIGNED:
            p.out(f"o_abs_{k}", t, f"ABS({a})")
            p.out(f"o_neg_{k}", t, f"-{a}")
        if t in BITS:
            p.out(f"o_shl_{k}", t, f"SHL({a}, 3)")
            p.out(f"o_shr_{k}", t, f"SHR({a}, 2)")
            p.out(f"o_rol_{k}", t, f"ROL({a}, 5)")
            p.out(f"o_ror_{k}", t, f"ROR({a}, 1)")
            p.out(f"o_not_{k}", t, f"NOT {a}")
            p.out(f"o_and_{k}", t, f"({a} AND NOT {b}) OR ({a} XOR {b})")
            p.out(f"o_not_cmp_{k}", "BOOL", f"NOT {a} = {t}#0")
            p.out(f"o_notor_cmp_{k}", "BOOL", f"(NOT {a} OR {b}) > {b}")
    assert_equal(run(openplc, p, 400, seed=4))


# ------------------------------------------------------------------ C's own arithmetic
SEMANTICS_BODY = """
  (* a REAL literal is a C double: x * 0.1 is computed in double, rounded once when stored *)
  o_lit_mul := x * 0.1;
  o_lit_nested := x * (1.0 - y) + y * 0.3;
  o_lit_cmp := x * 0.1 > y;
  o_lit_cmp2 := y > 0.1;
  o_lit_neg := -0.1 * x;
  o_lit_div := x / 3.0;
  o_typed := x * REAL#0.1;
  o_const := x * TENTH;
  o_func_arg := ABS(x - 0.1) * 0.5;
  o_conv_arg := REAL_TO_INT(x * 0.5);
  o_lreal_acc := o_lreal_acc + REAL_TO_LREAL(x * 0.01);
  o_real_acc := o_real_acc + x * 0.001;
  o_int_to_real := INT_TO_REAL(i) / 3.0 * 0.7;
  (* integers: C promotes INT to int, but not DINT / UDINT: those wrap in the expression *)
  o_udint_cmp := u - 1 > 5;
  o_udint_div := (u - 10) / 7;
  o_dint_cmp := d + 2147483000 > 0;
  o_int_cmp := i + 32000 > 0;
  o_int_min := MIN(i + 32000, 100);
  o_word_not := NOT w = 16#FFFF;
  o_word_notor := (NOT w OR w) = 16#FFFF;
  o_mod_neg := i MOD 7;
  o_div_neg := i / 7;
  (* a FOR loop's variable ends one step past the bound, as C's for loop leaves it *)
  FOR k := 1 TO LIMIT(0, i MOD 10, 9) DO
    acc := acc + INT_TO_DINT(k);
  END_FOR;
  o_for_k := k;
  o_for_acc := acc;
  CASE i MOD 5 OF
    0: o_case := 10;
    1, 2: o_case := 20;
    -4..-1: o_case := -1;
  ELSE
    o_case := 99;
  END_CASE;
"""


def test_c_arithmetic_real_literals_promotion_and_wrap(openplc):
    p = Prog("semantics")
    p.inp("x", "REAL", "9.0")
    p.inp("y", "REAL", "0.1")
    p.inp("i", "INT")
    p.inp("d", "DINT")
    p.inp("u", "UDINT")
    p.inp("w", "WORD")
    for name, t in [("o_lit_mul", "REAL"), ("o_lit_nested", "REAL"), ("o_lit_cmp", "BOOL"), ("o_lit_cmp2", "BOOL"),
                    ("o_lit_neg", "REAL"), ("o_lit_div", "REAL"), ("o_typed", "REAL"), ("o_const", "REAL"),
                    ("o_func_arg", "REAL"), ("o_conv_arg", "INT"), ("o_lreal_acc", "LREAL"), ("o_real_acc", "REAL"),
                    ("o_int_to_real", "REAL"), ("o_udint_cmp", "BOOL"), ("o_udint_div", "UDINT"),
                    ("o_dint_cmp", "BOOL"), ("o_int_cmp", "BOOL"), ("o_int_min", "INT"), ("o_word_not", "BOOL"),
                    ("o_word_notor", "BOOL"), ("o_mod_neg", "INT"), ("o_div_neg", "INT"), ("o_for_k", "INT"),
                    ("o_for_acc", "DINT"), ("o_case", "INT")]:
        p.out(name, t)
    p.locals += ["k : INT;", "acc : DINT;"]
    p.constants.append("TENTH : REAL := 0.1;")
    p.body.append(SEMANTICS_BODY)
    domains = {"x": _real_in(-100.0, 100.0), "y": _real_in(-1.0, 1.0)}
    rng = random.Random(5)
    events = [(0, "%MD0", 9.0), (0, "%MD1", 0.1)] + random_trace(rng, p.inputs, 500, 0.3, domains)[2:]
    assert_equal(compare(openplc, p.text(), events, 500, "semantics.st"))


# ------------------------------------------------------------------ standard function blocks
STD_BLOCKS = [("TON", "IN", "PT"), ("TOF", "IN", "PT"), ("TP", "IN", "PT")]
COUNTERS = ["", "_DINT", "_LINT", "_UDINT", "_ULINT"]


def test_integer_literals_as_bool_and_bit_strings_as_iec2c_types_them(openplc):
    """0 and 1 (in any base, unsigned) are BOOL literals where a BOOL is expected, and an integer
    literal operand of NOT / AND / OR / XOR or shifted by SHL / SHR / ROL / ROR takes the bit string
    the context wants (NOT 0 in a WORD is 16#FFFF, SHL(16#81, 1) in a BYTE 16#02): iec2c takes them
    so, and the soft PLC must compute them as its C does."""
    p = Prog("literals_as_bool")
    p.inp("b", "BOOL")
    p.inp("w", "WORD")
    p.inp("d", "DWORD")
    p.inp("y", "BYTE")
    p.inp("k", "INT")
    p.locals += ["n : INT;", "c : BOOL := 1;"]
    p.body += ["IF 1 THEN n := n + 1; END_IF;", "IF 0 THEN n := n + 100; END_IF;", "WHILE 0 DO n := 0; END_WHILE;",
               "IF NOT 0 AND b THEN n := n + 2; END_IF;", "c := c XOR 1;"]
    for name, t, expr in [("o_one", "BOOL", "1"), ("o_zero", "BOOL", "16#0"), ("o_bin", "BOOL", "2#1"),
                          ("o_eq", "BOOL", "1 = b"), ("o_xor", "BOOL", "b XOR 1"), ("o_and", "BOOL", "b AND NOT 0"),
                          ("o_sel", "BOOL", "SEL(b, 1, 0)"), ("o_move", "BOOL", "MOVE(+1)"), ("o_or", "BOOL", "1 OR 0"),
                          ("o_c", "BOOL", "c"), ("o_not_w", "WORD", "NOT 0"), ("o_w_mask", "WORD", "w AND NOT 1"),
                          ("o_w_or", "WORD", "16#F0 OR 16#0F"), ("o_w_xor", "WORD", "1 XOR w"),
                          ("o_d", "DWORD", "d AND NOT 16#FF"), ("o_d_not", "DWORD", "NOT 0"), ("o_y_not", "BYTE", "NOT 0"),
                          ("o_y", "BYTE", "y XOR NOT 16#0F"), ("o_n", "INT", "n"),
                          ("o_shl_w", "WORD", "SHL(1, k)"), ("o_rol_w", "WORD", "ROL(1, k + 12)"),
                          ("o_shr_w", "WORD", "SHR(16#F0F0, k)"), ("o_not_shl", "WORD", "NOT SHL(1, k)"),
                          ("o_shl_or", "WORD", "SHL(1, k) OR w"), ("o_shl_eq", "BOOL", "SHL(1, k) = w"),
                          ("o_shl_y", "BYTE", "SHL(16#81, k)"), ("o_ror_y", "BYTE", "ROR(1, k)"),
                          ("o_shl_d", "DWORD", "SHL(1, k + 16)"), ("o_shl_i", "INT", "WORD_TO_INT(SHL(3, k))")]:
        p.out(name, t, expr)
    assert_equal(run(openplc, p, 80, seed=11, domains={"k": lambda rng: rng.randint(0, 15)}))


def test_standard_function_blocks(openplc):
    p = Prog("std_blocks")
    ins = [p.inp(f"b{i}", "BOOL") for i in range(6)]
    p.inp("pv", "INT")
    for k, (fb, _, _) in enumerate(STD_BLOCKS):
        for j, pt in enumerate(("T#0ms", "T#30ms", "T#120ms")):
            inst = f"i_{fb.lower()}_{j}"
            p.locals.append(f"{inst} : {fb};")
            p.body.append(f"{inst}(IN := {ins[(k + j) % 6]}, PT := {pt});")
            p.out(f"o_{inst}_q", "BOOL", f"{inst}.Q")
            p.out(f"o_{inst}_et", "REAL", f"TIME_TO_REAL({inst}.ET)")
    for fb, args, outs in [("R_TRIG", "CLK := b0", ["Q"]), ("F_TRIG", "CLK := b1", ["Q"]),
                           ("SR", "S1 := b2, R := b3", ["Q1"]), ("RS", "S := b2, R1 := b3", ["Q1"])]:
        inst = f"i_{fb.lower()}"                # an instance may not be named like its type
        p.locals.append(f"{inst} : {fb};")
        p.body.append(f"{inst}({args});")
        for o in outs:
            p.out(f"o_{inst}_{o.lower()}", "BOOL", f"{inst}.{o}")
    for sfx in COUNTERS:
        t = {"": "INT", "_DINT": "DINT", "_LINT": "LINT", "_UDINT": "UDINT", "_ULINT": "ULINT"}[sfx]
        for fb, args, outs in [("CTU", "CU := b0, R := b4, PV := {pv}", ["Q", "CV"]),
                               ("CTD", "CD := b1, LD := b5, PV := {pv}", ["Q", "CV"]),
                               ("CTUD", "CU := b0, CD := b1, R := b4, LD := b5, PV := {pv}", ["QU", "QD", "CV"])]:
            inst = f"i_{fb.lower()}{sfx.lower()}"
            p.locals.append(f"{inst} : {fb}{sfx};")
            p.body.append(f"{inst}({args.format(pv=f'INT_TO_{t}(pv)' if t != 'INT' else 'pv')});")
            for o in outs:
                p.out(f"o_{inst}_{o.lower()}", t if o == "CV" else "BOOL", f"{inst}.{o}")
    domains = {"pv": lambda rng: rng.randint(-3, 12)}
    assert_equal(run(openplc, p, 3000, seed=6, domains=domains, p_change=0.08))


# ------------------------------------------------------------------ what the compiler writes out
UNROLL_FB = """
FUNCTION_BLOCK FB_Unroll
  VAR_INPUT
    n : INT;
    gain : REAL;
    go : BOOL;
    v : INT;
  END_VAR
  VAR_OUTPUT
    acc : DINT;
    bits : WORD;
    r : REAL;
    k_after : INT;
    j_after : INT;
    hit : INT;
  END_VAR
  VAR
    k : INT;
    j : INT;
    arr : ARRAY[1..5] OF REAL;
  END_VAR
  IF NOT go THEN
    hit := -1;
    RETURN;
  END_IF;
  acc := 0;
  bits := 0;
  FOR k := 1 TO LIMIT(1, n, 5) DO
    bits := bits OR SHL(WORD#1, k - 1);
    arr[k] := INT_TO_REAL(k) * gain + INT_TO_REAL(v) * 0.1;
    FOR j := 3 TO 1 BY -1 DO
      acc := acc + INT_TO_DINT(k * j + v);
    END_FOR;
  END_FOR;
  k_after := k;
  j_after := j;
  hit := 0;
  FOR k := 5 TO 1 BY -2 DO
    IF arr[k] > 2.0 THEN
      hit := k;
      EXIT;
    END_IF;
  END_FOR;
  IF v > 100 THEN
    RETURN;
  END_IF;
  r := arr[1] + arr[2] * 0.1 + arr[5];
END_FUNCTION_BLOCK
"""


def test_loops_written_out_constant_inputs_and_returns_in_inlined_blocks(openplc):
    """FOR loops of constant bounds (a LIMIT of a constant input) written out, nested, and one
    with an EXIT kept; inputs given constants, BOOL ones that drop a branch; RETURN in a block
    written into its caller; and the same block with inputs that vary, which stays general."""
    p = Prog("unroll")
    v, nv, g = p.inp("v", "INT"), p.inp("nv", "INT"), p.inp("g", "REAL")
    e = p.inp("e", "BOOL")
    for inst, args in [("u_const", f"n := 4, gain := 0.5, go := TRUE, v := {v}"),
                       ("u_off", f"n := 3, gain := 1.5, go := FALSE, v := {v}"),
                       ("u_var", f"n := {nv}, gain := {g}, go := {e}, v := {v}")]:
        p.locals.append(f"{inst} : FB_Unroll;")
        p.body.append(f"{inst}({args});")
        for o, t in [("acc", "DINT"), ("bits", "WORD"), ("r", "REAL"), ("k_after", "INT"), ("j_after", "INT"),
                     ("hit", "INT")]:
            p.out(f"o_{inst}_{o}", t, f"{inst}.{o}")
    domains = {"nv": lambda rng: rng.randint(-3, 8), "g": _real_in(-10.0, 10.0),
               "v": lambda rng: rng.choice([rng.randint(-300, 300), rng.randint(-32768, 32767)])}
    assert_equal(run(openplc, p, 400, seed=7, domains=domains, head=UNROLL_FB))


FOLD_FB = """
FUNCTION_BLOCK FB_Fold
  VAR_INPUT
    lo : REAL;
    hi : REAL;
    x : REAL;
    n : INT;
    d : DINT;
  END_VAR
  VAR_OUTPUT
    y : REAL;
    z : REAL;
    q : BOOL;
    m : INT;
    w : DINT;
  END_VAR
  VAR
    k : INT;
    c : REAL;
  END_VAR
  y := LIMIT(MIN(lo, hi), x, MAX(lo, hi)) + (hi - lo) * 0.1 + (hi / lo);
  q := (hi > lo AND x > lo) OR (lo = hi);
  k := LIMIT(0, 7, 5);
  m := WORD_TO_INT(SHL(WORD#1, k - 1)) + n / (k - 4) + MIN(k, 3) * n;
  c := INT_TO_REAL(k) / REAL#3.0;
  z := c * x - REAL#-0.0 + LIMIT(REAL#-0.0, x, REAL#0.0);
  w := d * DINT#65536 + DINT#2147483647 + DINT#1 + INT_TO_DINT(k) * d;
END_FUNCTION_BLOCK
"""


def test_constant_parts_folded_as_the_scan_would_compute_them(openplc):
    """Blocks given constant inputs (LIMIT / MIN / MAX of constants, REAL arithmetic with double
    literals, -0.0, integer wrap and promotion, a variable given one value) beside the same
    block given varying inputs."""
    p = Prog("fold")
    x, n, d, lo = p.inp("x", "REAL"), p.inp("n", "INT"), p.inp("d", "DINT"), p.inp("lo", "REAL")
    for inst, args in [("f_const", f"lo := 1.5, hi := REAL#4.0E-3, x := {x}, n := {n}, d := {d}"),
                       ("f_same", f"lo := REAL#2.5, hi := REAL#2.5, x := {x}, n := {n}, d := {d}"),
                       ("f_var", f"lo := {lo}, hi := {x} * 2.0, x := {x}, n := {n}, d := {d}")]:
        p.locals.append(f"{inst} : FB_Fold;")
        p.body.append(f"{inst}({args});")
        for o, t in [("y", "REAL"), ("z", "REAL"), ("q", "BOOL"), ("m", "INT"), ("w", "DINT")]:
            p.out(f"o_{inst}_{o}", t, f"{inst}.{o}")
    domains = {"x": _real_in(-10.0, 10.0), "lo": _real_in(-3.0, 3.0), "n": lambda rng: rng.randint(-32768, 32767),
               "d": lambda rng: rng.randint(-2**31, 2**31 - 1)}
    assert_equal(run(openplc, p, 300, seed=8, domains=domains, head=FOLD_FB))


INPUT_COPY = """
TYPE
  T_Pair : STRUCT
    x : REAL;
    n : INT;
  END_STRUCT;
END_TYPE

FUNCTION_BLOCK FB_InCopy
  VAR_INPUT
    a : ARRAY [1..3] OF INT;
    r : T_Pair;
  END_VAR
  VAR_OUTPUT
    s : INT;
    t : REAL;
  END_VAR
  a[1] := a[1] + 100;
  r.x := r.x * 2.0;
  r.n := r.n + 1;
  s := a[1] + a[2] + a[3];
  t := r.x;
END_FUNCTION_BLOCK
"""


def test_array_and_struct_inputs_are_copied_in(openplc):
    """An ARRAY or STRUCT input is the block's own copy, as in C: the block changing it leaves
    the caller's variable alone, and the caller changing its variable after the call leaves the
    block's input as the call gave it (found sharing the caller's list: 301, not 101, after 3 scans)."""
    p = Prog("incopy")
    v, x = p.inp("v", "INT"), p.inp("x", "REAL")
    p.locals += ["src : ARRAY [1..3] OF INT := [1, 2, 3];", "rec : T_Pair;", "m : FB_InCopy;"]
    p.body += [f"src[2] := {v};", f"rec.x := {x};", "m(a := src, r := rec);", "src[3] := src[3] + 1;",
               "rec.n := rec.n + 5;"]
    for name, t, expr in [("o_src1", "INT", "src[1]"), ("o_src3", "INT", "src[3]"), ("o_a1", "INT", "m.a[1]"),
                          ("o_a3", "INT", "m.a[3]"), ("o_s", "INT", "m.s"), ("o_t", "REAL", "m.t"),
                          ("o_recx", "REAL", "rec.x"), ("o_recn", "INT", "rec.n"), ("o_rn", "INT", "m.r.n")]:
        p.out(name, t, expr)
    domains = {"v": lambda rng: rng.randint(-300, 300), "x": _real_in(-100.0, 100.0)}
    assert_equal(run(openplc, p, 60, seed=11, domains=domains, head=INPUT_COPY))


OUTPUT_COPY = """
FUNCTION_BLOCK FB_OutCopy
  VAR_INPUT
    v : INT;
  END_VAR
  VAR_OUTPUT
    o : ARRAY [1..3] OF INT;
    p : T_Pair;
  END_VAR
  o[1] := o[1] + v;
  o[2] := v;
  p.n := p.n + 1;
  p.x := INT_TO_REAL(v) * 0.5;
END_FUNCTION_BLOCK
"""


def test_array_and_struct_outputs_are_copied_out(openplc):
    """An ARRAY or STRUCT output given to a variable of the caller (o => dst) is copied: the
    caller changing dst afterwards leaves the block's output alone, and the block's next call
    leaves dst as it was until the copy."""
    p = Prog("outcopy")
    v = p.inp("v", "INT")
    p.locals += ["dst : ARRAY [1..3] OF INT;", "rec : T_Pair;", "m : FB_OutCopy;"]
    p.body += [f"m(v := {v}, o => dst, p => rec);", "dst[1] := dst[1] * 2;", "dst[3] := dst[3] + 7;",
               "rec.n := rec.n + 10;"]
    for name, t, expr in [("o_d1", "INT", "dst[1]"), ("o_d3", "INT", "dst[3]"), ("o_m1", "INT", "m.o[1]"),
                          ("o_m3", "INT", "m.o[3]"), ("o_recn", "INT", "rec.n"), ("o_pn", "INT", "m.p.n"),
                          ("o_px", "REAL", "m.p.x")]:
        p.out(name, t, expr)
    assert_equal(run(openplc, p, 60, seed=12,
                     domains={"v": lambda rng: rng.randint(-50, 50)},
                     head=INPUT_COPY + OUTPUT_COPY))



# ------------------------------------------------------------------ found by the random programs (tests/randprog.py)
RETURN_IN_FOR = """
FUNCTION_BLOCK FB_RetFor
  VAR_INPUT
    go : BOOL;
  END_VAR
  VAR_OUTPUT
    kout : INT;
  END_VAR
  VAR
    k : INT;
  END_VAR
  kout := k;
  FOR k := 1 TO 5 DO
    IF go THEN
      RETURN;
    END_IF;
  END_FOR;
END_FUNCTION_BLOCK
"""


def test_return_inside_a_for_loop_of_constant_bounds_leaves_its_variable(openplc):
    """A RETURN in a FOR loop of constant bounds leaves the loop variable at the value of that
    run (1 here), as C's loop does; the loop written out stored it only after its last run, so a
    RETURN left the old value (random program seed 6: 0 for 1)."""
    p = Prog("retfor")
    go = p.inp("go", "BOOL")
    p.locals.append("r : FB_RetFor;")
    p.body.append(f"r(go := {go});")
    p.out("o_k", "INT", "r.kout")
    assert_equal(run(openplc, p, 60, seed=13, head=RETURN_IN_FOR))


ARG_ORDER = """
FUNCTION_BLOCK FB_Order
  VAR_INPUT
    b : INT;
    a : INT;
  END_VAR
  VAR_OUTPUT
    s : INT;
    y : INT;
    z : INT;
  END_VAR
  s := a * 10 + b;
  y := a;
  z := b;
END_FUNCTION_BLOCK
"""


def test_call_arguments_are_taken_in_the_blocks_order_of_declaration(openplc):
    """MatIEC sets a call's inputs and takes its outputs in the order the block declares them,
    whatever the call's order: an input given its own instance's other input sees it set only if
    declared after it, and two outputs given to one variable leave the one declared last (random
    program seed 10: f(a := x, b := f.a) gave b the new a)."""
    p = Prog("argorder")
    x = p.inp("x", "INT")
    p.locals += ["f : FB_Order;", "g : FB_Order;", "v : INT;", "w : INT;"]
    p.body += [f"f(a := {x}, b := f.a);", f"g(b := g.a, a := {x} + 1, z => v, y => v);", "g(y => w, z => w);"]
    for name, expr in [("o_fs", "f.s"), ("o_gs", "g.s"), ("o_v", "v"), ("o_w", "w")]:
        p.out(name, "INT", expr)
    assert_equal(run(openplc, p, 60, seed=14, domains={"x": lambda rng: rng.randint(-300, 300)}, head=ARG_ORDER))


def test_abs_of_minus_zero_and_nan_keeps_the_sign(openplc):
    """MatIEC's ABS is op < 0 ? -op : op: ABS(-0.0) is -0.0 and a NaN keeps its sign bit; Python's
    abs cleared it (random program seed 5: 0.0 for -0.0)."""
    p = Prog("abs_zero")
    r, x = p.inp("r", "REAL"), p.inp("x", "LREAL")
    p.out("o_r", "REAL", f"ABS({r})")
    p.out("o_x", "LREAL", f"ABS({x})")
    p.out("o_rx", "REAL", f"ABS({r} * 0.0)")
    nan = float("nan")
    domains = {"r": lambda rng: rng.choice([-0.0, 0.0, -1.5, 2.0, -nan, nan]),
               "x": lambda rng: rng.choice([-0.0, 0.0, -1.5, 2.0, -nan, nan])}
    assert_equal(run(openplc, p, 60, seed=15, domains=domains, p_change=0.5))


IN_OUT_ORDER = """
FUNCTION_BLOCK FB_IoAfter
  VAR_OUTPUT
    o : INT;
    arr : T_Three;
  END_VAR
  VAR_IN_OUT
    io : INT;
    ioa : T_Three;
  END_VAR
  o := o + 1;
  io := io + 10;
  arr[1] := arr[1] + 1;
  ioa[1] := ioa[1] + 10;
END_FUNCTION_BLOCK

FUNCTION_BLOCK FB_IoBefore
  VAR_IN_OUT
    io : INT;
    ioa : T_Three;
  END_VAR
  VAR_OUTPUT
    o : INT;
    arr : T_Three;
  END_VAR
  o := o + 1;
  io := io + 10;
  arr[1] := arr[1] + 1;
  ioa[1] := ioa[1] + 10;
END_FUNCTION_BLOCK
"""


def test_in_outs_are_copied_in_and_back_in_the_order_of_declaration(openplc):
    """MatIEC's C copies a block's in-out in before the call and back after it, by value (an
    ARRAY too), in its place among the outputs: an output given to the in-out's own variable
    wins only if declared after the in-out (random program seed 3008: the array in-out was the
    caller's list itself, and an elementary one was copied back before the outputs)."""
    p = Prog("inout_order")
    v = p.inp("v", "INT")
    p.locals += ["fa : FB_IoAfter;", "fb : FB_IoBefore;", "a : INT;", "b : INT;", "xa : T_Three;", "xb : T_Three;"]
    p.body += [f"a := a + {v};", "fa(o => a, io := a, arr => xa, ioa := xa);",
               "fb(io := b, o => b, ioa := xb, arr => xb);"]
    for name, expr in [("o_a", "a"), ("o_b", "b"), ("o_xa", "xa[1]"), ("o_xb", "xb[1]"), ("o_fa", "fa.arr[1]")]:
        p.out(name, "INT", expr)
    assert_equal(run(openplc, p, 60, seed=16, domains={"v": lambda rng: rng.randint(-5, 5)},
                     head="TYPE\n  T_Three : ARRAY [1..3] OF INT;\nEND_TYPE\n" + IN_OUT_ORDER))


def test_a_for_loops_end_that_reads_its_own_variable_is_evaluated_before_each_run(openplc):
    """C evaluates a FOR loop's end again before each run, after setting the variable: an end
    that reads the variable is not a fixed bound (random program seed 2106: FOR k := 1 TO
    LIMIT(0, k, 2) ran twice in C, not at all when the end was taken once with k's old value)."""
    p = Prog("for_end_self")
    n = p.inp("n", "INT")
    p.locals += ["k : INT;", "j : INT;", "runs : INT;"]
    p.body += [f"k := {n};", "runs := 0;", "FOR k := 1 TO LIMIT(0, k, 2) DO", "  runs := runs + 1;", "END_FOR;",
               f"j := {n};", "FOR j := 5 TO MAX(j - 2, 0) BY -1 DO", "  runs := runs + 10;", "END_FOR;"]
    p.out("o_k", "INT", "k")
    p.out("o_j", "INT", "j")
    p.out("o_runs", "INT", "runs")
    assert_equal(run(openplc, p, 60, seed=17, domains={"n": lambda rng: rng.randint(-3, 8)}, p_change=0.5))


def test_mod_of_a_value_outside_its_type_is_wrapped_where_c_casts_it(openplc):
    """(100 - u) MOD 19 of a UINT u is computed in C's int: negative, as the dividend; passed to
    MIN (a UINT parameter) it wraps to 65521 and more. The MOD was taken to need no wrap, so MIN
    compared -15 (random program seed 2073: 65533 for 2292)."""
    p = Prog("mod_wrap")
    u, i = p.inp("u", "UINT"), p.inp("i", "INT")
    p.out("o_min", "UINT", f"MIN((100 - {u}) MOD 19, 2292)")
    p.out("o_max", "INT", f"MAX(({i} + 32000) MOD 30000, -5)")
    p.out("o_sel", "UINT", f"SEL({u} > 5, UINT#3, ({u} - 200) MOD 7)")
    assert_equal(run(openplc, p, 80, seed=18, p_change=0.5))


def test_a_case_selector_is_wrapped_to_its_type(openplc):
    """MatIEC stores a CASE selector in a variable of its type (UINT __case_expression = x + 5;):
    a UINT x + 5 computed in C's int wraps before the labels are compared (random program seed
    5100: x = 65535 took the 3..5 branch in C, none in the soft PLC)."""
    p = Prog("case_wrap")
    u, i = p.inp("u", "UINT"), p.inp("i", "INT")
    p.locals += ["a : INT;", "b : INT;"]
    p.body += [f"CASE {u} + 5 OF", "  0..1: a := 1;", "  3..5: a := 2;", "ELSE", "  a := 0;", "END_CASE;",
               f"CASE {i} * 2 OF", "  -2: b := 1;", "  4: b := 2;", "ELSE", "  b := 0;", "END_CASE;"]
    p.out("o_a", "INT", "a")
    p.out("o_b", "INT", "b")
    domains = {"u": lambda rng: rng.choice([65531, 65535, 65532, 0, 1, 7]),
               "i": lambda rng: rng.choice([32767, -32767, -1, 2, 32766, -32766])}
    assert_equal(run(openplc, p, 60, seed=19, domains=domains, p_change=0.5))


def test_abs_of_the_most_negative_value_is_that_value_again(openplc):
    """C's ABS of an INT returns an INT: ABS(-32768) is 32768 in C's int, -32768 once returned,
    and a MOD, division or comparison of it sees -32768 (random program seed 20141:
    -(ABS(x) MOD (-5)) was -3 for 3)."""
    p = Prog("abs_min")
    i, s, d = p.inp("i", "INT"), p.inp("s", "SINT"), p.inp("d", "DINT")
    p.out("o_mod", "INT", f"-(ABS({i}) MOD (-5))")
    p.out("o_div", "INT", f"ABS({i}) / 3")
    p.out("o_cmp", "BOOL", f"ABS({i}) > 0")
    p.out("o_smod", "SINT", f"ABS({s}) MOD 7")
    p.out("o_dmod", "DINT", f"ABS(LIMIT(-100000, {d}, 100000)) MOD 7")
    domains = {"i": lambda rng: rng.choice([-32768, -32767, 5, -9, 32767]),
               "s_w": lambda rng: rng.choice([-128, -127, 3, -4]),
               "d": lambda rng: rng.randint(-200000, 200000)}
    assert_equal(run(openplc, p, 60, seed=20, domains=domains, p_change=0.5))


def test_a_constant_case_selector_is_a_ulint_as_matiec_stores_it(openplc):
    """MatIEC stores an untyped constant selector as a ULINT (`ULINT __case_expression = 0;`) and C
    compares the labels with it as ULINTs: a negative label or range bound never matches a small
    selector, a negative selector is 2**64 less its size (random programs, seeds 10213 and 10333)."""
    p = Prog("constcase")
    v = p.inp("v", "INT")
    p.out("o_zero", "INT")
    p.out("o_mod", "INT")
    p.out("o_pos", "INT")
    p.out("o_neg", "INT")
    p.body += ["CASE 0 OF -2..0: o_zero := 1; ELSE o_zero := 2; END_CASE;",
               f"CASE (10 MOD 10) OF -1: o_mod := 1; 0: o_mod := {v}; ELSE o_mod := 3; END_CASE;",
               f"CASE 3 OF 1..5: o_pos := {v} + 1; ELSE o_pos := 0; END_CASE;",
               "CASE -1 OF -1: o_neg := 1; 0..5: o_neg := 2; ELSE o_neg := 3; END_CASE;"]
    assert_equal(run(openplc, p, 20, seed=14, domains={"v": lambda rng: rng.randint(-100, 100)}, p_change=0.5))


FUNCTION_INPUTS = """
TYPE T_Cnt : STRUCT n : INT; x : REAL; END_STRUCT; END_TYPE
FUNCTION F_Dec : INT
  VAR_INPUT n : INT; END_VAR
  n := n - 1;
  IF n < 0 THEN n := 0; END_IF;
  F_Dec := n * 2;
END_FUNCTION
FUNCTION F_Loop : INT
  VAR_INPUT n : INT; END_VAR
  F_Loop := 0;
  FOR n := n TO 3 DO F_Loop := F_Loop + n; END_FOR;
END_FUNCTION
FUNCTION F_Bump : REAL
  VAR_INPUT c : T_Cnt; END_VAR
  c.n := c.n + 10;
  c.x := c.x * 2.0;
  F_Bump := c.x + INT_TO_REAL(c.n);
END_FUNCTION
FUNCTION_BLOCK FB_Dec
  VAR_INPUT n : INT; END_VAR
  VAR_OUTPUT y : INT; END_VAR
  n := n - 1;
  y := n;
END_FUNCTION_BLOCK
"""


def test_a_function_assigning_its_input_changes_its_own_copy_only(openplc):
    """A FUNCTION may assign its VAR_INPUT (iec2c accepts it; the checker refused it): the input is the
    function's local copy in C, so the caller's variable, STRUCT ones included, stays as it was; a
    FUNCTION_BLOCK assigning its input changes the instance's input, which the next call overwrites."""
    p = Prog("fninputs")
    v, x = p.inp("v", "INT"), p.inp("x", "REAL")
    p.locals += ["k : INT;", "c : T_Cnt;", "f : FB_Dec;"]
    p.body += [f"k := {v};", f"c.n := {v}; c.x := {x};"]
    for name, t, expr in [("o_dec", "INT", "F_Dec(n := k)"), ("o_k", "INT", "k"), ("o_loop", "INT", "F_Loop(k)"),
                          ("o_k2", "INT", "k"), ("o_bump", "REAL", "F_Bump(c := c)"), ("o_cn", "INT", "c.n"),
                          ("o_cx", "REAL", "c.x")]:
        p.out(name, t, expr)
    p.body += ["f(n := k);"]
    p.out("o_fy", "INT", "f.y")
    p.out("o_fn", "INT", "f.n")
    p.out("o_k3", "INT", "k")
    domains = {"v": lambda rng: rng.randint(-5, 5), "x": _real_in(-100.0, 100.0)}
    assert_equal(run(openplc, p, 40, seed=21, domains=domains, p_change=0.5, head=FUNCTION_INPUTS))


def test_a_64_bit_integer_to_real_is_rounded_once(openplc):
    """C converts a LINT, ULINT or LWORD to REAL in one rounding (cvtsi2ss); through a double
    first, a value just past a REAL midpoint lands on it and ties to even the other way:
    2**60 + 2**36 + 1 is 2**60 + 2**37 in C, was 2**60."""
    p = Prog("i64_to_real")
    li, lu, lw = p.inp("li", "LINT"), p.inp("lu", "ULINT"), p.inp("lw", "LWORD")
    p.out("o_li", "REAL", f"LINT_TO_REAL({li})")
    p.out("o_lu", "REAL", f"ULINT_TO_REAL({lu})")
    p.out("o_lw", "REAL", f"LWORD_TO_REAL({lw})")
    p.out("o_sum", "REAL", f"LINT_TO_REAL({li} + 1) + 1.0")
    edges = [2**60 + 2**36 + 1, 2**60 + 2**36, 2**60 + 3 * 2**36 - 1, 2**53 + 3, 2**62 + 2**38 + 5, 12345]
    domains = {"li": lambda rng: rng.choice(edges) * rng.choice([1, -1]),
               "lu": lambda rng: rng.choice(edges + [2**63 + 2**39 + 1, 2**64 - 2**39 - 1]),
               "lw": lambda rng: rng.choice(edges + [2**63 + 2**39 + 7])}
    assert_equal(run(openplc, p, 60, seed=21, domains=domains, p_change=0.5))


def test_a_for_loop_whose_variable_cannot_pass_its_end_wraps_as_c_does(openplc):
    """C's FOR runs while the variable is <= the end (>= for a negative step) and steps it in its own
    type: a SINT to 127, or down to -128, wraps and goes on (here until an EXIT), a variable end
    alike; a loop whose end plus step still fits ends as a range does."""
    p = Prog("for_wrap")
    a, e = p.inp("a", "SINT"), p.inp("e", "SINT")
    p.locals += ["i : SINT;", "j : SINT;", "k : SINT;", "n : INT;", "m : INT;", "q : INT;"]
    p.body += ["n := 0;", "FOR i := 120 TO 127 DO n := n + 1; IF n > 300 THEN EXIT; END_IF; END_FOR;"]
    p.out("o_n", "INT", "n")
    p.out("o_i", "SINT", "i")
    p.body += ["m := 0;", f"FOR j := -125 TO {e} BY -1 DO m := m + 1; IF m > 40 THEN EXIT; END_IF; END_FOR;"]
    p.out("o_m", "INT", "m")
    p.out("o_j", "SINT", "j")
    p.body += ["q := 0;", f"FOR k := {a} TO 125 BY 3 DO q := q + 1; IF q > 200 THEN EXIT; END_IF; END_FOR;"]
    p.out("o_q", "INT", "q")
    p.out("o_k", "SINT", "k")
    domains = {"a": lambda rng: rng.randint(100, 127), "e": lambda rng: rng.choice([-128, -127, -126, -124])}
    assert_equal(run(openplc, p, 30, seed=23, domains=domains, p_change=0.5))


def test_program_instances_run_in_their_order_of_declaration_whatever_the_priorities(openplc):
    """MatIEC's RES0_run__ runs each due instance in the order the PROGRAMs are declared (`if (FAST)
    {...} if (SLOW) {...} if (FAST) {...}`), not by task priority: the soft PLC ran the slow task's
    instance (PRIORITY 0) before the fast one's (PRIORITY 1), so g := g + 1 and g := g * 2 came the
    other way round on every third tick."""
    p = Prog("order_a")
    x = p.inp("x", "INT")
    p.externals += ["g : INT;", "h : DINT;"]
    p.globals += ["g : INT;", "h : DINT;"]
    p.body += [f"g := g + 1 + {x} MOD 3;", "h := h * 3 + 1;"]
    p.out("o_g", "INT", "g")
    p.out("o_h", "DINT", "h")
    p.programs.append("PROGRAM order_b\n  VAR_EXTERNAL g : INT; h : DINT; END_VAR\n  VAR n : INT; END_VAR\n"
                      "  n := n + 1;\n  g := g * 2 - n;\n  h := h MOD 1000 - INT_TO_DINT(g);\nEND_PROGRAM\n")
    p.tasks += [("slow", 30, 0), ("mid", 20, 2)]
    p.instances += [("i1", "main_task", "order_a"), ("i2", "slow", "order_b"), ("i3", "main_task", "order_b"),
                    ("i4", "mid", "order_b")]
    assert_equal(run(openplc, p, 40, seed=31))
