"""The Table-1 report: every figure follows from its inputs by equations 7-10."""
import json

import pytest

from gateway.canopy.trees import Tree
from gateway.report import FieldFacts, build_report, report_to_json, report_to_markdown


def row_of_trees(side, n, spacing=2.0, length=1.4, height=3.6, vol=2.8, lateral=2.3, skip=()):
    out = []
    for i in range(n):
        if i in skip:
            continue
        c = 1.0 + i * spacing
        out.append(Tree(side=side, index=len(out), start_m=c - length / 2, end_m=c + length / 2,
                        t_start_s=c, t_end_s=c + 1, height_m=height + 0.01 * i, volume_m3=vol,
                        section_volumes_m3=(vol / 3,) * 3, lateral_m=lateral))
    return out


def test_report_figures_follow_from_the_inputs():
    trees = row_of_trees("right", 45, skip=(7,)) + row_of_trees("left", 45, length=1.3, vol=2.2, skip=(3, 30))
    facts = FieldFacts(planted_trees={"right": 45, "left": 45}, tree_spacing_m=2.0, row_spacing_m=4.5,
                       typical_rate_l_per_ha=700)
    rep = report_to_json(build_report(trees, 92.0, facts, k=0.033, row_width_m=1.5))
    doc = json.loads(json.dumps(rep))         # what report.json holds
    k, rw, d, ca = doc["inputs"]["k_l_per_m3"], doc["inputs"]["row_width_m"], 92.0, 92.0 * 4.5 / 2
    for side, n, length, vol in (("right", 44, 1.4, 2.8), ("left", 43, 1.3, 2.2)):
        s = doc["sides"][side]
        hs = [t.height_m for t in trees if t.side == side]
        rh = sum(hs) / len(hs)
        assert s["tree_count"] == n
        assert s["mean_height_m"] == pytest.approx(rh)
        assert s["row_volume_m3"] == pytest.approx(rh * rw * d)
        assert s["on_l"] == pytest.approx(k * rh * rw * d)
        assert s["on_l_per_ha"] == pytest.approx(k * rh * rw * d / 2 / ca * 1e4)
        assert s["displacement_with_trees_m"] == pytest.approx(n * length)
        assert s["on_off_l"] == pytest.approx(k * rh * rw * n * length)
        assert s["saving_on_off_pct"] == pytest.approx(100 * (1 - n * length / d))
        assert s["tree_volume_m3"] == pytest.approx(n * vol)
        assert s["tree_volume_l_per_ha"] == pytest.approx(k * n * vol / 2 / ca * 1e4)
        assert s["saving_tree_volume_pct"] == pytest.approx(100 * (1 - n * vol / (rh * rw * d)))
    # one missing tree on the right makes one 4 m gap among 43 spacings
    assert doc["sides"]["right"]["mean_spacing_m"] == pytest.approx((42 * 2.0 + 4.0) / 43)
    assert doc["field_facts"]["total_displacement_m"] == 92.0 and not doc["empty"]


def test_markdown_is_laid_out_as_table_1():
    trees = row_of_trees("right", 10) + row_of_trees("left", 9)
    r = build_report(trees, 20.0, FieldFacts(planted_trees={"right": 10, "left": 10}))
    md = report_to_markdown(r)
    j = report_to_json(r)
    lines = md.splitlines()
    assert "| Methodology | Parameters | Right | Left |" in lines
    assert "| Field Facts | Planted Trees | 10 | 10 |" in lines
    assert "|  | Total Displacement (m) | 20.00 | 20.00 |" in lines
    on_r, on_l = j["sides"]["right"]["on_l"], j["sides"]["left"]["on_l"]
    assert f"|  | Spray Liquid ON (l) (equation 7) | {on_r:.2f} | {on_l:.2f} |" in lines
    sr = j["sides"]["right"]["saving_tree_volume_pct"]
    assert any(line.startswith("|  | Saving with Tree Volume (%) | " + f"{sr:.2f}") for line in lines)
    assert "| Perception algorithm | Tree Count | 10 | 9 |" in lines


def test_empty_run_says_so_and_divides_nothing():
    r = build_report([], 0.0)
    j = report_to_json(r)
    md = report_to_markdown(r)
    assert j["empty"] and "Empty run" in md
    assert j["sides"]["right"]["on_l"] is None and j["sides"]["left"]["saving_on_off_pct"] is None
    assert j["sides"]["right"]["tree_count"] == 0
    assert "n/a" in md and "nan" not in md.lower()
    json.dumps(j, allow_nan=False)   # strict JSON: no NaN or Infinity anywhere


def test_one_empty_side_is_reported_as_such():
    r = build_report(row_of_trees("right", 5), 12.0)
    j = report_to_json(r)
    assert j["sides"]["right"]["saving_on_off_pct"] is not None
    assert j["sides"]["left"]["on_l"] is None
    assert any("no trees" in n for n in j["sides"]["left"]["notes"])
    assert "left: no trees detected on this side" in report_to_markdown(r)


def test_a_hedge_segment_is_sprayed_but_not_counted_as_a_tree():
    trees = row_of_trees("right", 6)
    hedge = Tree(side="right", index=6, start_m=14.0, end_m=22.0, t_start_s=14.0, t_end_s=22.0, height_m=3.0,
                 volume_m3=9.0, section_volumes_m3=(3.0,) * 3, lateral_m=2.3, kind="hedge")
    with_hedge = report_to_json(build_report(trees + [hedge], 30.0))["sides"]["right"]
    without = report_to_json(build_report(trees, 30.0))["sides"]["right"]
    assert with_hedge["tree_count"] == without["tree_count"] == 6
    assert with_hedge["hedge_count"] == 1 and with_hedge["hedge_length_m"] == pytest.approx(8.0)
    assert with_hedge["mean_spacing_m"] == pytest.approx(without["mean_spacing_m"])     # the hedge is no tree step
    assert with_hedge["tree_volume_m3"] == pytest.approx(without["tree_volume_m3"] + 9.0)
    assert with_hedge["displacement_with_trees_m"] == pytest.approx(without["displacement_with_trees_m"] + 8.0)
    assert any("1 hedge segment(s), 8.0 m" in n for n in with_hedge["notes"])
    md = report_to_markdown(build_report(trees + [hedge], 30.0))
    assert "| Perception algorithm | Tree Count | 6 | 0 |" in md and "|  | Hedge Segments | 1 | 0 |" in md
    assert "Hedge Segments" not in report_to_markdown(build_report(trees, 30.0))
    assert not build_report([hedge], 30.0).empty
