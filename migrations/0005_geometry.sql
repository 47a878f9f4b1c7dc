-- slopedem job store, schema 5: the geometry document of a job (contract 1.1 §5, every
-- block's polyhedron at set-up, JSON text), written by the worker in the history batch right
-- after set-up assembled the blocks and removed with the rest of a requeued attempt's history.

CREATE TABLE geometry (
    job       INTEGER PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    document  TEXT    NOT NULL
) STRICT;
