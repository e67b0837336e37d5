"""The farm's questions, as SQL in functions over an open connection (psycopg, dict rows not needed):
litres and area per block, product, day and sprayer; which trees of a block were sprayed and at what
dose; a block's tree map from its latest survey. Litres come from the flow rollup (flow_daily,
migration 002: litres of the flow records, day = UTC date of `at`), area from the as-applied passes
(area_m2 = length x row spacing, day = UTC date of the pass's start). Dates are inclusive."""
from __future__ import annotations

import datetime
from collections.abc import Sequence
from typing import Any

import psycopg
from psycopg import sql

DIMENSIONS = ("block", "product", "day", "sprayer")

# the figure of the issue: litres per block over a date range, read from the rollup
LITRES_PER_BLOCK_SQL = """
SELECT block, sum(litres) AS litres FROM flow_daily
WHERE (%(since)s::date IS NULL OR day >= %(since)s::date) AND (%(until)s::date IS NULL OR day <= %(until)s::date)
GROUP BY block ORDER BY block NULLS LAST"""

PASS_DAY = "(to_timestamp(started_at) AT TIME ZONE 'UTC')::date"


def litres_per_block(conn: psycopg.Connection, since: datetime.date | None = None,
                     until: datetime.date | None = None) -> dict[str | None, float]:
    """Litres of flow per block (None: records with no job set) between two dates, inclusive."""
    rows = conn.execute(LITRES_PER_BLOCK_SQL, {"since": since, "until": until}).fetchall()
    return {block: litres for block, litres in rows}


def totals(conn: psycopg.Connection, by: Sequence[str], since: datetime.date | None = None,
           until: datetime.date | None = None, block: str | None = None, product: str | None = None,
           sprayer: str | None = None) -> list[dict[str, Any]]:
    """Litres, area (m2) and passes grouped by any of DIMENSIONS (none: one row of grand totals),
    filtered by date range, block, product and sprayer. ValueError for an unknown dimension."""
    unknown = [d for d in by if d not in DIMENSIONS]
    if unknown or len(set(by)) != len(by):
        raise ValueError(f"by: {','.join(by)!r}: each at most once of {', '.join(DIMENSIONS)}")
    dims = [sql.Identifier(d) for d in by]
    cols = sql.SQL(", ").join(dims)
    where = sql.SQL("""(%(since)s::date IS NULL OR day >= %(since)s::date)
        AND (%(until)s::date IS NULL OR day <= %(until)s::date)
        AND (%(block)s::text IS NULL OR block = %(block)s::text)
        AND (%(product)s::text IS NULL OR product = %(product)s::text)
        AND (%(sprayer)s::text IS NULL OR sprayer = %(sprayer)s::text)""")
    lead = sql.SQL("{}, ").format(cols) if by else sql.SQL("")
    group = sql.SQL("GROUP BY {} ORDER BY {}").format(cols, sql.SQL(", ").join(
        sql.SQL("{} NULLS LAST").format(d) for d in dims)) if by else sql.SQL("")
    query = sql.SQL("""
        SELECT {lead} coalesce(sum(litres), 0), coalesce(sum(area_m2), 0), coalesce(sum(passes), 0)::bigint
        FROM (SELECT block, product, day, sprayer, litres, 0.0 AS area_m2, 0 AS passes FROM flow_daily
              WHERE {where}
              UNION ALL
              SELECT block, product, day, sprayer, 0.0, area_m2, 1 FROM
                (SELECT block, product, {pass_day} AS day, sprayer, area_m2 FROM passes) p
              WHERE {where}) x
        {group}""").format(lead=lead, where=where, pass_day=sql.SQL(PASS_DAY), group=group)
    params = {"since": since, "until": until, "block": block, "product": product, "sprayer": sprayer}
    out = []
    for row in conn.execute(query, params).fetchall():
        keys = {d: (v.isoformat() if isinstance(v, datetime.date) else v) for d, v in zip(by, row)}
        litres, area, passes = row[len(by):]
        out.append({**keys, "litres": litres, "area_m2": area, "passes": passes})
    return out


SPRAYED_TREES_SQL = f"""
SELECT t.tree, t.side, ST_AsGeoJSON(t.geom, 9)::json, t.volume_m3, t.litres, t.l_per_m3,
       p.pass_id, p.sprayer, p.product, p."row", p.started_at
FROM applied_trees t JOIN passes p USING (sprayer, epoch, id)
WHERE p.block = %(block)s
  AND (%(since)s::date IS NULL OR {PASS_DAY} >= %(since)s::date)
  AND (%(until)s::date IS NULL OR {PASS_DAY} <= %(until)s::date)
  AND (%(product)s::text IS NULL OR p.product = %(product)s::text)
ORDER BY p.started_at, p.pass_id, t.n"""


def sprayed_trees(conn: psycopg.Connection, block: str, since: datetime.date | None = None,
                  until: datetime.date | None = None, product: str | None = None) -> dict[str, Any]:
    """Every tree of the block sprayed in the range, one Feature per pass over it: its dose (l/m3),
    litres and canopy volume, the pass, sprayer and product (a GeoJSON FeatureCollection, WGS 84)."""
    rows = conn.execute(SPRAYED_TREES_SQL, {"block": block, "since": since, "until": until,
                                            "product": product}).fetchall()
    features = [{"type": "Feature", "geometry": geom,
                 "properties": {"tree": tree, "side": side, "volume_m3": vol, "litres": litres, "l_per_m3": dose,
                                "pass_id": pass_id, "sprayer": sprayer, "product": prod, "row": row,
                                "started_at": started}}
                for tree, side, geom, vol, litres, dose, pass_id, sprayer, prod, row, started in rows]
    return {"type": "FeatureCollection", "block": block, "features": features}


LATEST_SURVEY_SQL = """
SELECT sprayer, epoch, id, survey_id, surveyed_at FROM surveys WHERE block = %s
ORDER BY surveyed_at DESC, at DESC, id DESC LIMIT 1"""

SURVEY_TREES_SQL = """
SELECT tree, side, "row", ST_AsGeoJSON(geom, 9)::json, volume_m3, height_m, sections_m3
FROM survey_trees WHERE sprayer = %s AND epoch = %s AND id = %s ORDER BY n"""

# the block's outline: the trees' convex hull widened by half a row (in metres, on the spheroid)
OUTLINE_SQL = """
SELECT ST_AsGeoJSON(ST_Buffer(ST_ConvexHull(ST_Collect(geom))::geography, %s)::geometry, 9)::json
FROM survey_trees WHERE sprayer = %s AND epoch = %s AND id = %s"""
OUTLINE_MARGIN_M = 2.0


def tree_map(conn: psycopg.Connection, block: str) -> dict[str, Any] | None:
    """The block's trees from its latest survey (GeoJSON FeatureCollection, WGS 84, with the survey
    and the block's outline as foreign members), or None when the block was never surveyed."""
    latest = conn.execute(LATEST_SURVEY_SQL, (block,)).fetchone()
    if latest is None:
        return None
    sprayer, epoch, mid, survey_id, surveyed_at = latest
    rows = conn.execute(SURVEY_TREES_SQL, (sprayer, epoch, mid)).fetchall()
    outline = conn.execute(OUTLINE_SQL, (OUTLINE_MARGIN_M, sprayer, epoch, mid)).fetchone()
    features = [{"type": "Feature", "geometry": geom,
                 "properties": {"tree": tree, "side": side, "row": row, "volume_m3": vol, "height_m": height,
                                "sections_m3": sections}}
                for tree, side, row, geom, vol, height, sections in rows]
    return {"type": "FeatureCollection", "block": block, "survey_id": survey_id, "surveyed_at": surveyed_at,
            "sprayer": sprayer, "outline": outline[0] if outline else None, "features": features}


BLOCKS_SQL = """
WITH names AS (SELECT block FROM surveys UNION SELECT block FROM passes
               UNION SELECT block FROM flow_daily WHERE block IS NOT NULL)
SELECT n.block,
       (SELECT max(surveyed_at) FROM surveys s WHERE s.block = n.block),
       (SELECT coalesce(sum(litres), 0) FROM flow_daily f WHERE f.block = n.block),
       (SELECT coalesce(sum(area_m2), 0) FROM passes p WHERE p.block = n.block)
FROM names n ORDER BY n.block"""


def blocks(conn: psycopg.Connection) -> list[dict[str, Any]]:
    """Every block the farm knows of (surveyed, sprayed or named on a flow record), with its latest
    survey time (Unix s, or None), litres and area over all time."""
    return [{"block": b, "surveyed_at": s, "litres": litres, "area_m2": area}
            for b, s, litres, area in conn.execute(BLOCKS_SQL).fetchall()]


def sprayers(conn: psycopg.Connection) -> list[dict[str, Any]]:
    """Every sprayer heard from: first and last record time (Unix s) and its latest status message."""
    rows = conn.execute("SELECT sprayer, first_at, last_at, status FROM sprayers ORDER BY sprayer").fetchall()
    return [{"sprayer": s, "first_at": a, "last_at": b, "status": st} for s, a, b, st in rows]


def rejected(conn: psycopg.Connection, limit: int = 100) -> dict[str, Any]:
    """How many messages were rejected, and the latest `limit` of them (payload as text, bytes beyond ASCII as \\ooo escapes)."""
    count = conn.execute("SELECT count(*) FROM rejected").fetchone()
    rows = conn.execute("SELECT n, topic, encode(payload, 'escape'), error, extract(epoch FROM received_at)"
                        " FROM (SELECT n, topic, CASE WHEN length(payload) > 2000 THEN substring(payload, 1, 2000)"
                        " ELSE payload END AS payload, error, received_at FROM rejected ORDER BY n DESC LIMIT %s) r",
                        (limit,)).fetchall() if count and count[0] else []
    return {"count": count[0] if count else 0,
            "latest": [{"n": n, "topic": t, "payload": p, "error": e, "received_at": float(at)}
                       for n, t, p, e, at in rows]}
