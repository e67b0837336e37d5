"""OpenPLC's own build (MatIEC's iec2c, then g++ with OpenPLC's headers) as a check of the
project's ST, with every error reported against the project's own file and line."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from gateway.plc.exchange_map import load
from sim_plc.matiec import cbuild, toolchain
from sim_plc.st import StError, check, parse_text
from sim_plc.st.matiec_names import LIBRARY_VARIABLE_NAMES
from sprayer.plcbuild import SOURCES
from sprayer.plcbuild.openplc import program_file_with_map

CONFIG = """
CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main_task(INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH main_task : {prog};
  END_RESOURCE
END_CONFIGURATION
"""


def test_sprayer_program_passes_openplcs_whole_build(openplc, tmp_path, capsys):
    from sprayer.cli import main
    assert main(["plc", "build", "--out", str(tmp_path), "--openplc"]) == 0
    assert "OpenPLC build: ok" in capsys.readouterr().out
    text = (tmp_path / "openplc" / "sprayer.st").read_text()
    prog = cbuild.openplc_build(openplc, text, tmp_path / "c", "sprayer.st")
    assert (prog.dir / "Res0.o").stat().st_size > 0 and (prog.dir / "Config0.o").stat().st_size > 0
    assert len(prog.located) == len(load().entries)       # every variable of the exchange map, no other


@pytest.mark.parametrize("example", ["demo.st", "bench.st"])
def test_the_example_programs_pass_openplcs_whole_build(openplc, tmp_path, example):
    """The examples are for OpenPLC too: bench.st's FUNCTION_BLOCK Ramp was an internal error of
    iec2c (the library declares RAMP) until the checker refused it."""
    path = Path(__file__).resolve().parents[2] / "plc" / "examples" / example
    prog = cbuild.openplc_build(openplc, path.read_text(), tmp_path, example)
    assert (prog.dir / "Res0.o").stat().st_size > 0


ARRAY_OF_ARRAY = """TYPE
  T_Row : ARRAY [1..5] OF REAL;
END_TYPE

FUNCTION_BLOCK FB_Queue
  VAR_INPUT x : REAL; END_VAR
  VAR_OUTPUT y : REAL; END_VAR
  VAR
    rows : ARRAY [0..3] OF T_Row;
  END_VAR
  rows[0][1] := x;
  y := rows[0][1];
END_FUNCTION_BLOCK
"""


def test_array_of_a_named_array_is_refused_by_check_and_located_by_the_c_build(openplc, tmp_path):
    lib = tmp_path / "plc" / "lib" / "queue.st"
    lib.parent.mkdir(parents=True)
    lib.write_text(ARRAY_OF_ARRAY)
    main = tmp_path / "plc" / "openplc" / "main.st"
    main.parent.mkdir(parents=True)
    main.write_text("PROGRAM queue_main\n  VAR q : FB_Queue; END_VAR\n  VAR o AT %MD0 : REAL; END_VAR\n"
                    "  q(x := 1.5);\n  o := q.y;\nEND_PROGRAM\n" + CONFIG.format(prog="queue_main"))
    # the soft PLC's checker refuses it, where the element type is named
    with pytest.raises(StError) as exc:
        check(parse_text(ARRAY_OF_ARRAY, str(lib)))
    assert f"{lib}:9:28: ARRAY OF T_Row (itself an ARRAY type)" in str(exc.value)
    # OpenPLC's build accepts it in iec2c and fails in g++: reported at the declaration, in the project file
    from sim_plc.st import parse_files
    text, where = program_file_with_map(parse_files([lib, main]))
    with pytest.raises(cbuild.OpenPlcBuildError) as err:
        cbuild.openplc_build(openplc, text, tmp_path / "c", line_map=where)
    d = err.value.diagnostics[0]
    assert (d.file, d.line, d.col, d.stage) == (str(lib), 9, 5, "C build")
    assert "POUS.c:" in d.message and "{{," in d.detail
    assert len(err.value.diagnostics) == 1          # 3 empty initialisers, one place in the ST


def test_an_iec2c_refusal_names_the_project_file_and_line(openplc, tmp_path):
    src = tmp_path / "bad.st"
    src.write_text("PROGRAM bad_prog\n  VAR a AT %MW0 : INT; END_VAR\n\n  a := a +;\nEND_PROGRAM\n"
                   + CONFIG.format(prog="bad_prog"))
    with pytest.raises(cbuild.OpenPlcBuildError) as err:
        cbuild.openplc_build(openplc, src.read_text(), tmp_path / "c", "bad.st")
    d = err.value.diagnostics[0]
    assert (d.file, d.line, d.col, d.stage) == ("bad.st", 4, 11, "iec2c")      # iec2c's own column
    assert "no expression defined after '+'" in d.message


def test_check_openplc_command_runs_openplcs_build(openplc, capsys):
    from sprayer.cli import main
    files = [str(p) for p in SOURCES]
    assert main(["plc", "check", "--openplc", *files]) == 0
    assert "OpenPLC build: ok" in capsys.readouterr().out


def _library_texts(lib_dir) -> list[str]:
    """OpenPLC's library files as iec2c reads them before the program, comments removed."""
    return [re.sub(r"\(\*.*?\*\)", "", f.read_text(errors="replace"), flags=re.S) for f in lib_dir.glob("*.txt")]


def _library_variable_names(lib_dir) -> set[str]:
    names = set()
    for text in _library_texts(lib_dir):
        for block in re.findall(r"\bVAR(?:_INPUT|_OUTPUT|_IN_OUT|_TEMP|_EXTERNAL)?\b(?:\s+CONSTANT|\s+RETAIN)?"
                                r"(.*?)END_VAR", text, flags=re.S | re.I):
            for m in re.finditer(r"([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s*(?:AT\s+\S+\s*)?:(?!=)", block):
                names.update(n.strip().upper() for n in m.group(1).split(","))
    return names


def test_pou_names_that_break_iec2c_are_the_librarys_variables(openplc, tmp_path):
    assert _library_variable_names(openplc.st_lib) == LIBRARY_VARIABLE_NAMES
    for name in ("Q", "CV", "XOUT", "PREV_IN", "STATE"):          # XOUT crashes iec2c (exit 139)
        src = (f"FUNCTION_BLOCK {name}\n  VAR_INPUT a : BOOL; END_VAR\n  VAR_OUTPUT b : BOOL; END_VAR\n  b := a;\n"
               f"END_FUNCTION_BLOCK\nPROGRAM prog0\n  VAR x AT %QX0.0 : BOOL; END_VAR\n  VAR inst : {name}; END_VAR\n"
               f"  inst(a := TRUE);\n  x := inst.b;\nEND_PROGRAM\n" + CONFIG.format(prog="prog0"))
        with pytest.raises(cbuild.OpenPlcBuildError):
            cbuild.generate_c(openplc, src, tmp_path / name)
        with pytest.raises(StError) as exc:
            check(parse_text(src, "names.st"))
        assert f"names.st:1:16: a POU named {name} is refused by MatIEC" in str(exc.value)


def _library_pou_names(lib_dir) -> set[str]:
    return {n.upper() for text in _library_texts(lib_dir)
            for n in re.findall(r"^\s*FUNCTION(?:_BLOCK)?\s+([A-Za-z_]\w*)", text, flags=re.M | re.I)}


def test_pou_names_of_the_librarys_functions_and_blocks_are_refused_as_openplcs_build_refuses_them(openplc, tmp_path):
    """A FUNCTION named like one of the library's gets past iec2c and fails in g++ (ABS_UINT__INT__INT
    not declared); a block or program so named is an internal error of iec2c (symtable.cc)."""
    from sim_plc.st.matiec_names import LIBRARY_POU_NAMES
    assert _library_pou_names(openplc.st_lib) == LIBRARY_POU_NAMES

    def function(name):
        return (f"FUNCTION {name} : INT\n  VAR_INPUT a : INT; END_VAR\n  {name} := a;\nEND_FUNCTION\n"
                f"PROGRAM prog0\n  VAR x AT %QW0 : INT; END_VAR\n  x := {name}(a := 3);\nEND_PROGRAM\n"
                + CONFIG.format(prog="prog0"))
    program = "PROGRAM abs_uint\n  VAR x AT %QW0 : INT; END_VAR\n  x := 3;\nEND_PROGRAM\n" + CONFIG.format(prog="abs_uint")
    cases = [(function(n), "1:10", n) for n in ("ABS_UINT", "ADD", "GT_INT", "ULINT_TO_BCD", "MULTIME_UDINT",
                                                 "MUX_DINT_LREAL", "WORD_BCD_TO_UDINT", "PID", "RAMP")]
    for k, (src, at, name) in enumerate(cases + [(program, "1:9", "abs_uint")]):
        with pytest.raises(cbuild.OpenPlcBuildError):
            cbuild.openplc_build(openplc, src, tmp_path / str(k), "p.st")
        with pytest.raises(StError) as exc:
            check(parse_text(src, "f.st"))
        assert (f"f.st:{at}: a POU named {name} is refused by MatIEC" in str(exc.value)
                or f"f.st:{at}: POU name {name} clashes with a type or standard function" in str(exc.value)), exc.value
        assert len(exc.value.errors) == 1, exc.value        # its calls add no 'undeclared' errors
    for name in ("ABS_UINT2", "WORD_TO_BCD"):                     # names beside them (the library has no WORD_TO_BCD)
        ok = function(name)
        cbuild.openplc_build(openplc, ok, tmp_path / name, "p.st")
        check(parse_text(ok, "f.st"))


def _with_global(program: str, glob: str) -> str:
    return program + ("CONFIGURATION Config0\n  VAR_GLOBAL " + glob + " END_VAR\n  RESOURCE Res0 ON PLC\n"
                      "    TASK main_task(INTERVAL := T#10ms, PRIORITY := 0);\n"
                      "    PROGRAM instance0 WITH main_task : prog0;\n  END_RESOURCE\nEND_CONFIGURATION\n")


def test_a_function_block_instance_as_a_global_is_refused_as_openplcs_build_refuses_it(openplc, tmp_path):
    """iec2c refuses a standard block's instance in VAR_GLOBAL / VAR_EXTERNAL; one of the program's
    blocks passes iec2c and its C fails in g++ (__SET_EXTERNAL_FB); an INT global both accept."""
    fb = "FUNCTION_BLOCK FB_A\n  VAR_INPUT a : INT; END_VAR\n  VAR_OUTPUT b : INT; END_VAR\n  b := a;\nEND_FUNCTION_BLOCK\n"
    ton = _with_global("PROGRAM prog0\n  VAR_EXTERNAL gt : TON; END_VAR\n  VAR x AT %QX0.0 : BOOL; END_VAR\n"
                       "  gt(IN := TRUE, PT := T#1s);\n  x := gt.Q;\nEND_PROGRAM\n", "gt : TON;")
    unused = _with_global("PROGRAM prog0\n  VAR x AT %QX0.0 : BOOL; END_VAR\n  x := TRUE;\nEND_PROGRAM\n", "gt : TON;")
    own = _with_global(fb + "PROGRAM prog0\n  VAR_EXTERNAL g : FB_A; END_VAR\n  VAR x AT %QW0 : INT; END_VAR\n"
                       "  g(a := 3);\n  x := g.b;\nEND_PROGRAM\n", "g : FB_A;")
    for k, (src, at) in enumerate([(ton, "2:16"), (unused, "6:14"), (own, "7:16")]):
        with pytest.raises(cbuild.OpenPlcBuildError):
            cbuild.openplc_build(openplc, src, tmp_path / str(k), "p.st")
        with pytest.raises(StError) as exc:
            check(parse_text(src, "g.st"))
        assert f"g.st:{at}: VAR_" in str(exc.value) and "a function block instance as a global" in str(exc.value)
    ok = _with_global("PROGRAM prog0\n  VAR_EXTERNAL g : INT; END_VAR\n  VAR x AT %QW0 : INT; END_VAR\n"
                      "  g := g + 1;\n  x := g;\nEND_PROGRAM\n", "g : INT;")
    cbuild.openplc_build(openplc, ok, tmp_path / "ok", "p.st")
    check(parse_text(ok, "g.st"))


def test_a_variable_named_like_a_block_is_refused_as_iec2c_does(openplc, tmp_path):
    src = "PROGRAM prog0\n  VAR x AT %QX0.0 : BOOL; END_VAR\n  VAR sr : SR; END_VAR\n  sr(S1 := TRUE);\n  x := sr.Q1;\nEND_PROGRAM\n" \
        + CONFIG.format(prog="prog0")
    with pytest.raises(cbuild.OpenPlcBuildError):
        cbuild.generate_c(openplc, src, tmp_path / "c")
    with pytest.raises(StError, match="a variable named sr is refused by MatIEC"):
        check(parse_text(src, "v.st"))


def test_toolchain_is_cached_by_the_hash_of_its_source(openplc):
    again = toolchain.ensure()
    assert again.root == openplc.root and (again.root / "done").exists()
    assert openplc.key[:16] in openplc.root.name
    r = subprocess.run([str(openplc.iec2c), "-v"], capture_output=True, text=True)
    assert r.returncode == 0 and "matiec version" in r.stdout


def test_without_a_source_the_reason_is_one_line(monkeypatch):
    monkeypatch.delenv(toolchain.ENV_SOURCE, raising=False)
    reason = toolchain.unavailable_reason()
    assert reason.startswith("OpenPLC source not given: set OPENPLC_SOURCE") and "\n" not in reason
    monkeypatch.setenv(toolchain.ENV_SOURCE, "/nonexistent/openplc.tar.gz")
    assert "no such file" in toolchain.unavailable_reason()
    with pytest.raises(toolchain.ToolchainError):
        toolchain.ensure()


SYNTAX_ERRORS = ["a := a +;", "a := a * ;", "a := a +  ;", "IF a > THEN a := 1; END_IF;", "a := ;",
                 "a := b AND ;"]


@pytest.mark.parametrize("statement", SYNTAX_ERRORS)
def test_syntax_errors_are_located_at_the_token_where_iec2c_locates_them(openplc, tmp_path, statement):
    src = ("PROGRAM demo\n  VAR a AT %MW0 : INT; END_VAR\n  VAR i : INT; END_VAR\n  IF a > 0 THEN\n    a := 1;\n"
           f"    {statement}\n  END_IF;\nEND_PROGRAM\n" + CONFIG.format(prog="demo"))
    with pytest.raises(cbuild.OpenPlcBuildError) as err:
        cbuild.generate_c(openplc, src, tmp_path / "c", "s.st")
    iec2c = err.value.diagnostics[0]
    with pytest.raises(StError) as exc:
        check(parse_text(src, "s.st"))
    first = exc.value.errors[0]
    assert (first.line, first.col) == (iec2c.line, iec2c.col), (str(first), str(iec2c))
    assert first.message.split(": ", 1)[1].split(" (")[0] in iec2c.message


def test_a_syntax_error_inside_a_statement_is_not_reported_at_the_statement():
    src = "PROGRAM demo\n  VAR a : INT; i : INT; END_VAR\n  FOR i := 1 TO DO a := 1; END_FOR;\nEND_PROGRAM\n"
    with pytest.raises(StError) as exc:
        check(parse_text(src, "f.st"))
    assert str(exc.value.errors[0]).startswith("f.st:3:17: syntax error: invalid expression after 'TO' (found 'DO')")


def test_reserved_words_are_refused_as_names_as_iec2c_refuses_them(openplc, tmp_path):
    from sim_plc.st.matiec_names import RESERVED_WORDS
    for word in sorted(RESERVED_WORDS):
        name = word.lower()
        src = (f"PROGRAM demo\n  VAR x AT %QX0.0 : BOOL; END_VAR\n  VAR {name} : BOOL; END_VAR\n  {name} := TRUE;\n"
               f"  x := {name};\nEND_PROGRAM\n" + CONFIG.format(prog="demo"))
        with pytest.raises(cbuild.OpenPlcBuildError):
            cbuild.generate_c(openplc, src, tmp_path / word)
        with pytest.raises(StError) as exc:
            check(parse_text(src, "w.st"))
        assert "refused by MatIEC" in str(exc.value) or "syntax error" in str(exc.value), word


def test_a_function_var_block_after_var_constant_is_refused_as_iec2c_refuses_it(openplc, tmp_path):
    fn = ("FUNCTION FC_Mask : WORD\n  VAR_INPUT n : INT; END_VAR\n  VAR CONSTANT MAXN : INT := 16; END_VAR\n"
          "  VAR m : WORD; END_VAR\n  m := 0;\n  IF n < MAXN THEN m := 1; END_IF;\n  FC_Mask := m;\nEND_FUNCTION\n")
    src = fn + ("PROGRAM demo\n  VAR x AT %MW0 : WORD; END_VAR\n  x := FC_Mask(n := 3);\nEND_PROGRAM\n"
                + CONFIG.format(prog="demo"))
    with pytest.raises(cbuild.OpenPlcBuildError, match="Assignment to CONSTANT variables is not allowed"):
        cbuild.generate_c(openplc, src, tmp_path / "c")
    with pytest.raises(StError, match="declare VAR before VAR CONSTANT"):
        check(parse_text(src, "f.st"))
    swapped = src.replace("  VAR CONSTANT MAXN : INT := 16; END_VAR\n  VAR m : WORD; END_VAR\n",
                          "  VAR m : WORD; END_VAR\n  VAR CONSTANT MAXN : INT := 16; END_VAR\n")
    cbuild.generate_c(openplc, swapped, tmp_path / "ok")
    check(parse_text(swapped, "f.st"))


@pytest.mark.parametrize("kind,n,accepted", [("ifs", 63, True), ("ifs", 64, False), ("parens", 189, True),
                                             ("parens", 190, False), ("signs", 94, True), ("signs", 95, False),
                                             ("sum", 16382, True), ("sum", 16383, False)])
def test_the_nesting_limits_are_iec2cs(openplc, tmp_path, kind, n, accepted):
    from test_st_diagnostics import deep_program
    src = deep_program(kind, n)
    if accepted:
        cbuild.generate_c(openplc, src, tmp_path / "c")
    else:
        with pytest.raises(cbuild.OpenPlcBuildError):
            cbuild.generate_c(openplc, src, tmp_path / "c")


@pytest.mark.parametrize("value,accepted", [("WORD#1", True), ("BYTE#1", True), ("BOOL#1", True),
                                            ("INT#1", False), ("DINT#1", False)])
@pytest.mark.parametrize("fn", ["SHL", "ROR"])
def test_shifts_take_bit_strings_only_as_iec2c_does(openplc, tmp_path, fn, value, accepted):
    t = value.split("#")[0]
    src = (f"PROGRAM demo\n  VAR x : {t}; END_VAR\n  x := {fn}({value}, 2);\nEND_PROGRAM\n"
           + CONFIG.format(prog="demo"))
    if accepted:
        cbuild.generate_c(openplc, src, tmp_path / "c")
        check(parse_text(src, "f.st"))
    else:
        with pytest.raises(cbuild.OpenPlcBuildError, match=f"invoking function '{fn}'"):
            cbuild.generate_c(openplc, src, tmp_path / "c")
        with pytest.raises(StError, match=rf"f\.st:3:\d+: {fn} shifts a bit string .* not {t}"):
            check(parse_text(src, "f.st"))


REFUSED_BY_BOTH = {
    # what OpenPLC's build refuses (iec2c, or g++ on the C iec2c writes), the soft PLC's checker
    # refuses too, at line:col of the program below (found by the random programs of tests/randprog.py)
    "empty THEN": ("  IF c THEN ELSE x := 1; END_IF;\n", "4:6", "no statement after IF ... THEN"),
    "empty ELSIF": ("  IF c THEN x := 1; ELSIF NOT c THEN END_IF;\n", "4:27", "no statement after ELSIF ... THEN"),
    "empty ELSE": ("  IF c THEN x := 1; ELSE END_IF;\n", "4:3", "no statement after ELSE"),
    "empty CASE element": ("  CASE x OF 1: 2: x := 3; END_CASE;\n", "4:13", "no statement after a CASE label"),
    "empty CASE ELSE": ("  CASE x OF 1: x := 3; ELSE END_CASE;\n", "4:3", "no statement after ELSE"),
    "empty FOR": ("  FOR x := 1 TO 3 DO END_FOR;\n", "4:3", "no statement after FOR ... DO"),
    "empty WHILE": ("  WHILE c DO END_WHILE;\n", "4:3", "no statement after WHILE ... DO"),
    "empty REPEAT": ("  REPEAT UNTIL c END_REPEAT;\n", "4:3", "no statement after REPEAT"),
    "empty body": ("", "1:1", "PROGRAM demo has no statement"),
    "VAR_TEMP initial value": ("  x := t;\n", "4:23", "VAR_TEMP t cannot have an initial value"),
    "VAR_TEMP ARRAY": ("  tarr[1] := 1; x := tarr[1];\n", "4:12", "VAR_TEMP tarr : ARRAY[1..3] OF INT: MatIEC's C"),
    "VAR_TEMP STRUCT": ("  trec.a := 1; x := trec.a;\n", "4:12", "VAR_TEMP trec : T_Rec: MatIEC's C"),
    "FUNCTION ARRAY input": ("  x := F_Sum(a := arr);\n", "4:14", "input a of FUNCTION F_Sum is an ARRAY"),
    "negated TIME": ("  tm := -tm;\n", "4:9", "unary - of TIME: OpenPLC's C build has no '-' of a TIME"),
    "negated TIME literal": ("  tm := -T#20ms;\n", "4:9", "unary - of TIME"),
}
TEMPS = {"VAR_TEMP initial value": "t : INT := 5;", "VAR_TEMP ARRAY": "tarr : ARRAY [1..3] OF INT;",
         "VAR_TEMP STRUCT": "trec : T_Rec;"}
CHECK_HEAD = ("TYPE T_Rec : STRUCT a : INT; END_STRUCT; END_TYPE\n"
              "FUNCTION F_Sum : INT\n  VAR_INPUT a : ARRAY [1..3] OF INT; END_VAR\n  F_Sum := a[1];\nEND_FUNCTION\n"
              "FUNCTION F_Rec : INT\n  VAR_INPUT r : T_Rec; END_VAR\n  F_Rec := r.a;\nEND_FUNCTION\n")


def _check_program(body: str, temps: str = "") -> str:
    """CHECK_HEAD, then a program: its line 4 is the VAR_TEMP block (if any) and then the body."""
    temp_block = f"  VAR_TEMP {temps} END_VAR\n" if temps else ""
    return (CHECK_HEAD + "PROGRAM demo\n  VAR x AT %MW0 : INT; END_VAR\n"
            "  VAR c : BOOL; arr : ARRAY [1..3] OF INT; rec : T_Rec; tm : TIME; END_VAR\n"
            f"{temp_block}{body}END_PROGRAM\n" + CONFIG.format(prog="demo"))


@pytest.mark.parametrize("case", sorted(REFUSED_BY_BOTH))
def test_what_openplcs_build_refuses_the_checker_refuses(openplc, tmp_path, case):
    body, where, message = REFUSED_BY_BOTH[case]
    text = _check_program(body, TEMPS.get(case, ""))
    with pytest.raises(cbuild.OpenPlcBuildError):
        cbuild.openplc_build(openplc, text, tmp_path)
    with pytest.raises(StError) as exc:
        check(parse_text(text, "f.st"))
    line, col = map(int, where.split(":"))
    assert f"f.st:{line + CHECK_HEAD.count(chr(10))}:{col}: {message}" in str(exc.value), str(exc.value)


def test_their_neighbours_that_openplcs_build_accepts_the_checker_accepts(openplc, tmp_path):
    """An elementary VAR_TEMP without an initial value, a FUNCTION's STRUCT input, a FUNCTION with an
    ARRAY input that is declared and not called, each statement list with a statement, a TIME
    subtracted from T#0s and a negative TIME literal (a unary - of a TIME g++ refuses)."""
    text = _check_program("  t := 2; x := t + F_Rec(r := rec);\n  IF c THEN x := 1; ELSE x := 2; END_IF;\n"
                          "  FOR t := 1 TO 3 DO x := x + 1; END_FOR;\n  REPEAT x := x - 1; UNTIL x < 5 END_REPEAT;\n"
                          "  tm := T#0s - tm; tm := T#-20ms;\n",
                          "t : INT;")
    cbuild.openplc_build(openplc, text, tmp_path)
    check(parse_text(text, "f.st"))


# an integer literal where a BOOL or a bit string is expected: what iec2c takes (accepted) and not
LITERALS_IN_BOOL_AND_BITS = {
    "b := 1;": True, "b := 0;": True, "b := 16#1;": True, "b := 2#0;": True, "b := 01;": True, "b := +1;": True,
    "b := (1);": True, "IF 0 THEN n := 1; END_IF;": True, "WHILE 0 DO n := 1; END_WHILE;": True,
    "REPEAT n := n + 1; UNTIL 1 END_REPEAT;": True, "b := 1 = b;": True, "b := b XOR 1;": True,
    "b := SEL(b, 1, 0);": True, "b := MOVE(1);": True, "b := NOT 1;": True, "b := 1 OR 0;": True,
    "IF 1 AND 1 THEN n := 1; END_IF;": True, "w := NOT 0;": True, "w := 16#F0 OR 16#0F;": True,
    "w := w AND NOT 1;": True, "w := 1 XOR 3;": True, "n := BYTE_TO_INT(NOT 0);": True,
    "b := 2;": False, "b := 1 + 0;": False, "b := -0;": False, "b := 1_0;": False, "IF 2 THEN n := 1; END_IF;": False,
    "b := SEL(b, 2, 0);": False, "b := 2 OR 0;": False, "b := NOT 2;": False, "w := NOT -1;": False,
    "w := NOT 16#FFFFF;": False, "n := 3 AND 5;": False,
    "w := SHL(1, 2);": True, "w := ROL(1, n);": True, "w := SHR(IN := 16#F0, N := 4);": True,
    "IF SHL(1, 2) = w THEN n := 1; END_IF;": True, "w := NOT SHL(1, 2) OR w;": True, "n := WORD_TO_INT(SHL(1, 3));": True,
    "n := SHL(1, 2);": False, "w := SHL(70000, 1);": False, "b := SHL(1, 0);": False, "w := SHL(-1, 2);": False,
    "n := WORD_TO_INT(SHL(1, 2) + 3);": False,
}


@pytest.mark.parametrize("statement", sorted(LITERALS_IN_BOOL_AND_BITS))
def test_integer_literals_as_bool_or_bits_are_taken_where_iec2c_takes_them(openplc, tmp_path, statement):
    text = ("PROGRAM demo\n  VAR b : BOOL; c : BOOL := 1; w : WORD; n : INT; END_VAR\n"
            f"  {statement}\nEND_PROGRAM\n" + CONFIG.format(prog="demo"))
    try:
        cbuild.openplc_build(openplc, text, tmp_path)
        built = True
    except cbuild.OpenPlcBuildError:
        built = False
    try:
        check(parse_text(text, "f.st"))
        checked = True
    except StError:
        checked = False
    assert built is LITERALS_IN_BOOL_AND_BITS[statement], "the table is wrong about OpenPLC's build"
    assert checked is built


# ---------------------------------------------------------------- constant folding
# iec2c folds every expression of literals in 64 bits (an unsigned, a signed and a real value) and
# then gives each literal and binary operation only the types its value fits: what then has no
# type is refused. Variables (VAR CONSTANT ones too) and calls are never folded.
FOLD_VARS = ("i : INT; u : UINT; s : SINT; d : DINT; l : LINT; w : WORD; bt : BYTE; r : REAL; lr : LREAL; "
             "b : BOOL; t : TIME; arr : ARRAY [1..3] OF INT;")
FOLDED_REFUSED = {
    # name: (body at line 4, checker's line:col, what it says)
    "typed sum": ("  i := INT#30000 + 30000;\n", "4:8", "constant expression INT#30000 + 30000 = 60000 is out of "
                  "range for INT (-32768..32767)"),
    "untyped sum into INT": ("  i := 30000 + 30000;\n", "4:8", "constant expression 30000 + 30000 = 60000 is out "
                             "of range for INT"),
    "32767 + 1": ("  i := 32767 + 1;\n", "4:8", "= 32768 is out of range for INT"),
    "-32768 - 1": ("  i := -32768 - 1;\n", "4:8", "= -32769 is out of range for INT"),
    "typed UINT difference": ("  u := UINT#7 - 10;\n", "4:8", "constant expression UINT#7 - 10 folds to a negative"),
    "untyped difference into UINT": ("  u := 7 - 10;\n", "4:8", "constant expression 7 - 10 folds to a negative"),
    "SINT sum": ("  s := 100 + 100;\n", "4:8", "= 200 is out of range for SINT"),
    "product": ("  i := 200 * 200;\n", "4:8", "= 40000 is out of range for INT"),
    "quotient of a product": ("  d := 100000 * 100000 / 100000;\n", "4:8", "constant expression 100000 * 100000 = "
                              "10000000000 is out of range for DINT"),
    "inner sum": ("  i := (30000 + 30000) - 30000;\n", "4:9", "constant expression 30000 + 30000 = 60000"),
    "literal operand": ("  i := 65536 MOD 7;\n", "4:8", "literal 65536 is out of range for INT"),
    "literal inside": ("  i := 0 - 32768 + 1;\n", "4:12", "literal 32768 is out of range for INT"),
    "LINT overflow": ("  l := 9223372036854775807 + 1;\n", "4:8", "= 9223372036854775808 is out of range for LINT"),
    "division by zero": ("  i := i / 0;\n", "4:8", "division by a constant zero in i / 0: iec2c refuses it for INT"),
    "division by a folded zero": ("  d := d / (1 - 1);\n", "4:8", "division by a constant zero"),
    "typed zero divisor": ("  i := i / INT#0;\n", "4:8", "division by a constant zero"),
    "LREAL division by zero": ("  lr := lr / 0.0;\n", "4:9", "division by a constant zero in lr / 0.0: iec2c "
                               "refuses it for LREAL"),
    "REAL overflow": ("  r := 1.0E38 * 10.0;\n", "4:8", "is out of range for REAL"),
    "LREAL literal past float": ("  lr := 1.0E39;\n", "4:9", "literal 1.0E39 is out of range for LREAL: iec2c "
                                 "reads a REAL literal as a 32-bit float"),
    "comparison operand": ("  b := 30000 + 30000 > i;\n", "4:8", "constant expression 30000 + 30000 = 60000"),
    "IF condition": ("  IF 30000 * 2 > i THEN i := 1; END_IF;\n", "4:6", "constant expression 30000 * 2 = 60000"),
    "function argument": ("  i := ABS(30000 + 30000);\n", "4:12", "= 60000 is out of range for INT"),
    "MAX argument": ("  i := MAX(30000 + 30000, i);\n", "4:12", "= 60000 is out of range for INT"),
    "FOR bound": ("  FOR i := 1 TO 30000 + 30000 DO x := 1; END_FOR;\n", "4:17", "= 60000 is out of range for INT"),
    "unsigned with a negative part": ("  u := u + (-5 + 10);\n", "4:8", "folds to a negative (or overflowing) "
                                      "constant, refused for UINT"),
    # integer literals are never REAL in iec2c
    "integer literal into REAL": ("  r := 1;\n", "4:8", "an integer literal where REAL is expected"),
    "REAL times an integer literal": ("  r := r * 2;\n", "4:12", "an integer literal where REAL is expected"),
    "REAL and integer literals": ("  b := 1.5 > 1;\n", "4:8", "operands of > are an integer and a REAL literal"),
    "SQRT of an integer literal": ("  r := SQRT(4);\n", "4:13", "SQRT of an integer literal"),
    "MAX of REAL and an integer literal": ("  r := MAX(r, 1);\n", "4:15", "an integer literal where REAL is expected"),
    "REAL#1": ("  r := REAL#1;\n", "4:8", "REAL#1 is not a valid REAL literal"),
    # '-' is for the signed types only
    "negated UINT": ("  u := -u;\n", "4:8", "unary - of UINT"),
    "negated WORD": ("  w := -w;\n", "4:8", "unary - of WORD"),
    "-0 into UINT": ("  u := -0;\n", "4:8", "a negated value where UINT is expected"),
}


def _fold_program(body: str, extra: str = "") -> str:
    return (f"PROGRAM demo\n  VAR x AT %MW0 : INT; END_VAR\n  VAR {FOLD_VARS} {extra}END_VAR\n{body}"
            "  x := i;\nEND_PROGRAM\n" + CONFIG.format(prog="demo"))


@pytest.mark.parametrize("case", sorted(FOLDED_REFUSED))
def test_constant_expressions_iec2c_folds_and_refuses_the_checker_refuses(openplc, tmp_path, case):
    body, where, message = FOLDED_REFUSED[case]
    text = _fold_program(body)
    with pytest.raises(cbuild.OpenPlcBuildError) as err:
        cbuild.generate_c(openplc, text, tmp_path)
    assert err.value.diagnostics[0].stage == "iec2c" and err.value.diagnostics[0].line == 4
    with pytest.raises(StError) as exc:
        check(parse_text(text, "f.st"))
    assert any(str(d).startswith(f"f.st:{where}: ") and message in d.message for d in exc.value.errors), \
        str(exc.value)


FOLDED_ACCEPTED = """  i := 30000 + 2767; i := -32768; i := - 32768; i := -(-32768); i := --32768;
  d := 30000 + 30000; u := 10 - 7; i := 30000 + (30000 - 30000); i := i + 30000 + 30000;
  i := 100 * 100; i := 32767 * -1 - 1; i := 0 / 5; d := 65536 / 65536 - 0 + d * 0;
  i := 5 MOD 0; i := i MOD 0; i := 5 MOD 0 + 32767; d := 100000 * (100000 / 100000);
  r := r / 0.0; r := 1.0 / 0.0; r := 1.0E39; r := 1.0E308 * 10.0; lr := 1.0E38 * 10.0; lr := 3.0E38;
  b := 30000 + 30000 > 5; b := 2 > 1; d := ABS(30000 + 30000); u := INT_TO_UINT(7 - 10);
  u := INT_TO_UINT(INT#7 - 10); t := t / 0; t := t * 2; i := K + K; x := arr[K4];
  w := w OR 16#FFFF; w := SHL(w, 16); w := SHL(WORD#1, 100); d := d - -5; us := 255 + 0;
  r := INT_TO_REAL(1); r := SQRT(4.0); lr := EXPT(2.0, 3); w := NOT WORD#0 OR WORD#0;
  CASE 30000 + 30000 OF 1: x := 1; END_CASE;
"""


def test_the_constant_expressions_iec2c_accepts_the_checker_accepts(openplc, tmp_path):
    """Their neighbours: folded values that fit, folds iec2c does not do (variables, VAR CONSTANTs,
    calls, typed bit-string literals such as WORD#0), MOD 0 (0 in IEC 61131-3), a REAL division by
    zero and a REAL literal past float's range (for REAL iec2c keeps the type on an overflow: the C
    computes inf)."""
    text = _fold_program(FOLDED_ACCEPTED, "us : USINT; END_VAR\n  VAR CONSTANT K : INT := 30000; K4 : INT := 4; ")
    cbuild.openplc_build(openplc, text, tmp_path)
    model = check(parse_text(text, "f.st"))
    warnings = [str(d) for d in model.diagnostics if d.severity == "warning"]
    assert any("index 4 is outside the array bounds 1..3 (iec2c accepts it" in w for w in warnings), warnings


STRAY_SEMICOLONS = ["  i := 1;\n  ;\n", "  IF b THEN i := 1; END_IF;;\n", "  FOR i := 1 TO 2 DO i := 1;; END_FOR;\n",
                    "  CASE i OF 1: i := 2;; END_CASE;\n"]


@pytest.mark.parametrize("body", STRAY_SEMICOLONS)
def test_a_stray_semicolon_is_refused_where_iec2c_refuses_it(openplc, tmp_path, body):
    text = _fold_program(body)
    with pytest.raises(cbuild.OpenPlcBuildError) as err:
        cbuild.generate_c(openplc, text, tmp_path)
    iec2c = err.value.diagnostics[0]
    assert "unexpected ';' after statement" in iec2c.message
    with pytest.raises(StError) as exc:
        check(parse_text(text, "f.st"))
    first = exc.value.errors[0]
    assert (first.line, first.col) == (iec2c.line, iec2c.col), (str(first), str(iec2c))
    assert "a stray ';' (an empty statement)" in first.message


def test_a_stray_semicolon_after_a_statement_is_refused_at_it():
    """iec2c puts `x := 1;;` one column past the second ';' (at a body's first statement); the checker, at it."""
    with pytest.raises(StError) as exc:
        check(parse_text(_fold_program("  i := 1;;\n"), "f.st"))
    assert str(exc.value.errors[0]).startswith("f.st:4:10: syntax error: a stray ';'")
    check(parse_text(_fold_program("  IF b THEN i := 1; END_IF;\n  (* a comment *)\n  i := 2;\n"), "f.st"))


FUNCTION_INPUT = """FUNCTION F_Dec : INT
  VAR_INPUT n : INT; END_VAR
  n := n - 1;
  FOR n := n TO 3 DO F_Dec := n; END_FOR;
END_FUNCTION
FUNCTION_BLOCK FB_Dec
  VAR_INPUT n : INT; END_VAR
  VAR_OUTPUT y : INT; END_VAR
  n := n - 1;
  y := n;
END_FUNCTION_BLOCK
PROGRAM demo
  VAR x AT %MW0 : INT; END_VAR
  VAR k : INT := 5; f : FB_Dec; END_VAR
  x := F_Dec(n := k);
  f(n := k);
  x := x + f.y + k;
END_PROGRAM
""" + CONFIG.format(prog="demo")


def test_a_function_or_block_assigning_its_own_input_is_accepted_by_both(openplc, tmp_path):
    """iec2c takes a FUNCTION's VAR_INPUT as its local variable: it may be assigned and be a FOR variable."""
    cbuild.openplc_build(openplc, FUNCTION_INPUT, tmp_path)
    check(parse_text(FUNCTION_INPUT, "f.st"))
