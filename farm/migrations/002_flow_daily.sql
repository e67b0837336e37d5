-- Litres per (block, product, day, sprayer), kept up to date as flow records arrive, so the farm's
-- questions read a few thousand rows instead of a season's ten million records.
--
-- A flow record's litres are its cumulative left_l + right_l minus those of the record before it in
-- the same (sprayer, epoch, plc_run) (the first of a run counts from 0). Records may arrive out of
-- order (a replay after a link cut), so an insert changes the litres of the new records AND of the
-- old record that follows each of them. The statement trigger recomputes, per run touched, the span
-- from the last old record before the new ones to the first old record after them, once as it is
-- now and once without the new records, and adds the difference to the rollup. Appending (the usual
-- case) touches the new records and one old one. A COPY fires it too: bulk loads stay consistent.
-- day: the UTC date of the record's `at`.

CREATE VIEW flow_litres AS
SELECT f.*, f.left_l + f.right_l - coalesce(lag(f.left_l + f.right_l)
         OVER (PARTITION BY f.sprayer, f.epoch, f.plc_run ORDER BY f.seq), 0) AS litres,
       (to_timestamp(f.at) AT TIME ZONE 'UTC')::date AS day
FROM flow f;

CREATE TABLE flow_daily (
  block    text,                   -- null: no job set on the gateway
  product  text,
  day      date NOT NULL,
  sprayer  text NOT NULL,
  litres   double precision NOT NULL,
  records  bigint NOT NULL,
  CONSTRAINT flow_daily_key UNIQUE NULLS NOT DISTINCT (block, product, day, sprayer)
);
CREATE INDEX flow_daily_day ON flow_daily (day);

CREATE FUNCTION flow_daily_add() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
  -- no joins on the record key (the planner cannot size a transition table and would nest loops):
  -- a new record shows up twice in `span` (from new_rows and from flow), an old one once; and the
  -- rollup's change is the sum of litres now minus the sum of litres before, per group
  WITH runs AS (
    SELECT sprayer, epoch, plc_run, min(seq) AS lo, max(seq) AS hi FROM new_rows GROUP BY 1, 2, 3
  ), bounds AS MATERIALIZED (
    SELECT r.sprayer, r.epoch, r.plc_run,
           coalesce((SELECT max(f.seq) FROM flow f WHERE f.sprayer = r.sprayer AND f.epoch = r.epoch
                       AND f.plc_run = r.plc_run AND f.seq < r.lo), r.lo) AS lo,
           coalesce((SELECT min(f.seq) FROM flow f WHERE f.sprayer = r.sprayer AND f.epoch = r.epoch
                       AND f.plc_run = r.plc_run AND f.seq > r.hi), r.hi) AS hi
    FROM runs r
  ), span AS MATERIALIZED (
    SELECT sprayer, epoch, plc_run, seq, min(at) AS at, min(block) AS block, min(product) AS product,
           min(total) AS total, count(*) > 1 AS is_new
    FROM (SELECT sprayer, epoch, plc_run, seq, at, block, product, left_l + right_l AS total FROM new_rows
          UNION ALL
          SELECT f.sprayer, f.epoch, f.plc_run, f.seq, f.at, f.block, f.product, f.left_l + f.right_l
          FROM bounds b
          JOIN flow f ON f.sprayer = b.sprayer AND f.epoch = b.epoch AND f.plc_run = b.plc_run
                      AND f.seq BETWEEN b.lo AND b.hi) u
    GROUP BY sprayer, epoch, plc_run, seq
  ), delta AS (
    SELECT block, product, at, sprayer, is_new::int AS records,
           total - coalesce(lag(total) OVER (PARTITION BY sprayer, epoch, plc_run ORDER BY seq), 0) AS litres
    FROM span
    UNION ALL              -- minus the old records' litres as they were (the span's first old one cancels out)
    SELECT block, product, at, sprayer, 0,
           -(total - coalesce(lag(total) OVER (PARTITION BY sprayer, epoch, plc_run ORDER BY seq), 0))
    FROM span WHERE NOT is_new
  )
  INSERT INTO flow_daily AS d (block, product, day, sprayer, litres, records)
  SELECT block, product, (to_timestamp(at) AT TIME ZONE 'UTC')::date, sprayer, sum(litres), sum(records)
  FROM delta
  GROUP BY block, product, (to_timestamp(at) AT TIME ZONE 'UTC')::date, sprayer
  HAVING sum(records) > 0 OR sum(litres) <> 0
  ON CONFLICT ON CONSTRAINT flow_daily_key
  DO UPDATE SET litres = d.litres + excluded.litres, records = d.records + excluded.records;
  RETURN NULL;
END $$;

CREATE TRIGGER flow_daily_add AFTER INSERT ON flow REFERENCING NEW TABLE AS new_rows
  FOR EACH STATEMENT EXECUTE FUNCTION flow_daily_add();

-- The rollup from scratch (after a bulk load with the trigger disabled, or to check it).
CREATE FUNCTION flow_daily_rebuild() RETURNS void LANGUAGE sql AS $$
  DELETE FROM flow_daily;
  INSERT INTO flow_daily (block, product, day, sprayer, litres, records)
  SELECT block, product, day, sprayer, sum(litres), count(*) FROM flow_litres GROUP BY 1, 2, 3, 4;
$$;
