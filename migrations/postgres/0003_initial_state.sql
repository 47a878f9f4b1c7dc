-- slopedem job store (PostgreSQL), schema 3: the equilibrium start of each block (contract
-- 1.1 §1, `initial_displacement` and `initial_rotation`), NULL for a run started at rest and
-- for jobs stored before this schema, as SQLite's schema 4.

ALTER TABLE blocks ADD COLUMN idx DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN idy DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN idz DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN irx DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN iry DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN irz DOUBLE PRECISION;
