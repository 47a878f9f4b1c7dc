-- slopedem job store (PostgreSQL), schema 4: the geometry document of a job (contract 1.1
-- §5), JSON text, as SQLite's schema 5.

CREATE TABLE geometry (
    job       BIGINT PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    document  TEXT   NOT NULL
);
