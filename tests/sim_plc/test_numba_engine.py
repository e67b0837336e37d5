"""The numba engine (sim_plc.runtime.jit.NumbaPLC): the soft PLC's own generated code compiled by
numba must give, scan for scan, what the python engine gives: the sprayer program in every mode
and source on every located variable, the lab's passes event for event, random programs
(tests/randprog.py without ULINT / LWORD, which it does not hold) on every located output; a
fault stops it with the python engine's message (file:line:col), and what it cannot hold is
refused by name and place."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from diffprog import random_trace
from randprog import generate
from sim_plc.lab.protocol import LagProtocol, run_lag_series
from sim_plc.lab.rig import LabRig, PlcSpec
from sim_plc.plant.params import PlantParams
from sim_plc.plant.signals import ma_raw, volt_raw
from sim_plc.program import load_sprayer
from sim_plc.runtime import SoftPLC
from sim_plc.runtime import jit
from sim_plc.runtime.jit import NumbaPLC
from sim_plc.st.diagnostics import StError

RANDOM_SEEDS = (1004, 1014, 1016)      # random programs numba builds in a few seconds each


@pytest.fixture(scope="module")
def engines():
    return NumbaPLC(load_sprayer()), load_sprayer()


def _settings(mode: int, source: int) -> list[tuple[str, object]]:
    return [("di_main_switch", True), ("di_estop_ok", True), ("ai_pressure", ma_raw(3.0, 10.0)),
            ("ai_flow", ma_raw(500.0, 1000.0)), ("ai_height_left", volt_raw(2.3, 5.0)),
            ("ai_height_right", volt_raw(1.1, 5.0)), ("cmd_mode", mode), ("cmd_source", source),
            ("cmd_speed_mps", 1.67), ("cfg_sensor_ahead_m", 1.0), ("cfg_lidar_ahead_m", 1.2),
            ("cmd_compensate", 1), ("cfg_valve_open_s", 0.3), ("cfg_valve_close_s", 0.5),
            ("cfg_dose_l_m3", 0.033), ("cfg_nozzle_flow_lps", 0.025), ("cfg_nozzle_ref_bar", 1.72)]


def _changes(k: int) -> list[tuple[str, object]]:
    """Canopy coming and going on both sensors, the gateway's LiDAR data at a third of the scans
    (masks, cross-sections, some out of range), the pressure dipping below the cutoff once."""
    out = [("ai_optical_left", volt_raw(1.0, 3.0) if (k // 70) % 2 else volt_raw(3.0, 3.0)),
           ("ai_optical_right", volt_raw(1.2, 3.0) if (k // 55) % 3 else volt_raw(2.9, 3.0))]
    if k % 3 == 0:
        out += [("gw_heartbeat", k & 0xFFFF), ("lidar_mask_right", 0x1F if (k // 90) % 2 else 0x06),
                ("lidar_mask_left", (k // 40) & 0x1F), ("lidar_area_right_2", 0.2 + 0.005 * (k % 60)),
                ("lidar_area_left_3", 3.5 if k % 500 < 30 else 0.4)]
    if 1200 <= k < 1300:
        out.append(("ai_pressure", ma_raw(1.2, 10.0)))
    elif k == 1300:
        out.append(("ai_pressure", ma_raw(3.0, 10.0)))
    return out


@pytest.mark.parametrize("mode,source", [(1, 0), (2, 0), (2, 1), (2, 2)])
def test_sprayer_program_scan_for_scan_as_the_python_engine(engines, mode, source):
    nb, py = engines
    addr = {v.path.split(".", 1)[1]: v.address for v in py.located()}
    refs = [v.address for v in py.located()] + ["instance0.sprayer.speed", "instance0.sprayer.side_left.q_opt.count",
                                                "instance0.sprayer.side_right.duties[3]"]
    for plc in engines:
        plc.cold_restart()
        for name, value in _settings(mode, source):
            plc.set(addr[name], value)
        plc.advance(0.5)
    read_nb, read_py = nb.reader(refs), py.reader(refs)
    moved = set()
    for k in range(2000):
        for plc in engines:
            for name, value in _changes(k):
                plc.set(addr[name], value)
            plc.scan(1)
        a, b = read_nb(), read_py()
        assert a == b, f"scan {k}: " + ", ".join(f"{r} {x!r} != {y!r}" for r, x, y in zip(refs, a, b) if x != y)
        assert [type(x) for x in a] == [type(y) for y in b]
        moved.add(nb.get("instance0.do_sec_left_2"))
    assert nb.time_ms == py.time_ms == 2000 * 10 + 500
    assert moved == {True, False} or mode == 1          # the sections followed the canopy


def test_lab_passes_are_the_same_on_both_engines():
    events = {}
    for engine in ("numba", "python"):
        plc = PlcSpec(engine, 2).load()
        assert plc.tick_s == 0.002
        rig = LabRig(plc, PlantParams(), rng=random.Random(3))
        series = run_lag_series(rig, LagProtocol(speeds_kmh=(5.0,), replications=2, seed=3), compensate=True,
                                open_s=0.3, close_s=0.55)
        events[engine] = repr(series.events)
        assert rig.totals_l()["sensor_left"] > 0
    assert events["numba"] == events["python"]


def test_reader_paths_and_restart(engines):
    nb, py = engines
    nb.cold_restart()
    lv = {v.path.split(".", 1)[1]: v for v in nb.located()}
    nb.set(lv["di_main_switch"].address, True)                          # a located input's image ...
    assert nb.get("instance0.di_main_switch") is False
    nb.set(lv["cmd_speed_mps"].address, 1.5)                            # (located memory: the variable)
    assert nb.get("instance0.cmd_speed_mps") == 1.5
    hb = nb.get("instance0.st_heartbeat")
    nb.scan(3)                                                          # ... reaches the variable at a scan
    assert nb.get("instance0.di_main_switch") is True
    assert nb.get(lv["di_main_switch"].address) is True
    assert nb.get("instance0.st_heartbeat") == (hb + 3) & 0xFFFF and nb.time_ms == 30
    nb.set("instance0.sprayer.side_left.areas[2]", 0.75)                # inside a nested block, an array element
    assert nb.get("instance0.sprayer.side_left.areas[2]") == 0.75
    assert nb.type_of("instance0.sprayer.side_left.areas[2]") == "REAL"
    with pytest.raises(KeyError, match="outside 1..5"):
        nb.get("instance0.sprayer.side_left.areas[6]")
    with pytest.raises(KeyError, match="no variable no_such"):
        nb.get("instance0.sprayer.no_such")
    with pytest.raises(KeyError, match="not an elementary"):
        nb.get("instance0.sprayer.side_left")
    with pytest.raises(KeyError, match="%QX9.7"):
        nb.get("%QX9.7")
    with pytest.raises(ValueError, match="out of range"):
        nb.set(lv["cmd_mode"].address, 1 << 20)
    nb.cold_restart()
    assert nb.time_ms == 0 and nb.get("instance0.di_main_switch") is False
    assert nb.get("instance0.sprayer.side_left.areas[2]") == 0.0


FAULTY = """
PROGRAM Main
  VAR
    i AT %IW0 : INT := 1;
    n AT %QW0 : INT;
    q AT %QX0.0 : BOOL;
  END_VAR
  VAR
    a : ARRAY [1..3] OF INT;
    s : T_Pair;
  END_VAR
  n := n + 1;
  q := TRUE;
  s.x := s.x + 0.5;
  a[i] := n;
END_PROGRAM
TYPE T_Pair : STRUCT x : REAL; y : BOOL; END_STRUCT; END_TYPE
CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK t (INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH t : Main;
  END_RESOURCE
END_CONFIGURATION
"""


def test_a_fault_stops_it_with_the_python_engines_message():
    nb, py = NumbaPLC.from_source(FAULTY, "faulty.st"), SoftPLC.from_source(FAULTY, "faulty.st")
    for plc in (nb, py):
        plc.scan(3)
        assert plc.get("%QW0") == 3 and plc.get("%QX0.0") is True and plc.fault is None
        assert plc.get("instance0.a[1]") == 3 and plc.get("instance0.s.x") == 1.5
        plc.set("%IW0", 7)
        plc.scan(4)                                     # the first of them faults
    assert nb.fault is not None and str(nb.fault) == str(py.fault)
    assert (nb.fault.file, nb.fault.line) == ("faulty.st", 15) and "index 7 outside 1..3" in nb.fault.message
    assert nb.time_ms == py.time_ms == 30
    assert nb.get("%QX0.0") is False and nb.get("%QW0") == 0      # outputs safe, as the python engine's
    assert nb.get("instance0.s.x") == py.get("instance0.s.x") == 2.0  # the faulting scan's work until the fault
    nb.scan(5)
    assert nb.time_ms == 30                             # stopped
    nb.cold_restart()
    nb.scan(1)
    assert nb.fault is None and nb.get("%QW0") == 1 and nb.get("%IW0") == 1


def test_what_it_cannot_hold_is_refused_by_name_and_place():
    text = FAULTY.replace("    s : T_Pair;\n", "    s : T_Pair;\n    big : ULINT;\n")
    with pytest.raises(StError, match=r"wide\.st:11:5: the numba engine holds no ULINT \(big\)"):
        NumbaPLC.from_source(text, "wide.st")
    SoftPLC.from_source(text, "wide.st")                 # the python engine runs it


@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_random_program_scan_for_scan_as_the_python_engine(seed):
    rp = generate(seed, without=("ULINT", "LWORD"))
    py, nb = SoftPLC.from_source(rp.text, f"rand{seed}.st"), NumbaPLC.from_source(rp.text, f"rand{seed}.st")
    outs = [v.address for v in py.located() if v.direction != "input"]
    assert len(outs) > 20
    by_scan: dict[int, list] = {}
    for s, a, v in random_trace(random.Random(seed), rp.prog.inputs, 120, 0.3):
        by_scan.setdefault(s, []).append((a, v))
    read_py, read_nb = py.reader(outs), nb.reader(outs)
    for s in range(120):
        for plc in (py, nb):
            for a, v in by_scan.get(s, []):
                plc.set(a, v)
            plc.scan(1)
        x, y = read_py(), read_nb()
        same = [a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)) for a, b in zip(x, y)]
        assert all(same), f"seed {seed} scan {s}: " + ", ".join(
            f"{o} {a!r} != {b!r}" for o, a, b, ok in zip(outs, x, y, same) if not ok)
        assert str(py.fault) == str(nb.fault)


def test_the_build_is_cached_outside_the_checkout(engines):
    nb, _ = engines
    d = jit.cache_dir()
    modules = sorted(p.name for p in d.glob("sprayer_bodies_*.py"))
    assert modules and any(d.rglob("*.nbi"))            # numba's index of the cached machine code
    assert not d.resolve().is_relative_to(jit.Path(__file__).resolve().parents[2])     # (a path, not a prefix)
    assert np.dtype(nb.root_dtype).itemsize > 1000


def test_code_numba_cannot_type_is_refused_saying_where(monkeypatch, tmp_path):
    """Should the compiler write something numba does not type, the build says so in a line
    with numba's reason and place, and points to the python engine (not numba's traceback)."""
    from sim_plc.runtime import compiler
    monkeypatch.setenv(jit.CACHE_ENV, str(tmp_path))
    real = compiler.numba_source
    monkeypatch.setattr(compiler, "numba_source", lambda model: real(model).replace("self.N = ", "self.N = 'n' + "))
    with pytest.raises(RuntimeError, match=r"^engine numba: numba cannot compile this program: .+\(File .+, line \d+"
                                           r".*\); use the python engine$") as info:
        NumbaPLC.from_source("PROGRAM counter VAR n : INT; END_VAR n := n + 1; END_PROGRAM", "c.st")
    assert "\n" not in str(info.value)


C_FLOATS = """
PROGRAM floats
  VAR
    x : REAL := 1.0; z : REAL; l : LREAL := -2.0; lz : LREAL; n : INT := 7; nz : INT;
    q : REAL; lq : LREAL; r : REAL; ln0 : REAL; big : REAL; nanq : BOOL; m : INT; d : INT;
  END_VAR
  q := x / z; lq := l / lz; r := SQRT(-x); ln0 := LN(z); big := EXP(1000.0 * x);
  nanq := r = r; m := n MOD nz;
  IF x > 2.0 THEN d := n / nz; END_IF;
END_PROGRAM
"""


def test_floating_point_as_c_and_integer_division_by_zero_faults():
    """numba's own error model raises on x / 0.0 as Python does; C gives inf and NaN, and so
    must the engine, while an integer division by zero still faults (MOD by zero is 0)."""
    nb, py = NumbaPLC.from_source(C_FLOATS, "floats.st"), SoftPLC.from_source(C_FLOATS, "floats.st")
    refs = ["instance0.q", "instance0.lq", "instance0.ln0", "instance0.big", "instance0.nanq", "instance0.m"]
    for plc in (nb, py):
        plc.scan(2)
        assert plc.fault is None
        assert plc.reader(refs)() == [math.inf, -math.inf, -math.inf, math.inf, False, 0]
        assert math.isnan(plc.get("instance0.r"))
        plc.set("instance0.x", 3.0)
        plc.scan(1)
    assert nb.fault is not None and str(nb.fault) == str(py.fault) and "division by zero" in nb.fault.message
    assert nb.fault.line == 9


TASK_ORDER = """
PROGRAM pa
  VAR o AT %MW0 : INT; END_VAR
  VAR_EXTERNAL g : INT; END_VAR
  g := g + 1; o := g;
END_PROGRAM
PROGRAM pb
  VAR_EXTERNAL g : INT; END_VAR
  g := g * 2;
END_PROGRAM
CONFIGURATION Config0
  VAR_GLOBAL g : INT; END_VAR
  RESOURCE Res0 ON PLC
    TASK fast (INTERVAL := T#10ms, PRIORITY := 1);
    TASK slow (INTERVAL := T#30ms, PRIORITY := 0);
    PROGRAM i1 WITH fast : pa;
    PROGRAM i2 WITH slow : pb;
    PROGRAM i3 WITH fast : pb;
  END_RESOURCE
END_CONFIGURATION
"""


def test_program_instances_run_in_their_order_of_declaration_as_in_the_python_engine():
    """As MatIEC's RES0_run__ (tests/sim_plc/test_differential.py has the case against it): each due
    instance in the order declared, whatever its task's priority."""
    seen = {}
    for cls in (NumbaPLC, SoftPLC):
        plc = cls.from_source(TASK_ORDER, "order.st")
        out = []
        for _ in range(6):
            plc.scan(1)
            out.append(plc.get("%MW0"))
        seen[cls.__name__] = out
    assert seen["NumbaPLC"] == seen["SoftPLC"] == [1, 5, 11, 23, 93, 187]
