"""A broken ST file is refused with every error, each as file:line:col: message."""
import subprocess
import sys

import pytest

from sim_plc.runtime import SoftPLC
from sim_plc.st import StError, check, parse_files, parse_text

BROKEN = """// a line comment
FUNCTION_BLOCK Guard
  VAR_INPUT p : REAL; END_VAR
  VAR_OUTPUT q : BOOL; END_VAR
  VAR t : TON; x AT %QX0.0 : BOOL; END_VAR
  t(IN := p > 1.5, PT := T#1s, XX := TRUE);
  q := t.Q;
END_FUNCTION_BLOCK
FUNCTION_BLOCK P
  VAR_INPUT a : INT; END_VAR
END_FUNCTION_BLOCK
PROGRAM Main
  VAR
    i : INT;
    d : DINT;
    r : REAL;
    i : BOOL;
    v AT %QX0.1 : BOOL;
    w AT %IW3 : REAL;
  END_VAR
  VAR
    z AT %QZ9 : INT;
  END_VAR
  r := i;
  d := i;
  undeclared := 1;
  #tmp := 2;
  d := "x";
END_PROGRAM
"""


def diag_lines(text, name="broken.st"):
    with pytest.raises(StError) as exc:
        check(parse_text(text, name))
    return str(exc.value).splitlines()


def test_every_error_is_reported_with_position():
    lines = diag_lines(BROKEN)
    text = "\n".join(lines)
    expected = [
        "broken.st:1:1: '//' comments are refused by MatIEC",
        "broken.st:5:21: located variable x in FUNCTION_BLOCK Guard",
        "broken.st:6:32: TON has no parameter XX",
        "broken.st:9:16: a POU named P is refused by MatIEC",
        "broken.st:17:5: duplicate variable i",
        "broken.st:14:5: MatIEC refuses a VAR block mixing located and unlocated variables",
        "broken.st:19:10: w : REAL cannot be located at %IW3",
        "broken.st:22:10: syntax error near '%Q'",
        "broken.st:24:8: type mismatch in assignment: INT where REAL is expected: MatIEC refuses implicit "
        "conversions, write INT_TO_REAL",
        "broken.st:25:8: type mismatch in assignment: INT where DINT is expected",
        "broken.st:26:3: undeclared variable undeclared",
        "broken.st:27:3: Siemens syntax '#name' is refused by MatIEC",
        "broken.st:28:8: Siemens syntax \"x\"",
    ]
    for e in expected:
        assert e in text, f"missing: {e}\n--- got:\n{text}"
    assert all(line.startswith("broken.st:") for line in lines)


def test_syntax_errors_have_positions_and_do_not_stop_the_report():
    lines = diag_lines("PROGRAM Main\n  VAR x : INT; END_VAR\n  x := (1 + ;\n  y := 2;\nEND_PROGRAM\n")
    assert any(line.startswith("broken.st:3:") and "syntax error" in line for line in lines)
    assert any(line.startswith("broken.st:4:3: undeclared variable y") for line in lines)


def test_errors_name_the_right_file_among_several(tmp_path):
    lib = tmp_path / "lib.st"
    lib.write_text("FUNCTION_BLOCK Twice\n  VAR_INPUT x : INT; END_VAR\n  VAR_OUTPUT y : INT; END_VAR\n"
                   "  y := x * 2;\nEND_FUNCTION_BLOCK\n")
    main = tmp_path / "main.st"
    main.write_text("PROGRAM Main\n  VAR t : Twice; a : INT; b : DINT; END_VAR\n  t(x := a, y => b);\nEND_PROGRAM\n")
    with pytest.raises(StError) as exc:
        SoftPLC.from_files([lib, main])
    errors = [str(d) for d in exc.value.errors]
    assert len(errors) == 1 and errors[0].startswith(f"{main}:3:18: type mismatch in output y")
    main.write_text("PROGRAM Main\n  VAR t : Twice; a : INT := 4; b : INT; END_VAR\n  t(x := a, y => b);\nEND_PROGRAM\n")
    plc = SoftPLC.from_files([lib, main])
    plc.scan()
    assert plc.get("instance0.b") == 8


def test_more_matiec_refusals():
    text = "\n".join(diag_lines("""
FUNCTION_BLOCK FB1
  VAR_INPUT a : INT; END_VAR
  VAR_OUTPUT q : BOOL; END_VAR
  q := a > 0;
END_FUNCTION_BLOCK
PROGRAM Main
  VAR CONSTANT k : INT := 3; END_VAR
  VAR f : FB1; x : INT; s : SINT; b : BOOL; END_VAR
  k := 4;
  f(a := 1);
  f.q := TRUE;
  s := 300;
  x := FB1(a := 2);
  b := x AND b;
  IF x THEN x := 1; END_IF;
  f(q := b);
END_PROGRAM
"""))
    for e in ["k is a CONSTANT", "cannot be assigned from outside", "literal 300 is out of range for SINT",
              "FUNCTION_BLOCK FB1 must be called through an instance", "operands of AND have different types",
              "condition must be BOOL", "q is an output of FB1: write q => variable"]:
        assert e in text, e


def test_plc_check_cli_prints_all_errors_and_fails(tmp_path):
    bad = tmp_path / "bad.st"
    bad.write_text(BROKEN)
    r = subprocess.run([sys.executable, "-m", "sprayer", "plc", "check", str(bad)], capture_output=True, text=True)
    assert r.returncode == 1
    assert f"{bad}:24:8: type mismatch" in r.stdout and f"{bad}:1:1:" in r.stdout
    good = tmp_path / "good.st"
    good.write_text("PROGRAM Main VAR x : INT; END_VAR x := x + 1; END_PROGRAM\n")
    r = subprocess.run([sys.executable, "-m", "sprayer", "plc", "check", str(good)], capture_output=True, text=True)
    assert r.returncode == 0 and "ok:" in r.stdout


def test_function_outputs_external_without_global_and_duplicate_address():
    text = "\n".join(diag_lines("""
FUNCTION F : INT
  VAR_INPUT a : INT; END_VAR
  VAR_OUTPUT b : INT; END_VAR
  F := a;
END_FUNCTION
PROGRAM Main
  VAR_EXTERNAL g : INT; END_VAR
  VAR x AT %QX0.0 : BOOL; y AT %QX0.0 : BOOL; END_VAR
END_PROGRAM
"""))
    assert "broken.st:4:3: VAR_OUTPUT in a FUNCTION is not supported" in text
    assert "broken.st:8:16: VAR_EXTERNAL g has no VAR_GLOBAL" in text
    assert "warning: address %QX0.0 is used twice (instance0.x and instance0.y)" in text
    assert "warning: no CONFIGURATION (OpenPLC needs one)" in text


def test_parse_files_reports_unreadable_file(tmp_path):
    units = parse_files([tmp_path / "missing.st"])
    assert units.diagnostics and "cannot read file" in units.diagnostics[0].message


def test_ast_nodes_carry_spans_and_declarations_types():
    units = parse_text("PROGRAM Main\n  VAR x AT %QX0.1 : BOOL := TRUE; (* valve *) END_VAR\n  x := NOT x;\nEND_PROGRAM\n",
                       "a.st")
    pou = units[0].pous[0]
    decl = pou.blocks[0].decls[0]
    assert (decl.span.line, decl.span.col, decl.address, decl.type.name, decl.init.value, decl.comment) == \
        (2, 7, "%QX0.1", "BOOL", True, "valve")
    stmt = pou.body[0]
    assert (stmt.span.file, stmt.span.line, stmt.span.col) == ("a.st", 3, 3)
    assert units[0].text[stmt.span.start:stmt.span.end].startswith("x := NOT x")


def test_a_diagnostic_quoting_source_stays_on_one_line():
    src = "PROGRAM demo\n  VAR c : CTU.\n    pressure; END_VAR\nEND_PROGRAM\n"
    with pytest.raises(StError) as exc:
        check(parse_text(src, "q.st"))
    for d in exc.value.diagnostics:
        assert "\n" not in str(d) and "  " not in d.message


@pytest.mark.parametrize("kind,n,refused", [("ifs", 63, False), ("ifs", 64, True), ("ifs", 98, True),
                                            ("parens", 189, False), ("parens", 190, True), ("parens", 989, True),
                                            ("signs", 94, False), ("signs", 95, True)])
def test_nesting_as_deep_as_iec2c_takes_runs_and_deeper_is_refused(kind, n, refused):
    from sim_plc.runtime import SoftPLC
    src = deep_program(kind, n)
    if refused:
        with pytest.raises(StError, match="nested more than"):
            SoftPLC.from_source(src, "d.st")
    else:
        plc = SoftPLC.from_source(src, "d.st")
        plc.set("%MW1", 3)
        plc.scan(1)
        assert plc.get("%MW0") == {"ifs": 1, "parens": 3, "signs": 3 if n % 2 == 0 else -3}[kind]


def test_a_sum_of_16382_terms_runs_and_one_more_is_refused_as_iec2c_does():
    from sim_plc.runtime import SoftPLC
    plc = SoftPLC.from_source(deep_program("sum", 16382), "s.st")
    plc.set("%MW1", 3)
    plc.scan(1)
    assert plc.get("%MW0") == (3 * 16382 + 32768) % 65536 - 32768          # INT wraps when stored
    with pytest.raises(StError, match="more than 16381 operators"):
        SoftPLC.from_source(deep_program("sum", 16383), "s.st")


def deep_program(kind: str, n: int) -> str:
    """Programs at the edge of iec2c's parser limits (tests/sim_plc/test_matiec_build.py checks them on iec2c)."""
    body = {"ifs": lambda: "".join(f"IF b > {-i - 1} THEN\n" for i in range(n)) + "a := 1;\n" + "END_IF;\n" * n,
            "parens": lambda: "  a := " + "(" * n + "b" + ")" * n + ";",
            "signs": lambda: "  a := " + "-(" * n + "b" + ")" * n + ";",
            "sum": lambda: "  a := " + " + ".join(["b"] * n) + ";"}[kind]()
    return (f"PROGRAM demo\n  VAR a AT %MW0 : INT; b AT %MW1 : INT; END_VAR\n{body}\nEND_PROGRAM\n"
            "CONFIGURATION Config0\n RESOURCE Res0 ON PLC\n TASK t(INTERVAL := T#10ms, PRIORITY := 0);\n"
            " PROGRAM instance0 WITH t : demo;\n END_RESOURCE\nEND_CONFIGURATION\n")


def test_a_for_loop_of_constant_bounds_that_never_ends_is_warned_of():
    """C steps the variable in its own type: a last value plus the step outside it wraps and the
    loop runs again. Warned (OpenPLC builds it) where the body cannot EXIT, RETURN or move it."""
    model = check(parse_text("""
PROGRAM Main
  VAR s : SINT; u : USINT; n : DINT; END_VAR
  FOR s := 120 TO 127 DO n := n + 1; END_FOR;
  FOR s := 0 TO 127 BY 2 DO n := n + 1; END_FOR;
  FOR s := 0 TO -128 BY -1 DO n := n + 1; END_FOR;
  FOR u := 0 TO 255 DO n := n + 1; END_FOR;
  FOR s := 1 TO 126 BY 3 DO n := n + 1; END_FOR;
  FOR s := 0 TO 126 DO n := n + 1; END_FOR;
  FOR s := 0 TO 127 DO IF n > 5 THEN EXIT; END_IF; END_FOR;
  FOR s := 0 TO 127 DO s := 126; END_FOR;
  FOR s := 5 TO 1 DO n := n + 1; END_FOR;
END_PROGRAM
""", "broken.st"))
    text = "\n".join(str(d) for d in model.diagnostics)
    assert "broken.st:4:3: warning: FOR s never ends: s (SINT) goes from 127 to 128, outside -128..127" in text
    assert "broken.st:5:3: warning: FOR s never ends: s (SINT) goes from 126 to 128" in text
    assert "broken.st:6:3: warning: FOR s never ends: s (SINT) goes from -128 to -129" in text
    assert "broken.st:7:3: warning: FOR u never ends: u (USINT) goes from 255 to 256, outside 0..255" in text
    assert text.count("warning: FOR") == 4        # 1 TO 126 BY 3 stops at 127; EXIT, a moved variable, no run


def test_time_arithmetic_that_keeps_nanoseconds_in_openplc_is_warned_of():
    """MatIEC computes TIME / n, TIME * REAL and REAL_TO_TIME to the nanosecond; the soft PLC holds
    whole milliseconds: a warning says the simulation may differ there (not for + - or * n)."""
    model = check(parse_text("""
PROGRAM Main
  VAR t : TIME := T#7ms; u : TIME; r : REAL := 0.5; k : DINT := 2; END_VAR
  u := t / k;
  u := t * r;
  u := REAL_TO_TIME(r);
  u := t * k + t - T#1ms;
END_PROGRAM
""", "times.st"))
    text = "\n".join(str(d) for d in model.diagnostics)
    assert "times.st:4:8: warning: TIME / DINT: OpenPLC computes it to the nanosecond" in text
    assert "times.st:5:8: warning: TIME * REAL: OpenPLC computes it to the nanosecond" in text
    assert "times.st:6:8: warning: REAL_TO_TIME: OpenPLC keeps the nanoseconds" in text
    assert text.count("nanosecond") == 3
