"""The MatIEC engine behind the soft PLC's interface (sim_plc.matiec.engine.MatiecPLC): the lab
rig closed around it gives, pass for pass, what it gives around the Python engine; and the
engine refuses what it cannot reach, by name."""
import random

import pytest

from sim_plc.lab.protocol import LagProtocol, run_lag_series
from sim_plc.lab.rig import LabRig, PlcSpec
from sim_plc.matiec.engine import MatiecPLC
from sim_plc.plant.course import Course
from sim_plc.plant.params import PlantParams
from sprayer.plcbuild.build import load_sources
from sprayer.plcbuild.openplc import program_file


@pytest.fixture(scope="module")
def text():
    return program_file(load_sources())


def test_lab_passes_are_the_same_on_both_engines(openplc, text):
    events = {}
    for engine in ("matiec", "python"):
        plc = PlcSpec(engine, 2, text).load()
        assert plc.tick_s == 0.002
        rig = LabRig(plc, PlantParams(), rng=random.Random(3))
        series = run_lag_series(rig, LagProtocol(speeds_kmh=(6.0,), replications=2, seed=3), compensate=True,
                                open_s=0.3, close_s=0.55)
        events[engine] = repr(series.events)
        totals = rig.totals_l()
        assert plc.time_s > 5.0
    assert events["matiec"] == events["python"]
    assert totals["sensor_left"] > 0


def test_interface_reaches_located_variables_and_constants_only(openplc, text):
    plc = MatiecPLC.build(openplc, text, "sprayer.st")
    assert plc.tick_ms == 10
    lv = {v.path.split(".", 1)[1]: v for v in plc.located()}
    plc.set("instance0.di_main_switch", True)
    assert plc.get(lv["di_main_switch"].address) is True
    plc.set(lv["cmd_speed_mps"].address, 1.5)
    assert plc.get("instance0.cmd_speed_mps") == 1.5
    hb = plc.get("instance0.st_heartbeat")
    plc.scan(3)
    assert plc.get("instance0.st_heartbeat") == (hb + 3) & 0xFFFF and plc.time_ms == 30
    assert plc.get("instance0.sprayer.MODE_SENSOR") == 2           # a VAR CONSTANT, by path
    with pytest.raises(KeyError, match="VAR CONSTANT"):
        plc.get("instance0.sprayer.speed")
    with pytest.raises(KeyError, match="constant"):
        plc.set("instance0.sprayer.MODE_SENSOR", 1)
    with pytest.raises(KeyError, match="%QX9.7"):
        plc.get("%QX9.7")
    with pytest.raises(ValueError, match="out of range"):
        plc.set(lv["cmd_mode"].address, 1 << 20)
    plc.cold_restart()
    assert plc.time_ms == 0 and plc.get("instance0.di_main_switch") is False


def test_reader_gives_what_the_getters_give_on_both_engines(openplc, text):
    """plc.reader(refs): paths, addresses, a REAL, BOOLs, a VAR CONSTANT, a nested path (soft PLC),
    before every scan of a rig's pass in conventional mode and after a cold restart; an unknown
    name is refused as accessor refuses it."""
    for engine in ("python", "matiec"):
        plc = PlcSpec(engine, None, text).load()
        lv = {v.path.split(".", 1)[1]: v for v in plc.located()}
        refs = ["instance0.do_main_valve", "instance0.do_sec_left_1", lv["do_sec_right_5"].address,
                "instance0.cmd_speed_mps", "instance0.st_heartbeat", "instance0.sprayer.MODE_SENSOR"]
        if engine == "python":
            refs += ["instance0.sprayer.speed", "instance0.sprayer.side_left.q_opt.count"]
        read = plc.reader(refs)
        getters = [plc.accessor(r)[0] for r in refs]
        rig = LabRig(plc, PlantParams(), rng=random.Random(1))
        rig.configure(mode="conventional", compensate=False)
        seen = set()

        def check(plant):
            values = read()
            assert values == [g() for g in getters]
            assert [type(v) for v in values] == [type(g()) for g in getters]
            seen.add(tuple(values[:3]))
        rig.run_pass(Course((), 4.0), random.Random(2), wait_spray_stop=False, hook=check)
        assert (True, True, True) in seen and len(seen) > 1             # the outputs did move
        plc.cold_restart()
        assert read() == [g() for g in getters] and read()[:4] == [False, False, False, 0.0]
        with pytest.raises(KeyError):
            plc.reader(["instance0.no_such_output"])
