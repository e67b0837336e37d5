-- A pass or a survey is one record however often it is sent: a file sent again (`sprayer farm send`)
-- comes with a new outbox id, so (sprayer, epoch, id) does not catch it; (sprayer, pass_id) and
-- (sprayer, survey_id) do, and the ingest's ON CONFLICT DO NOTHING keeps the first copy. Copies
-- already stored are dropped first (the earliest received stays; their trees go by the cascade).
DELETE FROM passes p USING passes q
WHERE p.sprayer = q.sprayer AND p.pass_id = q.pass_id AND (q.ingested_at, q.epoch, q.id) < (p.ingested_at, p.epoch, p.id);
CREATE UNIQUE INDEX passes_once ON passes (sprayer, pass_id);

DELETE FROM surveys s USING surveys q
WHERE s.sprayer = q.sprayer AND s.survey_id = q.survey_id
  AND (q.ingested_at, q.epoch, q.id) < (s.ingested_at, s.epoch, s.id);
CREATE UNIQUE INDEX surveys_once ON surveys (sprayer, survey_id);
