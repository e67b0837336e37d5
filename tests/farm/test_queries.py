"""The farm's questions on a small farm whose figures are worked out by hand (farm_helpers.known_farm)."""
from __future__ import annotations

import datetime
import json

import psycopg
import pytest

from farm import queries
from farm.migrate import migrate
from farm_helpers import DAY1, DAY2, LAT, LON, T1, load_known_farm

D1, D2 = datetime.date.fromisoformat(DAY1), datetime.date.fromisoformat(DAY2)


@pytest.fixture
def conn(farm_db):
    migrate(farm_db)
    load_known_farm(farm_db)
    with psycopg.connect(farm_db) as c:
        yield c


def test_litres_per_block(conn):
    assert queries.litres_per_block(conn) == {"B1": 45.0, "B2": 10.0}
    assert queries.litres_per_block(conn, since=D2) == {"B1": 20.0}
    assert queries.litres_per_block(conn, until=D1) == {"B1": 25.0, "B2": 10.0}


def test_totals_per_block_product_day_and_sprayer(conn):
    def t(by, **kw):
        return [tuple(r.values()) for r in queries.totals(conn, by, **kw)]
    # litres, area (m2: length x spacing of the passes), passes
    assert t(["block"]) == [("B1", 45.0, 600.0, 2), ("B2", 10.0, 400.0, 1)]
    assert t(["product"]) == [("copper", 25.0, 400.0, 1), ("sulphur", 30.0, 600.0, 2)]
    assert t(["day"]) == [(DAY1, 35.0, 800.0, 2), (DAY2, 20.0, 200.0, 1)]
    assert t(["sprayer"]) == [("s1", 45.0, 600.0, 2), ("s2", 10.0, 400.0, 1)]
    assert t([]) == [(55.0, 1000.0, 3)]
    assert t(["block", "product"], since=D2) == [("B1", "sulphur", 20.0, 200.0, 1)]
    assert t(["day"], block="B1") == [(DAY1, 25.0, 400.0, 1), (DAY2, 20.0, 200.0, 1)]
    assert t(["block"], product="sulphur", sprayer="s2") == [("B2", 10.0, 400.0, 1)]
    assert t(["block"], since=D1, until=D1, product="none such") == []
    with pytest.raises(ValueError, match="by: 'block,colour'"):
        queries.totals(conn, ["block", "colour"])


def test_sprayed_trees_with_their_doses(conn):
    every = queries.sprayed_trees(conn, "B1")
    assert every["type"] == "FeatureCollection"
    got = [(f["properties"]["tree"], f["properties"]["pass_id"], f["properties"]["l_per_m3"], f["properties"]["litres"])
           for f in every["features"]]
    assert got == [("T1", "p1", 1.2, 2.4), ("T2", "p1", 0.4, 0.4), ("T1", "p2", 0.8, 1.6)]
    assert every["features"][1]["geometry"] == {"type": "Point", "coordinates": [LON, LAT + 0.00005]}
    assert [f["properties"]["pass_id"] for f in queries.sprayed_trees(conn, "B1", since=D2)["features"]] == ["p2"]
    assert len(queries.sprayed_trees(conn, "B1", product="copper")["features"]) == 2
    assert queries.sprayed_trees(conn, "B2")["features"] == []


def test_tree_map_from_the_latest_survey(conn):
    tm = queries.tree_map(conn, "B1")
    assert tm is not None and tm["survey_id"] == "new" and tm["surveyed_at"] == T1
    assert [(f["properties"]["tree"], f["properties"]["row"], f["properties"]["volume_m3"]) for f in tm["features"]] == \
        [("T1", "R1", 2.0), ("T2", "R1", 1.0)]
    assert tm["features"][0]["properties"]["sections_m3"] == [0.5, 1.0, 0.5]
    assert tm["features"][0]["geometry"] == {"type": "Point", "coordinates": [LON, LAT]}
    # the outline holds every tree, 2 m around them: a 5.56 m segment widened by 2 m each side
    outline = json.dumps(tm["outline"])
    inside, area = conn.execute(
        "SELECT bool_and(ST_Contains(ST_GeomFromGeoJSON(%s), geom)), ST_Area(ST_GeomFromGeoJSON(%s)::geography)"
        " FROM survey_trees WHERE id = 7", (outline, outline)).fetchone()
    assert inside
    assert area == pytest.approx(4 * 5.56 + 3.1416 * 4, rel=0.03)
    assert queries.tree_map(conn, "B2") is None


def test_blocks_and_sprayers(conn):
    assert queries.blocks(conn) == [{"block": "B1", "surveyed_at": T1, "litres": 45.0, "area_m2": 600.0},
                                    {"block": "B2", "surveyed_at": None, "litres": 10.0, "area_m2": 400.0}]
    assert [s["sprayer"] for s in queries.sprayers(conn)] == ["s1", "s2"]
