"""Writing checked messages (farm.messages) into the farm database: one set-based statement per kind
and batch, each INSERT ... ON CONFLICT DO NOTHING on the contract's keys, so a replayed record
inserts nothing; a pass or a survey is also unique per (sprayer, pass_id) / (sprayer, survey_id)
(migration 003), so one sent again under a new outbox id is a duplicate too.
The caller owns the transaction (the ingest commits, then acknowledges)."""
from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence

import psycopg

from farm.messages import Message, Rejected

# the JSON documents become rows in SQL; integers come as numeric (JSON 3.0 is a valid integer)
FLOW_SQL = """
INSERT INTO flow (sprayer, epoch, plc_run, seq, id, at, time_ms, flow_lph, pressure_bar, left_l, right_l,
                  valves, mode, alarms, block, product)
SELECT sprayer, epoch::uuid, plc_run::bigint, seq::bigint, id::bigint, at, time_ms::bigint, flow_lph, pressure_bar,
       left_l, right_l, valves::integer, mode::integer, alarms::integer, block, product
FROM jsonb_to_recordset(%s::jsonb) AS r(sprayer text, epoch text, plc_run numeric, seq numeric, id numeric,
     at float8, time_ms numeric, flow_lph float8, pressure_bar float8, left_l float8, right_l float8,
     valves numeric, mode numeric, alarms numeric, block text, product text)
ON CONFLICT DO NOTHING RETURNING 1"""

STATUS_SQL = """
INSERT INTO status (sprayer, epoch, id, at, link, mode, block, product, doc)
SELECT d->>'sprayer', (d->>'epoch')::uuid, (d->>'id')::numeric::bigint, (d->>'at')::float8, d->>'link',
       d->>'mode', d->>'block', d->>'product', d
FROM jsonb_array_elements(%s::jsonb) AS d
ON CONFLICT DO NOTHING RETURNING 1"""

LATEST_STATUS_SQL = """
UPDATE sprayers s SET status = d, status_at = (d->>'at')::float8
FROM (SELECT DISTINCT ON (d->>'sprayer') d FROM jsonb_array_elements(%s::jsonb) AS d
      ORDER BY d->>'sprayer', (d->>'at')::float8 DESC) AS latest
WHERE s.sprayer = d->>'sprayer' AND (s.status_at IS NULL OR s.status_at < (d->>'at')::float8)"""

ALARM_SQL = """
INSERT INTO alarms (sprayer, epoch, id, at, plc_run, name, raised, text)
SELECT sprayer, epoch::uuid, id::bigint, at, plc_run::bigint, name, raised, text
FROM jsonb_to_recordset(%s::jsonb) AS r(sprayer text, epoch text, id numeric, at float8, plc_run numeric,
     name text, raised boolean, text text)
ON CONFLICT DO NOTHING RETURNING 1"""

COMMAND_SQL = """
INSERT INTO commands (sprayer, epoch, id, at, command_id, "user", role, client, action, detail, accepted, reason)
SELECT sprayer, epoch::uuid, id::bigint, at, command_id::bigint, "user", role, client, action, detail, accepted, reason
FROM jsonb_to_recordset(%s::jsonb) AS r(sprayer text, epoch text, id numeric, at float8, command_id numeric,
     "user" text, role text, client text, action text, detail jsonb, accepted boolean, reason text)
ON CONFLICT DO NOTHING RETURNING 1"""

# a pass and its trees in one statement: the trees of a pass already stored are not inserted again
ASAPPLIED_SQL = """
WITH docs AS (SELECT d FROM jsonb_array_elements(%s::jsonb) AS d),
passes_in AS (
  INSERT INTO passes (sprayer, epoch, id, at, pass_id, block, product, "row", started_at, ended_at, length_m,
                      row_spacing_m, area_m2, litres, off_target_l)
  SELECT r.sprayer, r.epoch::uuid, r.id::bigint, r.at, r.pass_id, r.block, r.product, r."row", r.started_at,
         r.ended_at, r.length_m, r.row_spacing_m, r.area_m2, r.litres, r.off_target_l
  FROM docs, jsonb_to_record(d) AS r(sprayer text, epoch text, id numeric, at float8, pass_id text, block text,
       product text, "row" text, started_at float8, ended_at float8, length_m float8, row_spacing_m float8,
       area_m2 float8, litres float8, off_target_l float8)
  ON CONFLICT DO NOTHING RETURNING sprayer, epoch, id),
trees_in AS (
  INSERT INTO applied_trees (sprayer, epoch, id, n, tree, side, geom, volume_m3, litres, l_per_m3)
  SELECT p.sprayer, p.epoch, p.id, t.n, t.tree->>'tree', t.tree->>'side',
         ST_SetSRID(ST_MakePoint((t.tree->>'lon_deg')::float8, (t.tree->>'lat_deg')::float8), 4326),
         (t.tree->>'volume_m3')::float8, (t.tree->>'litres')::float8, (t.tree->>'l_per_m3')::float8
  FROM docs JOIN passes_in p ON p.sprayer = d->>'sprayer' AND p.epoch = (d->>'epoch')::uuid
                            AND p.id = (d->>'id')::numeric::bigint
  CROSS JOIN LATERAL jsonb_array_elements(d->'trees') WITH ORDINALITY AS t(tree, n))
SELECT 1 FROM passes_in"""

TREEMAP_SQL = """
WITH docs AS (SELECT d FROM jsonb_array_elements(%s::jsonb) AS d),
surveys_in AS (
  INSERT INTO surveys (sprayer, epoch, id, at, survey_id, block, surveyed_at)
  SELECT d->>'sprayer', (d->>'epoch')::uuid, (d->>'id')::numeric::bigint, (d->>'at')::float8, d->>'survey_id',
         d->>'block', (d->>'surveyed_at')::float8
  FROM docs
  ON CONFLICT DO NOTHING RETURNING sprayer, epoch, id),
trees_in AS (
  INSERT INTO survey_trees (sprayer, epoch, id, n, tree, side, "row", geom, volume_m3, height_m, sections_m3)
  SELECT s.sprayer, s.epoch, s.id, t.n, t.tree->>'tree', t.tree->>'side', t.tree->>'row',
         ST_SetSRID(ST_MakePoint((t.tree->>'lon_deg')::float8, (t.tree->>'lat_deg')::float8), 4326),
         (t.tree->>'volume_m3')::float8, (t.tree->>'height_m')::float8,
         (SELECT array_agg(x::float8) FROM jsonb_array_elements_text(t.tree->'sections_m3') AS x)
  FROM docs JOIN surveys_in s ON s.sprayer = d->>'sprayer' AND s.epoch = (d->>'epoch')::uuid
                             AND s.id = (d->>'id')::numeric::bigint
  CROSS JOIN LATERAL jsonb_array_elements(d->'trees') WITH ORDINALITY AS t(tree, n))
SELECT 1 FROM surveys_in"""

SPRAYERS_SQL = """
INSERT INTO sprayers AS s (sprayer, first_at, last_at)
SELECT sprayer, first_at, last_at FROM jsonb_to_recordset(%s::jsonb) AS r(sprayer text, first_at float8, last_at float8)
ON CONFLICT (sprayer) DO UPDATE SET first_at = least(s.first_at, excluded.first_at),
                                    last_at = greatest(s.last_at, excluded.last_at)"""

REJECTED_SQL = "INSERT INTO rejected (topic, payload, error) VALUES (%s, %s, %s)"

KIND_SQL = {"flow": FLOW_SQL, "status": STATUS_SQL, "alarm": ALARM_SQL, "command": COMMAND_SQL,
            "asapplied": ASAPPLIED_SQL, "treemap": TREEMAP_SQL}


def write(conn: psycopg.Connection, messages: Sequence[Message], rejected: Sequence[Rejected] = ()) -> Counter[str]:
    """Store a batch; returns how many records of each kind were new ("<kind>") and how many were
    already stored ("duplicate"), and "rejected"."""
    counts: Counter[str] = Counter()
    by_kind: dict[str, list[dict]] = {}
    for m in messages:
        by_kind.setdefault(m.kind, []).append(m.doc)
    seen: dict[str, list[float]] = {}
    for m in messages:
        span = seen.setdefault(m.doc["sprayer"], [m.doc["at"], m.doc["at"]])
        span[0], span[1] = min(span[0], m.doc["at"]), max(span[1], m.doc["at"])
    with conn.cursor() as cur:
        if seen:
            cur.execute(SPRAYERS_SQL, (json.dumps([{"sprayer": s, "first_at": a, "last_at": b}
                                                   for s, (a, b) in seen.items()]),))
        for kind, docs in by_kind.items():
            cur.execute(KIND_SQL[kind], (json.dumps(docs),))
            new = len(cur.fetchall())
            counts[kind] += new
            counts["duplicate"] += len(docs) - new
        if "status" in by_kind:
            cur.execute(LATEST_STATUS_SQL, (json.dumps(by_kind["status"]),))
        for r in rejected:
            cur.execute(REJECTED_SQL, (r.topic, r.payload, r.error))
        counts["rejected"] += len(rejected)
    return counts
