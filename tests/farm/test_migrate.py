"""The migration runner on a real PostgreSQL + PostGIS: each file once, in order, refusing edits."""
from __future__ import annotations

import shutil

import psycopg
import pytest

from farm.migrate import MIGRATIONS_DIR, MigrationError, migrate, migrations


def test_migrations_apply_once_in_order_and_again_is_a_no_op(farm_db):
    names = [m.name for m in migrations()]
    assert names == sorted(names) and len(names) >= 2
    assert migrate(farm_db) == names
    assert migrate(farm_db) == []
    with psycopg.connect(farm_db) as c:
        assert [r[0] for r in c.execute("SELECT name FROM schema_migrations ORDER BY number")] == names
        tables = {r[0] for r in c.execute("SELECT tablename FROM pg_tables WHERE schemaname = 'public'")}
        geom = c.execute("SELECT type, srid FROM geometry_columns WHERE f_table_name = 'applied_trees'").fetchone()
    assert {"sprayers", "status", "flow", "alarms", "commands", "passes", "applied_trees", "surveys",
            "survey_trees", "rejected", "flow_daily"} <= tables
    assert geom == ("POINT", 4326)


def test_an_edited_applied_migration_is_refused(farm_db, tmp_path):
    folder = tmp_path / "migrations"
    shutil.copytree(MIGRATIONS_DIR, folder)
    migrate(farm_db, folder)
    first = sorted(folder.glob("*.sql"))[0]
    first.write_text(first.read_text() + "\n-- edited\n")
    with pytest.raises(MigrationError, match=f"{first.name}.*write a new migration"):
        migrate(farm_db, folder)


def test_a_failing_migration_leaves_nothing_and_the_next_run_retries(farm_db, tmp_path):
    folder = tmp_path / "migrations"
    shutil.copytree(MIGRATIONS_DIR, folder)
    (folder / "900_broken.sql").write_text("CREATE TABLE half_done (x int);\nSELECT no_such_function();\n")
    with pytest.raises(MigrationError, match="900_broken.sql.*no_such_function"):
        migrate(farm_db, folder)
    with psycopg.connect(farm_db) as c:
        assert c.execute("SELECT to_regclass('half_done')").fetchone()[0] is None
        assert c.execute("SELECT count(*) FROM schema_migrations WHERE number = 900").fetchone()[0] == 0
    (folder / "900_broken.sql").write_text("CREATE TABLE half_done (x int);\n")
    assert migrate(farm_db, folder) == ["900_broken.sql"]


def test_a_misnamed_file_is_an_error(tmp_path):
    (tmp_path / "1_x.sql").write_text("SELECT 1;")
    with pytest.raises(MigrationError, match="1_x.sql: a migration is named NNN_lowercase_name.sql"):
        migrations(tmp_path)


def test_003_keeps_the_first_copy_of_a_pass_or_survey_sent_twice_and_then_refuses_more(farm_db, tmp_path):
    import json

    from farm.messages import parse
    from farm.store import write
    from farm_helpers import asapplied, tree, treemap
    folder = tmp_path / "migrations"
    folder.mkdir()
    for m in migrations():
        if m.number < 3:
            (folder / m.name).write_text(m.sql)
    migrate(farm_db, folder)
    e1, e2 = "a" * 32, "b" * 32
    first = [asapplied("s1", e1, 1, "p1", "B1", "copper", 1_780_000_000.0, 100.0, 4.0,
                       [tree("T1", 46.0, 11.0, 2.0, litres=2.4, l_per_m3=1.2)]),
             treemap("s1", e1, 2, "spring", "B1", 1_780_000_000.0, [tree("T1", 46.0, 11.0, 2.0)])]
    # sent again from a new logbook (another epoch) with a wrong block: before 003 a second record
    again = [asapplied("s1", e2, 7, "p1", "B9", "copper", 1_780_000_000.0, 100.0, 4.0,
                       [tree("T1", 46.0, 11.0, 2.0, litres=2.4, l_per_m3=1.2),
                        tree("T2", 46.0, 11.0, 2.0, litres=1.0, l_per_m3=0.5)]),
             treemap("s1", e2, 8, "spring", "B9", 1_780_000_000.0, [tree("T1", 46.0, 11.0, 2.0)])]

    def store(docs):
        with psycopg.connect(farm_db) as c:
            return write(c, [parse(f"orchard/v1/s1/{d['schema'][8:-2]}", json.dumps(d).encode()) for d in docs])
    store(first)
    store(again)
    with psycopg.connect(farm_db) as c:
        assert c.execute("SELECT count(*) FROM passes").fetchone()[0] == 2
    shutil.copy(MIGRATIONS_DIR / "003_pass_survey_once.sql", folder)
    assert migrate(farm_db, folder) == ["003_pass_survey_once.sql"]
    with psycopg.connect(farm_db) as c:
        assert c.execute("SELECT block, replace(epoch::text, '-', '') FROM passes").fetchall() == [("B1", e1)]
        assert c.execute("SELECT block FROM surveys").fetchall() == [("B1",)]
        assert c.execute("SELECT count(*) FROM applied_trees").fetchone()[0] == 1      # the copy's went with it
    counts = store(again + again)          # again, and twice in one batch
    assert counts["duplicate"] == 4 and counts["asapplied"] == 0 and counts["treemap"] == 0
    with psycopg.connect(farm_db) as c:
        assert c.execute("SELECT count(*) FROM passes").fetchone()[0] == 1
