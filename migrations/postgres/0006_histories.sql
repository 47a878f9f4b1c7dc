-- slopedem job store (PostgreSQL), schema 6: block histories (contract 1.1 §4), as SQLite's
-- schema 7. Like the other history tables, no foreign key on the bulk table (see schema 1).

CREATE TABLE history_coverage (
    job         BIGINT  PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    all_blocks  BOOLEAN NOT NULL
);

CREATE TABLE history_blocks (
    job          BIGINT NOT NULL,
    block_id     TEXT   NOT NULL,
    block_index  BIGINT NOT NULL,
    fixed        BOOLEAN NOT NULL,
    PRIMARY KEY (job, block_id)
);

-- `state`: dx, dy, dz, rx, ry, rz, vx, vy, vz, wx, wy, wz as 96 little-endian bytes.
CREATE TABLE histories (
    job          BIGINT           NOT NULL,
    trial        BIGINT           NOT NULL,
    block_index  BIGINT           NOT NULL,
    step         BIGINT           NOT NULL,
    time         DOUBLE PRECISION NOT NULL,
    state        BYTEA            NOT NULL CHECK (length(state) = 96),
    PRIMARY KEY (job, trial, step, block_index)
);

CREATE INDEX histories_by_block ON histories (job, trial, block_index, step);
