-- slopedem job store, schema 4: the equilibrium start of each block (contract 1.1 §1,
-- `initial_displacement` and `initial_rotation` of the result's blocks): NULL when the run
-- started at rest, and for jobs stored before this schema.

ALTER TABLE blocks ADD COLUMN idx REAL;
ALTER TABLE blocks ADD COLUMN idy REAL;
ALTER TABLE blocks ADD COLUMN idz REAL;
ALTER TABLE blocks ADD COLUMN irx REAL;
ALTER TABLE blocks ADD COLUMN iry REAL;
ALTER TABLE blocks ADD COLUMN irz REAL;
