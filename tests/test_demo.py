"""`sprayer demo`, the main job, end to end on a short simulated run: the
survey's outputs, three closed-loop passes through the soft PLC, and the
gateway's logbook."""
import json
import sqlite3

import pytest

from sim_plc.orchard import RunConfig, simulate_run
from sim_plc.orchard.model import OrchardConfig
from sprayer import field_demo


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    config = RunConfig(orchard=OrchardConfig(trees=10, missing_right=(4,), missing_left=(6,)))
    simulate_run(config, out / "run")
    summary = field_demo.run(out, run_dir=out / "run", progress=lambda *_: None)
    return out, summary


def test_demo_writes_the_survey_the_passes_and_the_logbook(demo):
    out, summary = demo
    for name in ("survey/report.md", "survey/map.json", "survey/trees.geojson", "spray_passes.png",
                 "summary.md", "summary.json", "logbook.sqlite"):
        assert (out / name).is_file(), name
    rows = sqlite3.connect(out / "logbook.sqlite").execute("SELECT COUNT(*), MIN(seq), MAX(seq) FROM flow_log").fetchone()
    assert rows[0] >= 10 and rows[0] == rows[2] - rows[1] + 1       # every record, none missing
    assert json.loads((out / "summary.json").read_text())["passes"] == summary["passes"]


def test_sensor_passes_spray_less_than_conventional_and_lidar_least(demo):
    _, summary = demo
    litres = {p["pass"]: p["litres"] for p in summary["passes"]}
    assert litres["conventional"] > litres["sensor, optical"] > litres["sensor, LiDAR"] > 0
    # the PLC's flowmeter totalizer agrees with what the nozzles gave
    for p in summary["passes"]:
        assert p["litres"] == pytest.approx(p["litres_nozzles"], rel=0.05)


def test_the_lidar_pass_sprays_the_dose_equation_9_predicts(demo):
    _, summary = demo
    lidar = next(p for p in summary["passes"] if p["pass"] == "sensor, LiDAR")
    assert summary["dose_l_m3"] == pytest.approx(0.033)           # the survey report's k
    # this 10-tree run: the trim still converging on the first trees and the live geometry's +5 %
    # against the survey's volume give +12 %; the 92 m demo holds 5 % (README, Dose control)
    assert lidar["litres"] == pytest.approx(summary["eq9_litres"], rel=0.15)
    assert lidar["l_per_m3"] == pytest.approx(summary["dose_l_m3"], rel=0.15)
    conv = next(p for p in summary["passes"] if p["pass"] == "conventional")
    assert conv["l_per_m3"] > 2 * summary["dose_l_m3"]            # the fixed rate knows no dose
