"""The farm link's message builders against the contract's JSON schemas (gateway/farmlink/schemas/)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from gateway.asapplied.pertree import SprayOutput, TreeExtents, doses_per_tree
from gateway.farmlink import messages as m
from gateway.farmlink.alarmtext import ALARM_TEXT
from gateway.farmlink.schemas import problems
from gateway.farmlink.survey import mapped_trees
from gateway.farmlink.asapplied import applied_trees
from gateway.plc.exchange_map import load
from gateway.plc.flowlog import FlowRecord

EPOCH = "0123456789abcdef0123456789abcdef"
ROOT = Path(__file__).resolve().parents[3]


def wrap(kind, body, oid=7):
    return m.message(kind, "sp-01", EPOCH, oid, 1_766_000_000.25, body)


def rec(seq=3, **kw):
    base = dict(seq=seq, time_ms=4200, flow_lph=312.5, pressure_bar=4.9, left_l=1.25, right_l=1.5,
                valves=0x8000 | 0x1F, mode=2, alarms=4)
    base.update(kw)
    return FlowRecord(**base)


def test_flow_message_follows_its_schema_and_carries_the_job():
    doc = wrap("flow", m.flow_body(2, rec(), m.Job("B7", "copper")))
    assert problems("flow", doc) == []
    assert doc["schema"] == "orchard.flow/1" and doc["plc_run"] == 2 and doc["seq"] == 3
    assert (doc["block"], doc["product"]) == ("B7", "copper")
    assert problems("flow", wrap("flow", m.flow_body(1, rec(), m.Job()))) == []     # no job: nulls


def test_a_non_finite_plc_value_makes_a_message_the_farm_rejects_naming_the_field():
    doc = wrap("flow", m.flow_body(1, rec(flow_lph=float("nan")), m.Job()))
    json.dumps(doc, allow_nan=False)                     # still JSON
    assert doc["flow_lph"] is None
    assert any(p.startswith("flow_lph:") for p in problems("flow", doc))


def test_a_wrong_envelope_is_refused_by_the_schema():
    doc = wrap("flow", m.flow_body(1, rec(), m.Job()))
    assert problems("flow", {**doc, "epoch": "XYZ"})[0].startswith("epoch:")
    assert problems("flow", {**doc, "id": 0})[0].startswith("id:")
    assert problems("flow", {**doc, "extra": 1})            # additionalProperties false
    with pytest.raises(ValueError, match="not a farm-link kind"):
        m.message("flows", "sp", EPOCH, 1, 0.0, {})


def test_alarm_changes_from_the_alarm_word_name_the_exchange_maps_bits():
    bits = load().alarm_bits
    low, estop = bits["ALM_PRESSURE_LOW"], bits["ALM_ESTOP"]
    assert m.alarm_changes(0, low | estop, bits) == [("ALM_PRESSURE_LOW", True), ("ALM_ESTOP", True)]
    assert m.alarm_changes(low | estop, estop, bits) == [("ALM_PRESSURE_LOW", False)]
    assert m.alarm_changes(estop, estop, bits) == []
    doc = wrap("alarm", m.alarm_body(1, "ALM_ESTOP", True, ALARM_TEXT["ALM_ESTOP"]))
    assert problems("alarm", doc) == []


def test_every_alarm_bit_has_the_operators_words_and_the_hmi_says_the_same():
    assert set(load().alarm_bits) <= set(ALARM_TEXT)
    js = (ROOT / "hmi/static/hmi.js").read_text()
    table = js[js.index("const ALARM_TEXT = {"):]
    table = table[:table.index("};")]
    hmi = dict(re.findall(r'^\s*([A-Z_]+): "([^"]*)",?$', table, re.M))
    assert hmi == ALARM_TEXT


def test_command_message_says_who_gave_it():
    doc = wrap("command", m.command_body(12, "otto", "operator", "127.0.0.1", "command", {"mode": "sensor"},
                                         False, "403: needs the operator role"))
    assert problems("command", doc) == []
    assert (doc["user"], doc["role"], doc["accepted"]) == ("otto", "operator", False)


def test_status_message_from_the_gateways_status_in_si():
    status = {"link": "up", "mode": "sensor", "source_active": "lidar", "flow_lpm": 5.0, "pressure_bar": 5.1,
              "speed_kmh": 7.2, "alarms": ["ALM_DOSE_SHORT", "GW_NOT_FINITE"]}
    doc = wrap("status", m.status_body(status, m.Job("B1", None)))
    assert problems("status", doc) == []
    assert doc["mode"] == "SENSOR" and doc["flow_lph"] == pytest.approx(300.0)
    assert doc["speed_mps"] == pytest.approx(2.0) and doc["block"] == "B1"
    down = wrap("status", m.status_body({"link": "down", "plc_running": False}, m.Job()))
    assert problems("status", down) == [] and down["mode"] == "UNKNOWN" and down["flow_lph"] is None


def test_asapplied_message_per_tree_from_a_passes_doses():
    t = np.linspace(0.0, 10.0, 101)
    x = t * 1.0
    litres = np.zeros((101, 2, 3))
    litres[:, 0, :] = 0.01
    litres[:, 1, 0] = 0.02
    ext = TreeExtents(side=np.array([0, 1, 1]), start_m=np.array([1.0, 2.0, 6.0]),
                      end_m=np.array([3.0, 4.0, 8.0]), volume_m3=np.array([1.5, 2.0, 0.0]))
    doses = doses_per_tree(SprayOutput(t, x, litres), ext)
    trees = applied_trees([f"t{i}" for i in range(3)], ext.side, np.array([44.1, 44.2, 44.3]),
                          np.array([11.1, 11.2, 11.3]), doses)
    info = m.PassInfo("sensor, LiDAR", "B1", "copper", "3", 1_766_000_000.0, 1_766_000_010.0, 10.0, 4.5)
    doc = wrap("asapplied", m.asapplied_body(info, trees, doses.total_l, float(doses.off_target_l.sum())))
    assert problems("asapplied", doc) == []
    assert doc["area_m2"] == pytest.approx(45.0)
    assert doc["litres"] == pytest.approx(float(litres.sum()))
    assert [tr["side"] for tr in doc["trees"]] == ["left", "right", "right"]
    assert doc["trees"][2]["l_per_m3"] is None              # a tree of no volume
    assert sum(tr["litres"] for tr in doc["trees"]) + doc["off_target_l"] == pytest.approx(doc["litres"])
    with pytest.raises(ValueError, match="row spacing"):
        m.asapplied_body(m.PassInfo("p", "B", "P", None, 0, 1, 10, 0.0), trees, 1.0, 0.0)


def test_treemap_message_from_a_surveys_placed_trees():
    from gateway.canopy.trees import Tree
    from gateway.geo.georef import PlacedTree
    trees = [Tree("left", 0, 0.0, 1.0, 0.0, 1.0, 2.5, 1.2, (0.3, 0.5, 0.4), 1.5),
             Tree("right", 0, 2.0, 3.0, 2.0, 3.0, 2.2, 0.9, (0.2, 0.4, 0.3), 1.6),
             Tree("right", 1, 4.0, 5.0, 4.0, 5.0, 2.0, 0.8, (0.2, 0.3, 0.3), 1.6)]
    placed = [PlacedTree(trees[0], True, 1.0, 2.0, 44.5, 11.3, 90.0),
              PlacedTree(trees[1], True, 3.0, 2.0, 44.5001, 11.3001, 90.0),
              PlacedTree(trees[2], False, None, None, None, None, None, "in a GNSS gap")]
    mapped = mapped_trees(placed)
    assert [t.tree for t in mapped] == ["left-0", "right-0"]        # the unplaced tree is not on the map
    doc = wrap("treemap", m.treemap_body("survey-1", "B1", 1_766_000_000.0, mapped))
    assert problems("treemap", doc) == []
    assert doc["trees"][0]["sections_m3"] == [0.3, 0.5, 0.4] and doc["trees"][0]["row"] is None


def test_topics_and_sprayer_ids():
    assert m.topic("sp-01", "flow") == "orchard/v1/sp-01/flow"
    for bad in ("a/b", "", "x" * 65, "sp 1", "+", "#"):
        with pytest.raises(ValueError, match="sprayer id"):
            m.topic(bad, "flow")
