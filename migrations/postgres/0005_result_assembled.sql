-- slopedem job store (PostgreSQL), schema 4, as SQLite's schema 5 (issue 19, item 1): a done
-- job's result document is no longer stored whole; `GET /v1/jobs/{id}/result` assembles it
-- from `results.summary`, `energy` and `blocks`.

ALTER TABLE results DROP COLUMN document;
