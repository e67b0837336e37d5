"""The S7-1200 sources as TIA Portal reads them: checked on the generated text,
point by point (issue 17): no ARRAY of an ARRAY, retentivity declared on every
DB, analog inputs read as the S7's signed INT with its own 4-20 mA and 0-10 V
scaling, each IEC timer's ET and Q read once per call, no LWord, and the TIME
conversions TIA counts in milliseconds refused."""
import re

import pytest

from rig import LIB, MAIN
from scaling import TARGETS
from sim_plc.st import parse_files
from sprayer.plcbuild.build import load_sources
from sprayer.plcbuild.scl import S7_ANALOG_SCALING, SclError, generate

OPENPLC, S7 = TARGETS


@pytest.fixture(scope="module")
def sources():
    return generate(load_sources())


def code(text: str) -> str:
    return re.sub(r"//.*", "", text)


def test_no_array_has_an_array_as_its_element(sources):
    for name, text in sources.items():
        assert re.search(r"Array\[[^\]]*\] of Array", text) is None, name
    # the look-ahead queue's rates are an ARRAY of a STRUCT (a UDT) instead
    assert 'q_rates : Array[0..127] of "T_RatesEntry"' in sources["02_blocks.scl"]
    assert re.search(r'TYPE "T_RatesEntry".*rates : Array\[1..5\] of REAL;', sources["01_types.udt"], flags=re.S)


def test_every_db_declares_its_retentivity(sources):
    dbs = re.findall(r'DATA_BLOCK "(\w+)"\n(.*?)(?:STRUCT|"sprayer_main")', sources["03_exchange.db"] +
                     sources["05_instance.db"], flags=re.S)
    assert [n for n, _ in dbs] == ["EX_MW", "EX_MD", "EX_ML", "isprayer_main"]
    head = dict(dbs)
    # commands and status start from 0 after a power cycle (OpenPLC's %MW / %MD do); the instance
    # DB (the look-ahead queues, far over the S7-1200's 10 KB retentive memory) restarts clean
    for name in ("EX_MW", "EX_MD", "isprayer_main"):
        assert re.search(r"^NON_RETAIN$", head[name], flags=re.M), name
    # the totals survive one: no NON_RETAIN, and the source says it is retentive on purpose
    assert "NON_RETAIN" not in code(head["EX_ML"]) and re.search(r"^// RETAIN: retentive", head["EX_ML"], flags=re.M)
    assert "RETAIN" not in code(sources["02_blocks.scl"] + sources["04_program.scl"])


def test_analog_inputs_are_read_as_signed_int_with_the_s7_scaling(sources):
    program = code(sources["04_program.scl"])
    assert "WORD_TO_UINT" not in program
    for raw, word in (("pressure_raw", 64), ("flow_raw", 66), ("optical_left_raw", 68), ("optical_right_raw", 70),
                      ("height_left_raw", 72), ("height_right_raw", 74)):
        assert f"{raw} := INT_TO_DINT(WORD_TO_INT(%IW{word}))" in program, raw
    declared = dict(re.findall(r"(ADC_\w+) : REAL := (-?[\d.]+);", program))
    assert {k: float(v) for k, v in declared.items()} == {k: v for k, (v, _) in S7_ANALOG_SCALING.items()}
    for param, const in (("raw_at_4ma", "ADC_AT_4MA"), ("raw_at_20ma", "ADC_AT_20MA"),
                         ("raw_420_fault_low", "ADC_420_FAULT_LOW"), ("raw_420_fault_high", "ADC_420_FAULT_HIGH"),
                         ("raw_at_10v", "ADC_AT_10V"), ("raw_volt_fault_high", "ADC_VOLT_FAULT_HIGH")):
        assert f"{param} := #{const}" in program
    # the S7's 4-20 mA range: 4 mA reads 0, 20 mA 27648; NE43's limits and the codes beyond them
    assert (S7.ma(4.0), S7.ma(12.0), S7.ma(20.0)) == (0, 13824, 27648)
    assert S7.fault_low_420 < 0 and -4864 < S7.fault_low_420 and S7.fault_high_420 < 32511 < 32767
    blocks = code(sources["02_blocks.scl"])
    assert "#counts := DINT_TO_REAL(#raw);" in blocks and "raw : DINT;" in blocks


def test_each_timer_is_read_once_per_call_and_called_with_pt(sources):
    blocks = code(sources["02_blocks.scl"])
    for block in re.findall(r'FUNCTION_BLOCK "\w+".*?END_FUNCTION_BLOCK', blocks, flags=re.S):
        timers = re.findall(r"^\s*(\w+) \{InstructionName := 'TON_TIME'; LibVersion := '1.0'\} : TON_TIME;",
                            block, flags=re.M)
        assert len(timers) == block.count(": TON_TIME;")        # every instance carries TIA's attribute
        for t in timers:
            assert t.lower() != "timer"                            # beside TIA's Timer keyword
            assert len(re.findall(rf"#{t}\.(?:ET|Q)\b", block)) <= 1, t
            for call in re.findall(rf"#{t}\(([^;]*)\);", block):
                assert "PT :=" in call, (t, call)
    clock = re.search(r'FUNCTION_BLOCK "FB_ScanClock".*?END_FUNCTION_BLOCK', blocks, flags=re.S).group()
    # the scan clock takes ET and Q as outputs of the call, never as members read after it
    assert re.search(r"#lap_timer\.(ET|Q)\b", clock) is None
    assert "Q => #lap_done, ET => #et" in clock


def test_no_lword_even_where_the_ml_area_has_a_gap(tmp_path):
    f = tmp_path / "gap.st"
    f.write_text(PROGRAM.format(decls="a AT %ML0 : LREAL;\n    b AT %ML2 : LREAL;", body="b := a;"))
    text = generate(parse_files([*LIB, f]))["03_exchange.db"]
    assert "LWord" not in text and "reserve_1 : Array[0..7] of Byte;" in text


# a wrapper of the smallest kind, with the analog scaling constants every wrapper declares
PROGRAM = """PROGRAM p
  VAR
    {decls}
  END_VAR
  VAR CONSTANT
""" + "".join(f"    {k} : REAL := 1.0;\n" for k in S7_ANALOG_SCALING) + """  END_VAR
  VAR
    t : TIME;
    d : DINT;
    blk : FB_Analog420;
  END_VAR
  {body}
END_PROGRAM
"""


@pytest.mark.parametrize("decls, body, message", [
    ("", "d := TIME_TO_DINT(t);",
     r"gap.st:\d+:\d+: TIME_TO_DINT counts seconds in MatIEC and the soft PLC but milliseconds in TIA"),
    ("", "t := DINT_TO_TIME(d);", r"DINT_TO_TIME counts seconds"),
    ("ai AT %IW0 : UINT;", "d := UINT_TO_DINT(ai) + 1; blk(raw := ai);",
     r"gap.st:\d+:\d+: analog input ai is UINT on OpenPLC and INT on the S7-1200: use it only as UINT_TO_DINT\(ai\)"),
])
def test_what_would_run_wrongly_on_the_s7_is_refused_with_its_place(tmp_path, decls, body, message):
    f = tmp_path / "gap.st"
    f.write_text(PROGRAM.format(decls=decls or "x AT %MW0 : INT;", body=body))
    files = parse_files([*LIB, f])
    with pytest.raises(SclError, match=message):
        generate(files)


def test_a_scaling_constant_without_an_s7_value_is_refused(tmp_path):
    f = tmp_path / "wrapper.st"
    f.write_text(MAIN.read_text().replace("ADC_AT_10V : REAL", "ADC_AT_5V : REAL := 1.0;\n    ADC_AT_10V : REAL"))
    with pytest.raises(SclError, match=r"no S7 value for \['ADC_AT_5V'\]"):
        generate(parse_files([*LIB, f]))


def test_a_timer_read_twice_in_a_block_is_refused(tmp_path):
    f = tmp_path / "twice.st"
    f.write_text(PROGRAM.format(decls="x AT %MW0 : INT;", body="tm(IN := TRUE, PT := T#1s);\n"
                                "  IF tm.Q THEN t := tm.ET; END_IF;").replace("blk : FB_Analog420;", "tm : TON;"))
    with pytest.raises(SclError, match=r"p reads tm.ET/.Q more than once; take them once as outputs of the call"):
        generate(parse_files([*LIB, f]))


def test_the_analog_base_address_is_a_build_option(tmp_path):
    from sprayer.plcbuild.build import build
    build(tmp_path, s7_analog_base=96)
    program = (tmp_path / "s7-1200" / "04_program.scl").read_text()
    assert "pressure_raw := INT_TO_DINT(WORD_TO_INT(%IW96))" in program
    assert "height_right_raw := INT_TO_DINT(WORD_TO_INT(%IW106))" in program and "%IW64" not in program
    readme = (tmp_path / "s7-1200" / "README.md").read_text()
    assert "from %IW96 to %IW106" in readme and "| `ai_pressure` | %IW0 | UINT | input_register 0 | %IW96 |" in readme
    with pytest.raises(SclError, match="S7 analog base address 97: an even byte address"):
        generate(load_sources(), 97)


def test_the_s7_readme_walks_from_a_new_project_to_a_running_plc_in_tias_order(tmp_path):
    from sprayer.plcbuild.build import build
    build(tmp_path)
    readme = " ".join((tmp_path / "s7-1200" / "README.md").read_text().split())
    steps = ["*Add new device*", "%IW64 and %IW66", "SM 1231", "range *4..20 mA*", "*+/-10 V*",
             "*Full access (no protection)*", "*Permit access with PUT/GET", "*Generate blocks from source*",
             "`Main` [OB1]", "*Manual*", "`EX_MW` = DB1002, `EX_MD` = DB1004, `EX_ML` = DB1008",
             "**Retentivity**", "*Software (rebuild all blocks)*", "*Download to device*", "sprayer gateway --s7"]
    where = [readme.find(s) for s in steps]
    assert -1 not in where, [s for s, w in zip(steps, where) if w < 0]
    assert where == sorted(where), [s for s, w in zip(steps, where)]
    # the scaling the README asks for is the one generated
    assert "4 mA = 0, 20 mA = 27648, 10 V = 27648" in readme
    assert (S7.ma(4.0), S7.ma(20.0), S7.volts(10.0)) == (0, 27648, 27648)
