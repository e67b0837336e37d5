-- The records the sprayers' gateways send (gateway/farmlink/schemas/*.v1.json), one table per kind.
-- Keys are the contract's: flow (sprayer, epoch, plc_run, seq), every other kind (sprayer, epoch, id),
-- so a replayed message inserts nothing (ON CONFLICT DO NOTHING). Times from the gateway (`at`,
-- `started_at`, ...) stay Unix seconds as sent; ingested_at is when the ingest wrote the row.
CREATE EXTENSION IF NOT EXISTS postgis;

CREATE TABLE sprayers (
  sprayer      text PRIMARY KEY,
  first_at     double precision NOT NULL,          -- earliest `at` of any record
  last_at      double precision NOT NULL,
  status       jsonb,                               -- the latest status message
  status_at    double precision
);

CREATE TABLE status (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,                       -- 32 hex digits on the wire
  id           bigint NOT NULL,
  at           double precision NOT NULL,
  link         text NOT NULL,
  mode         text NOT NULL,
  block        text,
  product      text,
  doc          jsonb NOT NULL,
  ingested_at  timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, id)
);

CREATE TABLE flow (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  plc_run      bigint NOT NULL,
  seq          bigint NOT NULL,
  id           bigint NOT NULL,
  at           double precision NOT NULL,
  time_ms      bigint NOT NULL,
  flow_lph     double precision NOT NULL,
  pressure_bar double precision NOT NULL,
  left_l       double precision NOT NULL,           -- cumulative since the PLC started (this run)
  right_l      double precision NOT NULL,
  valves       integer NOT NULL,
  mode         integer NOT NULL,
  alarms       integer NOT NULL,
  block        text,
  product      text,
  ingested_at  timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, plc_run, seq)
);

CREATE TABLE alarms (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  id           bigint NOT NULL,
  at           double precision NOT NULL,
  plc_run      bigint NOT NULL,
  name         text NOT NULL,
  raised       boolean NOT NULL,
  text         text NOT NULL,
  ingested_at  timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, id)
);

CREATE TABLE commands (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  id           bigint NOT NULL,
  at           double precision NOT NULL,
  command_id   bigint NOT NULL,
  "user"       text,
  role         text,
  client       text,
  action       text NOT NULL,
  detail       jsonb,
  accepted     boolean NOT NULL,
  reason       text,
  ingested_at  timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, id)
);

CREATE TABLE passes (
  sprayer       text NOT NULL,
  epoch         uuid NOT NULL,
  id            bigint NOT NULL,
  at            double precision NOT NULL,
  pass_id       text NOT NULL,
  block         text NOT NULL,
  product       text NOT NULL,
  "row"         text,
  started_at    double precision NOT NULL,
  ended_at      double precision NOT NULL,
  length_m      double precision NOT NULL,
  row_spacing_m double precision NOT NULL,
  area_m2       double precision NOT NULL,
  litres        double precision NOT NULL,
  off_target_l  double precision NOT NULL,
  ingested_at   timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, id)
);
CREATE INDEX passes_block_started ON passes (block, started_at);

CREATE TABLE applied_trees (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  id           bigint NOT NULL,                     -- the pass's message
  n            integer NOT NULL,                    -- position in the pass's list
  tree         text NOT NULL,
  side         text NOT NULL CHECK (side IN ('left', 'right')),
  geom         geometry(Point, 4326) NOT NULL,
  volume_m3    double precision NOT NULL,
  litres       double precision NOT NULL,
  l_per_m3     double precision,
  PRIMARY KEY (sprayer, epoch, id, n),
  FOREIGN KEY (sprayer, epoch, id) REFERENCES passes ON DELETE CASCADE
);

CREATE TABLE surveys (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  id           bigint NOT NULL,
  at           double precision NOT NULL,
  survey_id    text NOT NULL,
  block        text NOT NULL,
  surveyed_at  double precision NOT NULL,
  ingested_at  timestamptz NOT NULL DEFAULT clock_timestamp(),
  PRIMARY KEY (sprayer, epoch, id)
);
CREATE INDEX surveys_block_latest ON surveys (block, surveyed_at DESC);

CREATE TABLE survey_trees (
  sprayer      text NOT NULL,
  epoch        uuid NOT NULL,
  id           bigint NOT NULL,
  n            integer NOT NULL,
  tree         text NOT NULL,
  side         text NOT NULL CHECK (side IN ('left', 'right')),
  "row"        text,
  geom         geometry(Point, 4326) NOT NULL,
  volume_m3    double precision NOT NULL,
  height_m     double precision,
  sections_m3  double precision[],
  PRIMARY KEY (sprayer, epoch, id, n),
  FOREIGN KEY (sprayer, epoch, id) REFERENCES surveys ON DELETE CASCADE
);

-- A message that failed its schema (or the topic): kept as it came, with the validator's words.
CREATE TABLE rejected (
  n            bigserial PRIMARY KEY,
  topic        text NOT NULL,
  payload      bytea NOT NULL,
  error        text NOT NULL,
  received_at  timestamptz NOT NULL DEFAULT clock_timestamp()
);
