-- slopedem job store, schema 1 (SQLite).
--
-- Every table is STRICT. Floating-point columns are declared ANY (with a CHECK that the value
-- is a REAL) rather than REAL: SQLite stores an integral value of a REAL-affinity column as an
-- integer, which turns -0.0 into 0 and breaks bit-for-bit round trips of solver output.
-- Child tables key on jobs.seq (a compact integer) rather than the 36-character job id.

CREATE TABLE jobs (
    seq               INTEGER PRIMARY KEY,
    id                TEXT    NOT NULL UNIQUE,          -- UUID v7, hyphenated lowercase
    status            TEXT    NOT NULL DEFAULT 'queued'
                      CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    label             TEXT    NOT NULL DEFAULT '',
    scene             TEXT    NOT NULL,                 -- the request body as received
    scene_hash        TEXT    NOT NULL,                 -- SHA-256 of the scene's canonical JSON
    body_hash         TEXT    NOT NULL,                 -- SHA-256 of the body bytes (idempotency)
    idempotency_key   TEXT    UNIQUE,
    solver_version    TEXT    NOT NULL,
    attempts          INTEGER NOT NULL DEFAULT 0,       -- times a worker has claimed the job
    cancel_requested  INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
    error             TEXT,
    outcome           TEXT,
    progress_trial    INTEGER NOT NULL DEFAULT 0,
    progress_step     INTEGER NOT NULL DEFAULT 0,
    progress_time     ANY     NOT NULL DEFAULT 0.0 CHECK (typeof(progress_time) = 'real'),
    progress_kinetic  ANY     NOT NULL DEFAULT 0.0 CHECK (typeof(progress_kinetic) = 'real'),
    created_at        TEXT    NOT NULL,                 -- RFC 3339 UTC, millisecond precision
    started_at        TEXT,
    finished_at       TEXT
) STRICT;

CREATE INDEX jobs_by_status ON jobs (status, seq);

-- Energy records as the solver emits them, one row per record; written in batches while the
-- job runs (one transaction per batch, together with the job's progress).
CREATE TABLE energy (
    job                INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    trial              INTEGER NOT NULL,
    step               INTEGER NOT NULL,
    time               ANY     NOT NULL CHECK (typeof(time) = 'real'),
    kinetic            ANY     NOT NULL CHECK (typeof(kinetic) = 'real'),
    kinetic_nonsliding ANY     NOT NULL CHECK (typeof(kinetic_nonsliding) = 'real'),
    sliding_blocks     INTEGER NOT NULL,
    PRIMARY KEY (job, trial, step)
) STRICT, WITHOUT ROWID;

-- Slide-flag transitions: block `block_index` became `sliding` (1) or stopped sliding (0) at
-- `step`. Every flag is 0 at step 0; the flag at step N is the last transition at or before N.
CREATE TABLE slide_flags (
    job         INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    trial       INTEGER NOT NULL,
    block_index INTEGER NOT NULL,
    step        INTEGER NOT NULL,
    block_id    TEXT    NOT NULL,
    sliding     INTEGER NOT NULL CHECK (sliding IN (0, 1)),
    PRIMARY KEY (job, trial, block_index, step)
) STRICT, WITHOUT ROWID;

-- Final state of every block of a finished job (the result document's `blocks`).
CREATE TABLE blocks (
    job                INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    block_index        INTEGER NOT NULL,
    block_id           TEXT    NOT NULL,
    fixed              INTEGER NOT NULL CHECK (fixed IN (0, 1)),
    sliding            INTEGER NOT NULL CHECK (sliding IN (0, 1)),
    first_sliding_step INTEGER,
    dx ANY NOT NULL CHECK (typeof(dx) = 'real'),
    dy ANY NOT NULL CHECK (typeof(dy) = 'real'),
    dz ANY NOT NULL CHECK (typeof(dz) = 'real'),
    rx ANY NOT NULL CHECK (typeof(rx) = 'real'),
    ry ANY NOT NULL CHECK (typeof(ry) = 'real'),
    rz ANY NOT NULL CHECK (typeof(rz) = 'real'),
    vx ANY NOT NULL CHECK (typeof(vx) = 'real'),
    vy ANY NOT NULL CHECK (typeof(vy) = 'real'),
    vz ANY NOT NULL CHECK (typeof(vz) = 'real'),
    wx ANY NOT NULL CHECK (typeof(wx) = 'real'),
    wy ANY NOT NULL CHECK (typeof(wy) = 'real'),
    wz ANY NOT NULL CHECK (typeof(wz) = 'real'),
    PRIMARY KEY (job, block_index)
) STRICT, WITHOUT ROWID;

-- The result of a finished job: the summary (the result document without its energy and
-- blocks arrays) and the full result document, both as JSON text.
CREATE TABLE results (
    job          INTEGER PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    outcome      TEXT    NOT NULL,
    stop_reason  TEXT    NOT NULL,
    steps        INTEGER NOT NULL,
    summary      TEXT    NOT NULL,
    document     TEXT    NOT NULL
) STRICT;
