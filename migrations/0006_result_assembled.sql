-- slopedem job store, schema 5 (issue 19, item 1): a done job's result document is no longer
-- stored whole. Its energy series is in `energy` (streamed while the job ran), its blocks in
-- `blocks`, the rest in `results.summary`; `GET /v1/jobs/{id}/result` assembles the three. The
-- whole document of a job with 10^7 records was gigabytes, serialised in the worker's memory
-- and written under the write lock. Jobs stored before this schema have every part too.

ALTER TABLE results DROP COLUMN document;
