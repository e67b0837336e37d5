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


def test_each_tree_s_litres_come_from_the_nozzles_and_are_written_as_the_as_applied_map(demo):
    import xml.etree.ElementTree as ET
    out, summary = demo
    truth = json.loads((out / "run" / "truth.json").read_text())
    present = sum(t["present"] for t in truth["trees"])
    by_pass = {p["pass"]: p for p in summary["passes"]}
    for label, slug in (("conventional", "conventional"), ("sensor, optical", "sensor_optical"),
                        ("sensor, LiDAR", "sensor_lidar"), ("sensor, map", "sensor_map")):
        folder = out / "asapplied" / slug
        doc = json.loads((folder / "trees.geojson").read_text())
        assert len(doc["features"]) == present
        litres = [f["properties"]["litres"] for f in doc["features"]]
        assert all(v > 0 for v in litres), label                     # every tree got some spray
        row = by_pass[label]
        # what the trees got plus what fell beside them is what the nozzles gave, no more, no less
        nozzles = sum(litres) + sum(doc["properties"]["off_target_l"].values())
        assert nozzles == pytest.approx(row["litres_nozzles"], abs=0.01)
        assert row["litres_on_trees"] == pytest.approx(sum(litres), abs=0.01)
        assert (folder / "map.png").stat().st_size > 10_000
        tim = ET.parse(folder / "TASKDATA" / "TASKDATA.XML").getroot().find("TSK/TIM")
        total_ml = next(int(d.get("B")) for d in tim.findall("DLV") if d.get("C") == "DET-1")
        # the TaskData totals are whole ml per section, the summary's litres to 10 ml: 5 + 5 ml apart at most
        assert total_ml == pytest.approx(1000 * row["litres_nozzles"], abs=10)
    # spraying only at the canopy puts less beside the trees, and less per m3 on them, than spraying everything
    conv, lidar = by_pass["conventional"], by_pass["sensor, LiDAR"]
    assert lidar["litres_off_target"] < 0.5 * conv["litres_off_target"]
    assert 0 < lidar["l_per_m3_canopy"] < conv["l_per_m3_canopy"]
    assert "litres per m3 of canopy" in (out / "summary.md").read_text()


def test_the_survey_s_tree_map_sprays_the_run_as_the_lidar_does(demo):
    _, summary = demo
    by_pass = {p["pass"]: p for p in summary["passes"]}
    lidar, by_map, conv = by_pass["sensor, LiDAR"], by_pass["sensor, map"], by_pass["conventional"]
    assert by_map["litres_off_target"] < 0.5 * conv["litres_off_target"]
    # both are dosed from a cross-section per band: the LiDAR's from the live scan (a few % above the
    # survey's volume), the map's from the survey's trees, so the map sprays a little less, not nothing
    assert 0.5 * lidar["litres"] < by_map["litres"] < lidar["litres"]
    assert 0.5 * lidar["l_per_m3_canopy"] < by_map["l_per_m3_canopy"] < lidar["l_per_m3_canopy"]


def test_cards_on_the_trees_show_the_coverage_of_every_pass(demo):
    out, summary = demo
    cards = summary["cards"]
    assert [p["pass"] for p in cards["passes"]] == [p["pass"] for p in summary["passes"]]
    for name in ("cards.png", "cards_conventional.png", "cards_sensor_optical.png", "cards_sensor_LiDAR.png"):
        assert (out / name).stat().st_size > 10_000, name
    conv = cards["passes"][0]
    on_trees = {p["pass"]: p["litres_on_trees"] for p in summary["passes"]}
    for p in cards["passes"]:
        assert 0.0 < p["mean_coverage_pct"] < 100.0
        if p["pass"] == "sensor, optical":
            # ON/OFF saves liquid between the trees, not on them: the cards keep most of the coverage
            assert p["mean_coverage_pct"] > 0.6 * conv["mean_coverage_pct"], p
        elif p["pass"] != "conventional":
            # the dosed passes put less on the trees too (the dose, not the fixed rate); stains merge,
            # so coverage falls less than the liquid does
            share = on_trees[p["pass"]] / on_trees["conventional"]
            assert share < p["mean_coverage_pct"] / conv["mean_coverage_pct"] < 1.0, p
    assert "| pass | litres | saving |" in (out / "summary.md").read_text()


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


def test_the_demo_s_as_applied_maps_are_farm_link_messages_without_options(demo):
    from gateway.farmlink.files import asapplied_from_geojson
    out, summary = demo
    meta = json.loads((out / "run" / "run.json").read_text())
    spacing = json.loads((out / "run" / "truth.json").read_text())["config"]["orchard"]["row_spacing_m"]
    bodies = {p["pass"]: asapplied_from_geojson(out / "asapplied" / slug / "trees.geojson", "B1", "copper").body
              for p, slug in zip(summary["passes"], ("conventional", "sensor_optical", "sensor_lidar", "sensor_map"))}
    assert len({b["pass_id"] for b in bodies.values()}) == 4                 # each pass its own
    for label, b in bodies.items():
        assert b["started_at"] == meta["start_unix_s"] < b["ended_at"], label
        # the pass drives the course (the track and a metre beyond it)
        assert meta["track_length_m"] - 1.0 < b["length_m"] < meta["track_length_m"] + 1.5, label
        assert b["area_m2"] == pytest.approx(b["length_m"] * spacing)
        assert b["litres"] == pytest.approx(next(p["litres_nozzles"] for p in summary["passes"]
                                                 if p["pass"] == label), abs=0.01)
