-- slopedem job store, schema 7: block histories (contract 1.1 §4, `control.history`), written
-- by the worker in the same batches (and transactions) as the energy records, and removed with
-- the rest of a requeued attempt's history.

-- What a job's history covers, written with its first history batch: `all_blocks` is 1 when
-- control.history.blocks was "all" (what /frames needs).
CREATE TABLE history_coverage (
    job         INTEGER PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
    all_blocks  INTEGER NOT NULL CHECK (all_blocks IN (0, 1))
) STRICT;

-- The blocks a job's history covers, written with it. A block not listed here has no history
-- (the /history route says so, naming control.history).
CREATE TABLE history_blocks (
    job          INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    block_id     TEXT    NOT NULL,
    block_index  INTEGER NOT NULL,              -- index in the result's block list
    fixed        INTEGER NOT NULL CHECK (fixed IN (0, 1)),
    PRIMARY KEY (job, block_id)
) STRICT, WITHOUT ROWID;

-- One row per block per history step. `state` holds the twelve doubles dx, dy, dz, rx, ry, rz,
-- vx, vy, vz, wx, wy, wz as 96 little-endian bytes: exact (-0.0 included) and a third smaller
-- than twelve REAL columns with their type checks. The primary key follows the order the
-- worker writes in (step, then block), so a batch appends to the table and a frame (every
-- block at one step) is a range scan; the small index serves a block's history. Keyed by
-- block first, a frame of 10⁴ blocks scattered its rows over 10⁴ leaf pages of the table.
CREATE TABLE histories (
    job          INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    trial        INTEGER NOT NULL,
    block_index  INTEGER NOT NULL,
    step         INTEGER NOT NULL,
    time         ANY     NOT NULL CHECK (typeof(time) = 'real'),
    state        BLOB    NOT NULL CHECK (length(state) = 96),
    PRIMARY KEY (job, trial, step, block_index)
) STRICT, WITHOUT ROWID;

CREATE INDEX histories_by_block ON histories (job, trial, block_index, step);
