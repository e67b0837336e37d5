"""`sprayer plc build`: the OpenPLC file, the S7-1200 sources and the
exchange map all come from the one ST source and stay consistent."""
import json
import re

import pytest

from rig import LIB, MAIN, Rig
from sim_plc.runtime import SoftPLC
from sim_plc.st import check, parse_files
from sprayer.plcbuild import build as plcbuild
from sim_plc.st.addresses import modbus_location


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("plc")
    plcbuild.build(d)
    return d


def test_gateway_map_file_is_up_to_date_with_the_st():
    assert plcbuild.gateway_map_is_current(), "run `sprayer plc build` and commit gateway/plc/exchange_map.json"


def test_readme_tables_are_generated_from_the_st():
    readme = (plcbuild.ROOT / "README.md").read_text()
    assert plcbuild.readme_tables(plcbuild.load_sources()) in readme, "run `sprayer plc build` to refresh README.md"


def test_openplc_file_is_one_self_contained_program_that_runs_like_the_sources(out):
    f = out / "openplc" / "sprayer.st"
    check(parse_files([f]))
    text = f.read_text()
    assert "//" not in re.sub(r"\(\*.*?\*\)", "", text, flags=re.S), "MatIEC refuses // comments"
    assert re.search(r"TASK main_task\(INTERVAL := T#10ms", text)
    single, multi = Rig(SoftPLC.from_files([f])), Rig(SoftPLC.from_files([*LIB, MAIN]))
    for r in (single, multi):
        r.ready(mode=2)
        r.set("cmd_source", 1)
        r.optical("right", 1.0)
        r.height("right", 1.5)
        r.run(0.5)
    assert single.valves("right") == multi.valves("right") == (True, True, False, False, False)


def test_exchange_map_has_no_overlap_and_follows_openplc_addressing(out):
    doc = json.loads((out / "openplc" / "exchange_map.json").read_text())
    used = set()
    for e in doc["entries"]:
        for k in range(e["modbus_count"]):
            key = (e["modbus_table"], e["modbus_address"] + k)
            assert key not in used, e
            used.add(key)
        if e["address"].startswith("%MD"):
            assert e["iec_type"] in ("REAL", "UDINT", "DINT") and e["modbus_count"] == 2
    assert modbus_location("%MD5") == ("holding_register", 2058, 2)
    assert modbus_location("%QX2.3") == ("coil", 19, 1)
    assert modbus_location("%ML1") == ("holding_register", 4100, 4)
    names = {e["name"]: e for e in doc["entries"]}
    assert names["cmd_mode"]["writer"] == "gateway" and names["st_status"]["writer"] == "plc"
    assert names["ai_pressure"]["writer"] == "hardware"
    assert doc["alarm_bits"]["ALM_PRESSURE_LOW"] and doc["status_bits"]["STS_SOURCE_LIDAR"]


SIZES = {"INT": 2, "UINT": 2, "WORD": 2, "REAL": 4, "UDINT": 4, "DINT": 4, "DWORD": 4, "LREAL": 8, "LWORD": 8}


def test_s7_exchange_dbs_put_every_field_at_its_openplc_slot(out):
    text = (out / "s7-1200" / "03_exchange.db").read_text()
    dbs = re.findall(r'DATA_BLOCK "(EX_M[WDL])".*?STRUCT\n(.*?)END_STRUCT', text, flags=re.S)
    assert [name for name, _ in dbs] == ["EX_MW", "EX_MD", "EX_ML"]
    doc = json.loads((out / "openplc" / "exchange_map.json").read_text())
    for name, body in dbs:
        offset = 0
        slot = {"EX_MW": 2, "EX_MD": 4, "EX_ML": 8}[name]
        for field, typ in re.findall(r"^\s*(\w+) : (\w+);", body, flags=re.M):
            entry = next((e for e in doc["entries"] if e["name"] == field), None)
            if entry is not None:
                assert offset == slot * int(re.search(r"\d+$", entry["address"]).group()), field
            offset += SIZES[typ.upper()]
    assert "S7_Optimized_Access := 'FALSE'" in text


def test_scl_sources_use_tia_spellings(out):
    code = lambda name: re.sub(r"//.*", "", (out / "s7-1200" / name).read_text())   # noqa: E731
    blocks, program = code("02_blocks.scl"), code("04_program.scl")
    assert "TIME_TO_REAL" not in blocks and "TIME_TO_DINT" in blocks   # MatIEC seconds -> TIA ms
    assert "low_timer {InstructionName := 'TON_TIME'; LibVersion := '1.0'} : TON_TIME;" in blocks
    assert "#lap_timer(IN := TRUE, PT := #LAP, Q => #lap_done, ET => #et);" in blocks
    assert 'FUNCTION "FC_HeightMask" : WORD' in blocks and "#FC_HeightMask := #mask;" in blocks
    assert "VAR_TEMP" in blocks                                           # FC locals have no static memory
    # callees come before callers
    assert blocks.index('FUNCTION_BLOCK "FB_LookAhead"') < blocks.index('FUNCTION_BLOCK "FB_Sprayer"')
    # located variables became S7 addresses; the S7 analog full scale replaced OpenPLC's
    assert '"EX_MD".cmd_speed_mps' in program and "%Q2.0 :=" in program
    # no local is left without its '#'
    for name in ("step_s", "enable", "want_left", "share_left"):
        assert re.search(rf"(?<![#.\w]){name}\b(?! :)", blocks) is None, name


def test_build_command_writes_both_targets_and_refuses_a_bad_source(tmp_path, capsys):
    from sprayer.cli import main
    assert main(["plc", "build", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "openplc" / "sprayer.st").is_file() and (tmp_path / "s7-1200" / "02_blocks.scl").is_file()
    bad = tmp_path / "bad.st"
    bad.write_text("PROGRAM p\n  VAR x : INT; END_VAR\n  x := y;\nEND_PROGRAM\n")
    assert main(["plc", "check", str(bad)]) == 1
    assert f"{bad}:3:8:" in capsys.readouterr().out
