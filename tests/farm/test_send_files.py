"""`sprayer farm send`: a pass's as-applied map and a survey's tree map, as the project writes them,
from the command line into a gateway logbook's outbox, then a real publisher, Mosquitto, the ingest
and PostgreSQL + PostGIS; the farm's questions answer with the file's trees, doses and area, and a
file sent twice is counted once."""
from __future__ import annotations

import json
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

import psycopg
import pytest

from demo_files import simulated_run, sprayed_pass, surveyed
from farm import queries
from farm.ingest import Ingest
from farm.migrate import migrate
from farm_helpers import count
from gateway.farmlink.publisher import Publisher, PublisherSettings
from gateway.farmlink.recorder import FarmRecorder
from gateway.logbook import Logbook
from waiting import wait_until

ROOT = Path(__file__).resolve().parents[2]
SPRAYER = "sp-7"
SETTINGS = PublisherSettings(window=8, reconnect_min_s=1, reconnect_max_s=1, status_period_s=3600.0)


def send(*argv: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sprayer", "farm", "send", *map(str, argv)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


def outbox_id(done: subprocess.CompletedProcess) -> int:
    assert done.returncode == 0, done.stderr
    m = re.search(r"outbox id (\d+)", done.stdout)
    assert m, done.stdout
    assert "the gateway's farm link sends it" in done.stdout
    return int(m.group(1))


def unsent(logbook: Path) -> int:
    db = sqlite3.connect(str(logbook))
    try:
        return db.execute("SELECT count(*) FROM farm_outbox WHERE sent_at IS NULL").fetchone()[0]
    finally:
        db.close()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    out = tmp_path_factory.mktemp("sent")
    run = simulated_run(out)
    survey = surveyed(run, out / "survey")
    lidar = sprayed_pass(run, out / "asapplied", "sensor, LiDAR")
    conventional = sprayed_pass(run, out / "asapplied", "conventional")
    return survey, lidar, conventional


@pytest.fixture
def logbook(tmp_path):
    path = tmp_path / "logbook.sqlite"
    Logbook(path).db.close()                  # a gateway's logbook that never had a farm link
    return path


@pytest.fixture
def db(farm_db):
    migrate(farm_db)
    return farm_db


def test_files_sent_from_the_command_line_are_the_farm_s_trees_doses_and_area_once(made, logbook, db, mosquitto):
    survey, (lidar, doses, truth, _), (conventional, _, _, _) = made
    common = ("--logbook", logbook, "--sprayer-id", SPRAYER, "--block", "B7")
    first = outbox_id(send("asapplied", lidar, *common, "--product", "copper", "--row", "3"))
    tree_map = outbox_id(send("treemap", survey / "trees.csv", *common, "--surveyed-at", "2026-05-28T20:26:40Z"))
    assert tree_map > first
    file_trees = json.loads(lidar.read_text())["features"]
    spacing = truth["config"]["orchard"]["row_spacing_m"]
    length = json.loads(lidar.read_text())["properties"]["length_m"]
    with Ingest(mosquitto.url, db, client_id="ingest-send") as ingest:
        pub = Publisher(logbook, FarmRecorder(SPRAYER, {}), mosquitto.url, settings=SETTINGS).start()
        try:
            wait_until(lambda: count(db, "passes") == 1 and count(db, "surveys") == 1, timeout_s=20,
                       what="the pass and the survey in the farm's database")
            with psycopg.connect(db) as c:
                sprayed = queries.sprayed_trees(c, "B7")
                mapped = queries.tree_map(c, "B7")
                before = queries.totals(c, by=["block", "product", "sprayer"])
            got = [(f["properties"]["tree"], f["properties"]["litres"], f["properties"]["l_per_m3"])
                   for f in sprayed["features"]]
            assert got == [(f"{f['properties']['side']}-{f['properties']['index']}", f["properties"]["litres"],
                            f["properties"]["l_per_m3"]) for f in file_trees]
            assert sum(litres for _, litres, _ in got) == pytest.approx(float(doses.litres.sum()), abs=1e-3)
            assert [f["geometry"]["coordinates"] for f in sprayed["features"]] == \
                [f["geometry"]["coordinates"] for f in file_trees]
            assert {f["properties"]["row"] for f in sprayed["features"]} == {"3"}
            assert before == [{"block": "B7", "product": "copper", "sprayer": SPRAYER, "litres": 0.0,
                               "area_m2": pytest.approx(length * spacing), "passes": 1}]
            table = (survey / "trees.csv").read_text().splitlines()[1:]
            assert mapped is not None and mapped["surveyed_at"] == 1_780_000_000.0
            assert [f["properties"]["tree"] for f in mapped["features"]] == \
                [f"{r.split(',')[0]}-{r.split(',')[1]}" for r in table]
            # the same files again: new outbox ids, the same pass and survey, nothing doubled
            again = outbox_id(send("asapplied", lidar, *common, "--product", "copper", "--row", "3"))
            outbox_id(send("treemap", survey / "trees.csv", *common, "--surveyed-at", "1780000000"))
            assert again > tree_map
            wait_until(lambda: unsent(logbook) == 0 and ingest.counts["duplicate"] >= 2, timeout_s=20,
                       what="the second copies sent and seen as duplicates")
            with psycopg.connect(db) as c:
                assert queries.totals(c, by=["block", "product", "sprayer"]) == before
                assert queries.sprayed_trees(c, "B7") == sprayed
            assert count(db, "passes") == 1 and count(db, "surveys") == 1
            assert count(db, "applied_trees") == len(file_trees)
            # another pass over the same row is another pass: its area counts
            outbox_id(send("asapplied", conventional, *common, "--product", "copper"))
            wait_until(lambda: count(db, "passes") == 2, timeout_s=20, what="the second pass")
            with psycopg.connect(db) as c:
                [after] = queries.totals(c, by=["block"])
            assert after["area_m2"] == pytest.approx(2 * length * spacing) and after["passes"] == 2
        finally:
            pub.stop()


def test_a_wrong_file_or_logbook_is_refused_naming_it_and_nothing_is_put(made, logbook, tmp_path):
    survey, (lidar, _, _, _), _ = made
    common = ("--logbook", logbook, "--sprayer-id", SPRAYER, "--block", "B7")
    doc = json.loads(lidar.read_text())
    del doc["properties"]["total_l"]
    bad = tmp_path / "trees.geojson"
    bad.write_text(json.dumps(doc))
    done = send("asapplied", bad, *common, "--product", "copper")
    assert done.returncode == 2 and f"error: {bad}: properties.total_l: missing" in done.stderr
    done = send("treemap", survey / "trees.geojson", *common)
    assert done.returncode == 2 and "no survey time" in done.stderr and "--surveyed-at" in done.stderr
    done = send("treemap", survey / "trees.csv", *common, "--surveyed-at", "2026-05-28 20:26")
    assert done.returncode == 2 and "say the zone" in done.stderr
    assert "farm_outbox" not in {r[0] for r in sqlite3.connect(str(logbook)).execute(
        "SELECT name FROM sqlite_master")}                             # nothing made, nothing put
    missing = tmp_path / "logbok.sqlite"
    done = send("asapplied", lidar, "--logbook", missing, "--sprayer-id", SPRAYER, "--block", "B7", "--product", "x")
    assert done.returncode == 2 and f"--logbook {missing}: no such file" in done.stderr and not missing.exists()
    other = tmp_path / "other.sqlite"
    sqlite3.connect(str(other)).execute("CREATE TABLE t (x)").connection.close()
    done = send("asapplied", lidar, "--logbook", other, "--sprayer-id", SPRAYER, "--block", "B7", "--product", "x")
    assert done.returncode == 2 and "not a gateway logbook" in done.stderr
    # a logbook whose farm link is another sprayer: the broker would not take this one's topics from it
    outbox_id(send("asapplied", lidar, *common, "--product", "copper"))
    done = send("asapplied", lidar, "--logbook", logbook, "--sprayer-id", "sp-8", "--block", "B7", "--product", "x")
    assert done.returncode == 2 and "this logbook's farm link is sprayer 'sp-7'" in done.stderr
    assert sqlite3.connect(str(logbook)).execute("SELECT count(*) FROM farm_outbox").fetchone()[0] == 1
