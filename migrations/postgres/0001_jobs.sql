-- slopedem job store, schema 1 (PostgreSQL): the same tables as the SQLite store (../0001,
-- ../0002) plus the lease of a running job and the history of every lease.
--
-- Integers the service keeps as u32/u64 are BIGINT; floats are DOUBLE PRECISION (binary
-- protocol: -0.0 and every bit pattern round-trip). Times are TIMESTAMPTZ from the database's
-- clock, the one clock all hosts share: lease expiry never depends on a host's own clock.

CREATE TABLE jobs (
    seq               BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id                UUID    NOT NULL UNIQUE,
    status            TEXT    NOT NULL DEFAULT 'queued'
                      CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    label             TEXT    NOT NULL DEFAULT '',
    scene             TEXT    NOT NULL,                 -- the request body as received
    scene_hash        TEXT    NOT NULL,                 -- SHA-256 of the scene's canonical JSON
    body_hash         TEXT    NOT NULL,                 -- SHA-256 of the body bytes (idempotency)
    idempotency_key   TEXT    UNIQUE,
    solver_version    TEXT    NOT NULL,
    attempts          BIGINT  NOT NULL DEFAULT 0,       -- times a worker has claimed the job
    cancel_requested  BOOLEAN NOT NULL DEFAULT false,
    error             TEXT,
    outcome           TEXT,
    progress_trial    BIGINT  NOT NULL DEFAULT 0,
    progress_step     BIGINT  NOT NULL DEFAULT 0,
    progress_time     DOUBLE PRECISION NOT NULL DEFAULT 0.0,
    progress_kinetic  DOUBLE PRECISION NOT NULL DEFAULT 0.0,
    progress_bracket_lo DOUBLE PRECISION,
    progress_bracket_hi DOUBLE PRECISION,
    created_at        TIMESTAMPTZ NOT NULL DEFAULT now(),
    started_at        TIMESTAMPTZ,
    finished_at       TIMESTAMPTZ,
    -- The lease of a running job: the claim (leases.token) that may write into it, the host
    -- holding it, and when it runs out unless renewed. NULL when not running.
    lease_token       BIGINT,
    lease_host        TEXT,
    lease_expires_at  TIMESTAMPTZ,
    CHECK ((status = 'running') = (lease_token IS NOT NULL))
);

CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE INDEX jobs_queued ON jobs (seq) WHERE status = 'queued';
CREATE INDEX jobs_leases ON jobs (lease_expires_at) WHERE status = 'running';

-- Every claim of a job, kept after it ends: which host held which attempt from when to when.
-- `expires_at` follows the renewals; `last_write_at` is the last fenced write the lease made;
-- `end_reason` is done | failed | cancelled | requeued | expired (reaped after its host died).
CREATE TABLE leases (
    token          BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    job            BIGINT  NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    attempt        BIGINT  NOT NULL,
    host           TEXT    NOT NULL,
    claimed_at     TIMESTAMPTZ NOT NULL,
    expires_at     TIMESTAMPTZ NOT NULL,
    last_write_at  TIMESTAMPTZ,
    ended_at       TIMESTAMPTZ,
    end_reason     TEXT
);

CREATE INDEX leases_by_job ON leases (job, token);

-- The history tables (energy, slide_flags, blocks) carry no foreign key: a per-row
-- referential check more than halves the bulk insert rate. Their rows are only ever written in
-- a transaction that has just updated the job's row under the lease fence (so the job exists
-- and is locked), and jobs are never deleted.

-- Energy records as the solver emits them, written in batches while the job runs.
CREATE TABLE energy (
    job                BIGINT NOT NULL,
    trial              BIGINT NOT NULL,
    step               BIGINT NOT NULL,
    time               DOUBLE PRECISION NOT NULL,
    kinetic            DOUBLE PRECISION NOT NULL,
    kinetic_nonsliding DOUBLE PRECISION NOT NULL,
    sliding_blocks     BIGINT NOT NULL,
    PRIMARY KEY (job, trial, step)
);

-- Slide-flag transitions (the flag at step N is the last transition at or before N).
CREATE TABLE slide_flags (
    job         BIGINT  NOT NULL,
    trial       BIGINT  NOT NULL,
    block_index BIGINT  NOT NULL,
    step        BIGINT  NOT NULL,
    block_id    TEXT    NOT NULL,
    sliding     BOOLEAN NOT NULL,
    PRIMARY KEY (job, trial, block_index, step)
);

-- Final state of every block of a finished job.
CREATE TABLE blocks (
    job                BIGINT  NOT NULL,
    block_index        BIGINT  NOT NULL,
    block_id           TEXT    NOT NULL,
    fixed              BOOLEAN NOT NULL,
    sliding            BOOLEAN NOT NULL,
    first_sliding_step BIGINT,
    dx DOUBLE PRECISION NOT NULL, dy DOUBLE PRECISION NOT NULL, dz DOUBLE PRECISION NOT NULL,
    rx DOUBLE PRECISION NOT NULL, ry DOUBLE PRECISION NOT NULL, rz DOUBLE PRECISION NOT NULL,
    vx DOUBLE PRECISION NOT NULL, vy DOUBLE PRECISION NOT NULL, vz DOUBLE PRECISION NOT NULL,
    wx DOUBLE PRECISION NOT NULL, wy DOUBLE PRECISION NOT NULL, wz DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (job, block_index)
);

-- The result of a finished job: summary and full result document, JSON text.
CREATE TABLE results (
    job          BIGINT PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    outcome      TEXT   NOT NULL,
    stop_reason  TEXT   NOT NULL,
    steps        BIGINT NOT NULL,
    summary      TEXT   NOT NULL,
    document     TEXT   NOT NULL
);
